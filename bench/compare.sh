#!/bin/sh
# bench/compare.sh — the same `primshade bench` on several binaries, interleaved (A B C A B C
# ...) so that the machine's noise falls on all alike: the before/after of a change.
#
# usage: bench/compare.sh STYLE.json NAME=BINARY... [-- BENCH FLAGS...]
# env:   RUNS (frames per bench, default 15), REPS (rounds, default 3)
# Prints, per binary, the median over the rounds of each stage's median (ms), and the
# frame time relative to the first binary.
set -eu
PS_ROOT=$(cd "$(dirname "$0")/.." && pwd)
RUNS=${RUNS:-15}
REPS=${REPS:-3}
style=$1
shift
bins=
while [ $# -gt 0 ] && [ "$1" != -- ]; do bins="$bins $1"; shift; done
[ "${1:-}" = -- ] && shift
work=$(mktemp -d "${TMPDIR:-/tmp}/ps-compare.XXXXXX")
trap 'rm -rf "$work"' EXIT INT TERM
r=1
while [ $r -le "$REPS" ]; do
    for nb in $bins; do
        name=${nb%%=*}
        bin=${nb#*=}
        "$bin" bench "$style" --runs "$RUNS" --quick --tsv "$@" | awk -F'\t' -v n="$name" '$1 !~ /^#/ && NF >= 6 { print n "\t" $1 "\t" $2 }' >> "$work/all.tsv"
    done
    r=$((r + 1))
done
# "curvature + shading": builds before the curvature moved into the shading pass timed
# it as a pass of its own; the sum compares with the shading of the builds after.
echo "| binary | geometry | curvature + shading | readback | frame | floor frame | full/floor | encode | frame vs first |"
echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"
for nb in $bins; do
    name=${nb%%=*}
    m() { awk -F'\t' -v n="$name" -v k="$1" '$1 == n && $2 == k { print $3 }' "$work/all.tsv" | sort -n |
        awk '{ v[NR] = $1 } END { if (NR == 0) print "-"; else printf "%.2f", (v[int((NR + 1) / 2)] + v[int(NR / 2) + 1]) / 2 }'; }
    f=$(m full_frame)
    [ -z "${first:-}" ] && first=$f
    cs=$(awk -v a="$(m full_curvature)" -v b="$(m full_shading)" 'BEGIN { printf "%.2f", (a == "-" ? 0 : a) + b }')
    printf '| %s | %s | %s | %s | %s | %s | %s | %s | %s |\n' "$name" "$(m full_geometry)" "$cs" \
        "$(m full_readback)" "$f" "$(m floor_frame)" \
        "$(awk -v a="$f" -v b="$(m floor_frame)" 'BEGIN { printf "%.2f", (b > 0 ? a / b : 0) }')" "$(m full_encode)" \
        "$(awk -v a="$f" -v b="$first" 'BEGIN { printf "%.2fx", (b > 0 ? a / b : 0) }')"
done
