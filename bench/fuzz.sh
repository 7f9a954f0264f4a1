#!/usr/bin/env bash
# Runs the libFuzzer harnesses of tests/fuzz/ for a long time (ctest runs them for 20 s
# each on every CI run; this is the long run, by hand or nightly).
#
# Usage: bench/fuzz.sh [HARNESS...]        (default: every harness)
#   FUZZ_SECONDS   seconds per harness (default 3600)
#   FUZZ_BUILD     build folder (default build-fuzz)
#   FUZZ_JOBS      harnesses run at once (default 1; each takes one core)
#
# The work corpus of each harness is kept in $FUZZ_BUILD/work/<harness> between runs, so
# a later run goes on from where the last one stopped. Every crash, leak, timeout or OOM
# is saved in $FUZZ_BUILD/artifacts/; reproduce one with
#   $FUZZ_BUILD/fuzz_<harness> $FUZZ_BUILD/artifacts/<file>
# then fix it, and add it as tests/fuzz/corpus/<harness>/regress-<what> so that every CI run
# replays it. To fold new coverage into the committed seeds (keep them small), use
#   $FUZZ_BUILD/fuzz_<harness> -merge=1 tests/fuzz/corpus/<harness> $FUZZ_BUILD/work/<harness>
set -uo pipefail
cd "$(dirname "$0")/.."

secs=${FUZZ_SECONDS:-3600}
bin=${FUZZ_BUILD:-build-fuzz}
jobs=${FUZZ_JOBS:-1}
all=(style ramp color mesh http request)
harnesses=("$@")
[ ${#harnesses[@]} -gt 0 ] || harnesses=("${all[@]}")

bash tests/fuzz/run.sh build "$bin" || exit 1
mkdir -p "$bin/logs"
status=0
running=0
pids=()
names=()
for h in "${harnesses[@]}"; do
  echo "fuzz: $h for ${secs}s (log: $bin/logs/$h.log)"
  FUZZ_SEED=${FUZZ_SEED:-0} FUZZ_KEEP_WORK=1 bash tests/fuzz/run.sh run "$bin" "$h" "$secs" >"$bin/logs/$h.log" 2>&1 &
  pids+=($!)
  names+=("$h")
  running=$((running + 1))
  if [ "$running" -ge "$jobs" ]; then
    wait "${pids[0]}" || { echo "fuzz: ${names[0]} FAILED (see $bin/logs/${names[0]}.log)"; status=1; }
    pids=("${pids[@]:1}")
    names=("${names[@]:1}")
    running=$((running - 1))
  fi
done
for i in "${!pids[@]}"; do
  wait "${pids[$i]}" || { echo "fuzz: ${names[$i]} FAILED (see $bin/logs/${names[$i]}.log)"; status=1; }
done
for h in "${harnesses[@]}"; do
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$bin/logs/$h.log" | tail -1)
  cov=$(grep -o 'cov: [0-9]*' "$bin/logs/$h.log" | tail -1)
  echo "fuzz: $h: ${execs:-?} inputs, ${cov:-cov: ?}, corpus $(ls "$bin/work/$h" 2>/dev/null | wc -l) files"
done
ls "$bin/artifacts" 2>/dev/null | sed 's/^/fuzz: artifact: /'
exit $status
