#!/bin/sh
# bench/scaling.sh — what a frame costs against triangles, pixels, layers and antialias, in
# process (`primshade bench --quick --tsv`: warm context, median of RUNS frames, full and
# floor side by side), written as TSV files and drawn as PNG plots by bench/scaling.gp.
#
# usage: bench/scaling.sh [OUTDIR]     (default docs/perf)
# env:   PRIMSHADE (default build-bench/primshade), RUNS (default 7; the largest frames use
#        fewer), BACKEND (auto), GNUPLOT (gnuplot; without it only the TSV files are written)
#
# Series (six-layer style bench/styles/six.json unless said; the floor is the same mesh and
# size with a flat one-colour shader):
#   triangles.tsv  256x256, antialias 2: real meshes (assimp's spider 1.3k, the bunny 3.7k,
#                  2CylinderEngine 110k) and built-ins at subdivision 0..2 (sphere 65k..1M,
#                  knot 131k..2.1M), with the bunny's camera
#   pixels.tsv     the bunny, antialias 1, 128² .. 4096²
#   layers.tsv     the bunny, 512², antialias 1, the style's layers repeated to 1..16
#   antialias.tsv  the bunny, 256², antialias 1..4
# Columns: x, full frame ms, floor frame ms, encode ms (PNG, daemon default), full/floor.
set -eu
PS_ROOT=$(cd "$(dirname "$0")/.." && pwd)
. "$PS_ROOT/bench/lib.sh"
OUTDIR=${1:-$PS_ROOT/docs/perf}
RUNS=${RUNS:-7}
BACKEND=${BACKEND:-auto}
[ -x "$PRIMSHADE" ] || { echo "bench/scaling.sh: no primshade at $PRIMSHADE (set PRIMSHADE)" >&2; exit 2; }
mkdir -p "$OUTDIR"
work=$(mktemp -d "${TMPDIR:-/tmp}/ps-scaling.XXXXXX")
trap 'rm -rf "$work"' EXIT INT TERM
lib=$work/lib
mkdir -p "$lib"
cp "$PS_ROOT/bench/data/bunny.obj" "/usr/share/assimp/models/OBJ/spider.obj" \
    "/usr/share/assimp/models/glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb" "$lib/"
SIX=$PS_ROOT/bench/styles/six.json

one() { # label runs [bench flags...]: prints "label full floor encode ratio triangles"
    _label=$1
    _runs=$2
    shift 2
    "$PRIMSHADE" bench "$SIX" --mesh-dir "$lib" --backend "$BACKEND" --runs "$_runs" --quick --tsv "$@" > "$work/one.tsv"
    awk -F'\t' -v l="$_label" '
        $1 == "full_frame" { f = $2 } $1 == "floor_frame" { fl = $2 } $1 == "full_encode" { e = $2 }
        $1 == "triangles" { t = $2 } $1 ~ /^# renderer/ { r = $2 } $1 ~ /^# backend/ { b = $2 }
        END { printf "%s\t%.3f\t%.3f\t%.3f\t%.2f\t%s\n", l, f, fl, e, (fl > 0 ? f / fl : 0), t }' "$work/one.tsv"
}
header() { printf '# %s\n# backend: %s\n# machine: %s\n%s\tfull_ms\tfloor_ms\tencode_ms\tfull_over_floor\t%s\n' \
    "$1" "$(sed -n 's/^# backend\t//p' "$work/probe.tsv"), $(sed -n 's/^# renderer\t//p' "$work/probe.tsv")" "$(ps_machine)" "$2" \
    "${3:-triangles}"; }

"$PRIMSHADE" bench "$SIX" --mesh-dir "$lib" --backend "$BACKEND" --runs 1 --quick --tsv > "$work/probe.tsv"
echo "scaling: $(sed -n 's/^# renderer\t//p' "$work/probe.tsv"), $RUNS runs a point, into $OUTDIR"

{
    header "cost against triangles: 256x256, antialias 2, six layers" "triangles" "mesh"
    for m in spider.obj bunny.obj 2CylinderEngine.glb; do
        r=$(one "$m" "$RUNS" --mesh "$m")
        printf '%s\t%s\n' "$(echo "$r" | cut -f6)" "$(echo "$r" | cut -f2-5)" | awk -F'\t' -v m="$m" '{ print $0 "\t" m }'
    done
    for m in sphere knot; do
        printf '\n\n' # a new gnuplot data block (index) per family
        for d in 0 1 2; do
            n=$RUNS
            [ "$d" -eq 2 ] && n=3
            r=$(one "$m/$d" "$n" --mesh "builtin:$m" --subdivide "$d")
            printf '%s\t%s\n' "$(echo "$r" | cut -f6)" "$(echo "$r" | cut -f2-5)" | awk -F'\t' -v m="builtin:$m/$d" '{ print $0 "\t" m }'
        done
    done
} > "$OUTDIR/triangles.tsv"
echo "  triangles.tsv"

{
    header "cost against pixels: the bunny, antialias 1, six layers" "pixels"
    for s in 128 256 512 1024 2048 4096; do
        n=$RUNS
        [ "$s" -ge 2048 ] && n=3
        r=$(one "$s" "$n" --width "$s" --height "$s" --antialias 1)
        echo "$r" | awk -F'\t' -v s="$s" '{ printf "%d\t%s\t%s\t%s\t%s\t%s\n", s * s, $2, $3, $4, $5, $6 }'
    done
} > "$OUTDIR/pixels.tsv"
echo "  pixels.tsv"

{
    header "cost against layers: the bunny, 512x512, antialias 1" "layers"
    for l in 1 2 4 6 8 12 16; do
        one "$l" "$RUNS" --width 512 --height 512 --antialias 1 --layers "$l"
    done
} > "$OUTDIR/layers.tsv"
echo "  layers.tsv"

{
    header "cost against the antialias factor: the bunny, 256x256, six layers" "antialias"
    for a in 1 2 3 4; do
        one "$a" "$RUNS" --antialias "$a"
    done
} > "$OUTDIR/antialias.tsv"
echo "  antialias.tsv"

GNUPLOT=${GNUPLOT:-gnuplot}
if command -v "$GNUPLOT" > /dev/null; then
    (cd "$OUTDIR" && "$GNUPLOT" -e "title_suffix='$(sed -n 's/^# renderer\t//p' "$work/probe.tsv" | sed "s/'//g")'" \
        "$PS_ROOT/bench/scaling.gp")
    echo "  plots: $(cd "$OUTDIR" && ls ./*.png | tr '\n' ' ')"
else
    echo "bench/scaling.sh: gnuplot not installed (apt-get install gnuplot-nox): no plots" >&2
fi
