#!/usr/bin/env bash
# bench/soak.sh — the soak of `primshade serve`: SOAK_SECONDS (default 600) of mixed traffic
# from SOAK_CLIENTS (default 6) clients on 127.0.0.1 — renders of varied styles, sizes
# and formats, uploads, deletes, bad inputs, aborted connections — then a Markdown
# report on stdout: throughput over time, every non-2xx by cause, RSS at start and end
# against the bound the cache settings give (bench/soak.py says how it is computed).
# Exit status 1 when the daemon died, answered a 5xx other than 503, did not exit 0 on
# SIGTERM, or its RSS kept growing once the caches were full.
#
# usage: bench/soak.sh [soak.py options...]     e.g. SOAK_SECONDS=120 bench/soak.sh
# env:   PRIMSHADE   the binary (default: build/primshade)
#        SOAK_REPORT also write the report there
# The results of a run are in docs/SOAK.md.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
export PRIMSHADE=${PRIMSHADE:-$root/build/primshade}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
[ -x "$PRIMSHADE" ] || { echo "bench/soak.sh: no primshade at $PRIMSHADE (set PRIMSHADE)" >&2; exit 2; }
if [ -n "${SOAK_REPORT:-}" ]; then
  python3 "$root/bench/soak.py" "$@" | tee "$SOAK_REPORT"
  exit "${PIPESTATUS[0]}"
fi
exec python3 "$root/bench/soak.py" "$@"
