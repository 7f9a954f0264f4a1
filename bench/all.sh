#!/bin/sh
# bench/all.sh — regenerates every table and plot of docs/PERFORMANCE.md, in one run.
#
# usage: bench/all.sh
# env:   PRIMSHADE   the binary measured (default build-bench/primshade)
#        BASELINE    optional: a binary to compare against (e.g. built from the last commit)
#        CANDIDATE   optional: a third binary (e.g. with a proposed patch applied)
#        QUICK=1     fewer runs and shorter load points (a smoke run, minutes less)
#        ONLY        some parts only: any of "stages compare load peers scaling" (the
#                    others' files are kept; the targets and the splice always run)
# Writes docs/perf/*.md, *.tsv and *.png, then splices the .md tables into
# docs/PERFORMANCE.md between its <!-- bench:NAME --> markers. Every part is bounded in
# time (about 14 minutes in all on 2 cores; QUICK=1 about 5).
set -eu
PS_ROOT=$(cd "$(dirname "$0")/.." && pwd)
. "$PS_ROOT/bench/lib.sh"
export PRIMSHADE
OUT=$PS_ROOT/docs/perf
mkdir -p "$OUT"
RUNS=15
LOAD_S=8
if [ "${QUICK:-0}" = 1 ]; then RUNS=5; LOAD_S=3; fi
work=$(mktemp -d "${TMPDIR:-/tmp}/ps-all.XXXXXX")
trap 'rm -rf "$work"' EXIT INT TERM
lib=$work/lib
mkdir -p "$lib"
cp "$PS_ROOT/bench/data/bunny.obj" "/usr/share/assimp/models/glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb" "$lib/"
t_start=$(date +%s)
part() { [ -z "${ONLY:-}" ] && return 0; case " $ONLY " in *" $1 "*) return 0 ;; esac; return 1; }

# --- where this ran
"$PRIMSHADE" bench "$PS_ROOT/bench/styles/one.json" --mesh-dir "$lib" --runs 1 --quick --tsv > "$work/probe.tsv"
backend=$(sed -n 's/^# backend\t//p' "$work/probe.tsv")
renderer=$(sed -n 's/^# renderer\t//p' "$work/probe.tsv")
glver=$(sed -n 's/^# gl_version\t//p' "$work/probe.tsv")
{
    echo "Measured $(date -u '+%Y-%m-%d %H:%M UTC') by \`bench/all.sh\` on: $(ps_machine);"
    echo "backend \`$backend\`, GL renderer \`$renderer\`, GL $glver; LP_NUM_THREADS ${LP_NUM_THREADS:-unset (Mesa's default: one thread per core)}."
    echo "GPU: not measured (no GPU lent to this task)."
} > "$OUT/machine.md"
echo "all: $(cat "$OUT/machine.md" | head -2 | tr '\n' ' ')"

# --- stages, in process
V=$PS_ROOT/bench/variant.py
S=$PS_ROOT/bench/styles
"$V" "$S/six.json" > "$work/six-256.json"
"$V" "$S/one.json" > "$work/one-256.json"
"$V" "$S/six.json" width=512 height=512 antialias=1 > "$work/six-512.json"
"$V" "$S/one.json" width=512 height=512 antialias=1 > "$work/one-512.json"
"$V" "$S/six.json" width=1600 height=1200 antialias=1 > "$work/six-1600.json"
"$V" "$S/one.json" width=1600 height=1200 antialias=1 > "$work/one-1600.json"
"$V" "$S/six.json" mesh=2CylinderEngine.glb > "$work/six-engine.json"
"$V" "$S/six.json" mesh=builtin:sphere > "$work/six-sphere.json"
# name file extra-flags
WL="bunny 256², aa 2, six layers|six-256|
bunny 256², aa 2, one layer|one-256|
bunny 512², aa 1, six layers|six-512|
bunny 512², aa 1, one layer|one-512|
bunny 1600×1200, aa 1, six layers|six-1600|
bunny 1600×1200, aa 1, one layer|one-1600|
2CylinderEngine 256², aa 2, six layers|six-engine|
sphere (1,046,528 triangles) 256², aa 2, six layers|six-sphere|--subdivide 2"
if part stages; then
{
    echo "| workload | triangles | parse + validate | mesh cold | mesh cold, sandboxed | mesh warm | geometry | shading (with the curvature) | readback | frame | encode | frame + encode | floor frame | floor + encode | full / floor (frame) | encode share |"
    echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
} > "$OUT/stages.md"
echo "$WL" | while IFS='|' read -r label file flags; do
    # shellcheck disable=SC2086
    "$PRIMSHADE" bench "$work/$file.json" --mesh-dir "$lib" --runs "$RUNS" --tsv $flags > "$OUT/stages-$file.tsv"
    awk -F'\t' -v l="$label" '
        $1 !~ /^#/ { v[$1] = $2 }
        END {
            f = "%.2f"
            printf "| %s | %s | " f " | " f " | %s | " f " | " f " | " f " | " f " | " f " | " f " | " f " | " f " | " f " | %.2f | %.2f |\n",
                l, v["triangles"], v["parse_validate"], v["mesh_cold"],
                ("mesh_cold_sandbox" in v ? sprintf(f, v["mesh_cold_sandbox"]) : "-"), v["mesh_warm"],
                v["full_geometry"], v["full_shading"], v["full_readback"], v["full_frame"],
                v["full_encode"], v["full_total"], v["floor_frame"], v["floor_total"], v["ratio_frame"], v["encode_share"]
        }' "$OUT/stages-$file.tsv" >> "$OUT/stages.md"
    echo "  stages: $label"
done
# PNG settings, from the 1600x1200 six-layer run
{
    echo "| settings | median ms | p10 | p90 | bytes | size vs default |"
    echo "| --- | --- | --- | --- | --- | --- |"
    awk -F'\t' '$1 ~ /^png_/ && NF == 5 { if (!b) b = $5; printf "| %s | %.2f | %.2f | %.2f | %d | %.2fx |\n", $1, $2, $3, $4, $5, $5 / b }' \
        "$OUT/stages-six-1600.tsv"
} > "$OUT/png.md"
fi

# the candidate's stages where the targets are judged
if [ -n "${CANDIDATE:-}" ] && part stages; then
    for file in six-512 six-1600; do
        "$CANDIDATE" bench "$work/$file.json" --mesh-dir "$lib" --runs "$RUNS" --quick --tsv > "$OUT/stages-candidate-$file.tsv"
    done
fi

# --- before/after, side by side
if [ -n "${BASELINE:-}" ] && part compare; then
    bins="baseline=$BASELINE current=$PRIMSHADE"
    [ -n "${CANDIDATE:-}" ] && bins="$bins candidate=$CANDIDATE"
    : > "$OUT/compare.md"
    for wl in six-256 one-256 six-1600 six-engine; do
        echo "**$wl** (ms, medians of $RUNS frames, median of 3 interleaved rounds)" >> "$OUT/compare.md"
        echo >> "$OUT/compare.md"
        # shellcheck disable=SC2086
        RUNS=$RUNS REPS=3 "$PS_ROOT/bench/compare.sh" "$work/$wl.json" $bins -- --mesh-dir "$lib" >> "$OUT/compare.md"
        echo >> "$OUT/compare.md"
        echo "  compare: $wl"
    done
fi

# --- HTTP load
if part load; then
    DURATION=$LOAD_S OUT=$OUT/load.tsv "$PS_ROOT/bench/load.sh" > "$OUT/load.md"
    echo "  load"
fi
# --- peers (the candidate binary, when given, answers the same requests too)
[ -n "${CANDIDATE:-}" ] && export PEERS_ALSO="candidate=$CANDIDATE"
if ! part peers; then
    :
elif [ "${QUICK:-0}" = 1 ]; then
    RUNS=2 WARM_RUNS=4 DURATION=2 OUT=$OUT/peers.tsv "$PS_ROOT/bench/peers.sh" > "$OUT/peers.md"
else
    RUNS=5 WARM_RUNS=10 DURATION=4 OUT=$OUT/peers.tsv "$PS_ROOT/bench/peers.sh" > "$OUT/peers.md"
fi
part peers && echo "  peers"
# --- scaling plots
if part scaling; then
    if [ "${QUICK:-0}" = 1 ]; then RUNS=3 "$PS_ROOT/bench/scaling.sh" "$OUT" > /dev/null; else RUNS=7 "$PS_ROOT/bench/scaling.sh" "$OUT" > /dev/null; fi
    echo "  scaling"
fi

"$PS_ROOT/bench/targets.py" "$OUT" > "$OUT/targets.md"
"$PS_ROOT/bench/splice.py" "$PS_ROOT/docs/PERFORMANCE.md" "$OUT"
echo "all: done in $(( $(date +%s) - t_start )) s; docs/PERFORMANCE.md updated"
