#!/bin/sh
# bench/thumbnails.sh — thumbnails per second for a folder of meshes: `primshade
# thumbnails` (one process for the folder) against f3d called once per file, the way
# thumbnail pipelines drive it today.
#
# usage: bench/thumbnails.sh [FOLDER]
#   FOLDER  meshes to render (default: a folder built from assimp's test models,
#           COPIES copies of 8 meshes of five formats, 0.1k to 121k triangles)
# env: PRIMSHADE (default build/primshade), STYLE (default presets/cartoon.json),
#      SIZE (default 256), COPIES (default 5), JOBS (primshade -j, default: cores),
#      MODELS (default /usr/share/assimp/models)
#
# Both tools render SIZE x SIZE PNGs of the same files. primshade runs with --force (every
# mesh rendered, nothing skipped) and its time includes process start, GL context and
# shader set-up; then a second run shows what an unchanged folder costs (everything
# skipped). f3d (Debian's f3d package) needs an X server: all of its runs share one
# Xvfb started by xvfb-run, so the figure is f3d's per-process cost, not Xvfb's start.
# Install with: apt-get install f3d xvfb xauth. Without them only primshade is measured.
set -eu

here=$(cd "$(dirname "$0")/.." && pwd)
PRIMSHADE=${PRIMSHADE:-$here/build/primshade}
STYLE=${STYLE:-$here/presets/cartoon.json}
SIZE=${SIZE:-256}
COPIES=${COPIES:-5}
MODELS=${MODELS:-/usr/share/assimp/models}
JOBS=${JOBS:-$(nproc)}

[ -x "$PRIMSHADE" ] || { echo "bench/thumbnails.sh: no primshade at $PRIMSHADE (set PRIMSHADE)" >&2; exit 2; }

work=$(mktemp -d "${TMPDIR:-/tmp}/ps-thumbs-bench.XXXXXX")
trap 'rm -rf "$work"' EXIT

if [ $# -ge 1 ]; then
    folder=$1
else
    folder=$work/meshes
    i=1
    while [ "$i" -le "$COPIES" ]; do
        mkdir -p "$folder/$i"
        for m in OBJ/spider.obj PLY/Wuson.ply PLY/cube.ply STL/Spider_binary.stl STL/sphereWithHole.stl \
                 OFF/Cube.off glTF2/BoxTextured-glTF-Binary/BoxTextured.glb \
                 glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb; do
            cp "$MODELS/$m" "$folder/$i/"
        done
        i=$((i + 1))
    done
fi

files=$(find "$folder" -type f \( -iname '*.obj' -o -iname '*.ply' -o -iname '*.stl' -o -iname '*.off' \
        -o -iname '*.gltf' -o -iname '*.glb' -o -iname '*.fbx' -o -iname '*.dae' -o -iname '*.3ds' \) | sort)
n=$(printf '%s\n' "$files" | grep -c . || true)
[ "$n" -gt 0 ] || { echo "bench/thumbnails.sh: no meshes in $folder" >&2; exit 2; }

now() { date +%s.%N; }
rate() { awk -v n="$1" -v t="$2" 'BEGIN { printf "%.1f", (t > 0 ? n / t : 0) }'; }
secs() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.2f", b - a }'; }

echo "meshes: $n in $folder, ${SIZE}x${SIZE}, style $(basename "$STYLE"), $(nproc) cores"

t0=$(now)
"$PRIMSHADE" thumbnails --style "$STYLE" --size "${SIZE}x${SIZE}" -j "$JOBS" --force -o "$work/ps" "$folder" \
    >"$work/ps.out" 2>"$work/ps.err" || true
t1=$(now)
ok=$(sed -n 's/^thumbnails: \([0-9]*\) rendered.*/\1/p' "$work/ps.out")
t=$(secs "$t0" "$t1")
echo "primshade thumbnails (one process):  ${ok:-0}/$n rendered in ${t} s = $(rate "${ok:-0}" "$t") per second"

t0=$(now)
"$PRIMSHADE" thumbnails --style "$STYLE" --size "${SIZE}x${SIZE}" -j "$JOBS" -o "$work/ps" "$folder" \
    >"$work/ps2.out" 2>&1 || true
t1=$(now)
sk=$(sed -n 's/^thumbnails: [0-9]* rendered, \([0-9]*\) skipped.*/\1/p' "$work/ps2.out")
echo "primshade thumbnails, unchanged:     ${sk:-0}/$n skipped in $(secs "$t0" "$t1") s"

if command -v f3d >/dev/null 2>&1 && command -v xvfb-run >/dev/null 2>&1; then
    mkdir -p "$work/f3d"
    printf '%s\n' "$files" >"$work/list"
    t0=$(now)
    # One X server for the whole loop; one f3d process per file.
    xvfb-run -a sh -c '
        i=0; ok=0
        while IFS= read -r f; do
            i=$((i + 1))
            if f3d --resolution "$1,$1" --output "$2/$i.png" "$f" >/dev/null 2>&1 && [ -s "$2/$i.png" ]; then
                ok=$((ok + 1))
            fi
        done <"$3"
        echo "$ok" >"$2/ok"' sh "$SIZE" "$work/f3d" "$work/list"
    t1=$(now)
    fok=$(cat "$work/f3d/ok" 2>/dev/null || echo 0)
    t=$(secs "$t0" "$t1")
    echo "f3d, one process per file (Xvfb):    $fok/$n rendered in ${t} s = $(rate "$fok" "$t") per second"
else
    echo "f3d: not measured (needs the f3d and xvfb packages: apt-get install f3d xvfb xauth)"
fi
