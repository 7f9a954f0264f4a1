#!/bin/sh
# bench/peers.sh — the tools users would pick instead, on the same meshes and sizes, in the
# same run, next to the daemon answering the same request; prints per-image times and the
# ratios peer / primshade.
#
# usage: bench/peers.sh
# env:   PRIMSHADE (default build-bench/primshade), RUNS (cold tools, default 5),
#        WARM_RUNS (warm forms, default 10), DURATION (daemon, seconds per point, default 4),
#        OUT (also write the TSV there), SKIP (space-separated: f3d screenshot-glb
#        model-viewer blender), PEERS_ALSO (NAME=BINARY...: more primshade binaries that
#        answer the same requests after the first, e.g. one with a proposed patch)
#
# Workloads: the npm bunny (bench/data/bunny.glb, 3,674 triangles) at 256x256 and at
# 1600x1200, and assimp-testmodels' 2CylinderEngine.glb at 256x256. Peers:
#   f3d             Debian's f3d, once per image (--output, --resolution), all runs inside
#                   one Xvfb (its Debian build needs an X server): a whole process each.
#   screenshot-glb  @shopify/screenshot-glb 4.2.1 (bench/node_modules) with Debian's chromium
#                   and model-viewer 1.12.1 given locally with -p: a whole process each.
#   model-viewer    warm: one Chromium page fed model after model (peers/modelviewer_warm.mjs).
#   blender         warm: one background Blender, Workbench engine (peers/blender_warm.py).
#   primshade       the daemon (2 workers, the default) answering POST /v1/render with a
#                   one-layer style (a plain lit mesh, as the peers draw) and the six-layer
#                   one (antialias 2 at 256x256, 1 at 1600x1200), response cache off: per
#                   image at concurrency 1 (latency, median) and at concurrency 4 (1 / the
#                   throughput: what an image costs when the machine is kept busy).
# Each figure is a median over its runs. The peers' first image (start-up) is not counted
# in the warm forms. Loopback only.
set -eu
PS_ROOT=$(cd "$(dirname "$0")/.." && pwd)
. "$PS_ROOT/bench/lib.sh"
RUNS=${RUNS:-5}
WARM_RUNS=${WARM_RUNS:-10}
DURATION=${DURATION:-4}
SKIP=${SKIP:-}
ENGINE=${ENGINE:-/usr/share/assimp/models/glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb}
[ -x "$PRIMSHADE" ] || { echo "bench/peers.sh: no primshade at $PRIMSHADE (set PRIMSHADE)" >&2; exit 2; }
skip() { case " $SKIP " in *" $1 "*) return 0 ;; esac; return 1; }

work=$(mktemp -d "${TMPDIR:-/tmp}/ps-peers.XXXXXX")
trap 'ps_daemon_stop; rm -rf "$work"' EXIT INT TERM
lib=$work/lib
mkdir -p "$lib" "$work/img"
cp "$PS_ROOT/bench/data/bunny.glb" "$lib/"
cp "$ENGINE" "$lib/engine.glb"
tsv=$work/peers.tsv
printf 'workload\ttool\tform\tms_per_image\tp10\tp90\n' > "$tsv"

# name mesh width height
WORKLOADS="bunny-256 bunny.glb 256 256
bunny-1600x1200 bunny.glb 1600 1200
engine-256 engine.glb 256 256"

median() { sort -n | awk '{ v[NR] = $1 } END { if (NR == 0) { print "nan"; exit } i = (NR + 1) / 2; printf "%.1f", (v[int(i)] + v[int(i + 0.5)]) / 2 }'; }
pct() { sort -n | awk -v p="$1" '{ v[NR] = $1 } END { if (NR == 0) { print "nan"; exit } x = 1 + p * (NR - 1); i = int(x); f = x - i; printf "%.1f", (i < NR ? v[i] + f * (v[i + 1] - v[i]) : v[NR]) }'; }
record() { # workload tool form file-of-ms
    printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$1" "$2" "$3" "$(median < "$4")" "$(pct 0.1 < "$4")" "$(pct 0.9 < "$4")" >> "$tsv"
}
now_ns() { date +%s%N; }

echo "**Peers: per-image times, same meshes and sizes, one run**"
echo
echo "machine: $(ps_machine)"

# --- f3d: a whole process per image, inside one Xvfb
if ! skip f3d && command -v f3d > /dev/null && command -v xvfb-run > /dev/null; then
    echo "$WORKLOADS" > "$work/wl"
    cat > "$work/f3d.sh" << 'EOS'
#!/bin/sh
while read -r name mesh w h; do
    i=0
    while [ $i -lt "$RUNS" ]; do
        t0=$(date +%s%N)
        f3d --output "$IMG/f3d-$name.png" --resolution "$w,$h" "$LIB/$mesh" > /dev/null 2>&1 || echo "f3d failed on $mesh" >&2
        t1=$(date +%s%N)
        echo "$(( (t1 - t0) / 1000 ))" | awk '{ printf "%.1f\n", $1 / 1000 }' >> "$OUTD/f3d-$name.ms"
        i=$((i + 1))
    done
done < "$WL"
EOS
    RUNS=$RUNS IMG=$work/img LIB=$lib OUTD=$work WL=$work/wl xvfb-run -a -s "-screen 0 1920x1280x24" sh "$work/f3d.sh"
    echo "$WORKLOADS" | while read -r name mesh w h; do record "$name" f3d "process per image" "$work/f3d-$name.ms"; done
    f3d_version=$(f3d --version 2>/dev/null | head -1)
else
    echo "f3d: skipped (not installed: apt-get install f3d xvfb xauth)"
fi

# --- screenshot-glb: a whole process (and browser) per image
sg=$PS_ROOT/bench/node_modules/.bin/screenshot-glb
mv=$PS_ROOT/bench/node_modules/@google/model-viewer/dist/model-viewer.min.js
if ! skip screenshot-glb && [ -x "$sg" ] && [ -x /usr/bin/chromium ]; then
    echo "$WORKLOADS" | while read -r name mesh w h; do
        i=0
        while [ $i -lt "$RUNS" ]; do
            t0=$(now_ns)
            PUPPETEER_EXECUTABLE_PATH=/usr/bin/chromium "$sg" -i "$lib/$mesh" -o "$work/img/sg-$name.png" -w "$w" -h "$h" \
                -p "$mv" > /dev/null 2>&1 || echo "screenshot-glb failed on $mesh" >&2
            t1=$(now_ns)
            echo "$(( (t1 - t0) / 1000 ))" | awk '{ printf "%.1f\n", $1 / 1000 }' >> "$work/sg-$name.ms"
            i=$((i + 1))
        done
        record "$name" screenshot-glb "process per image" "$work/sg-$name.ms"
    done
else
    echo "screenshot-glb: skipped (run npm ci in bench/ and install chromium)"
fi

# --- model-viewer, warm: one page for all images of one size
if ! skip model-viewer && [ -f "$mv" ] && [ -x /usr/bin/chromium ]; then
    for size in 256x256 1600x1200; do
        models="$lib/bunny.glb"
        [ "$size" = 256x256 ] && models="$models $lib/engine.glb"
        # shellcheck disable=SC2086
        node "$PS_ROOT/bench/peers/modelviewer_warm.mjs" --size "$size" --runs "$WARM_RUNS" $models 2>&1 |
            sed -n 's/^RESULT //p' > "$work/mv-$size.txt"
        while read -r line; do
            eval "$line"
            name=${model%.glb}-${width}
            [ "$width" = 1600 ] && name=${model%.glb}-1600x1200
            printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$name" model-viewer "warm page" "$median_ms" "$p10_ms" "$p90_ms" >> "$tsv"
        done < "$work/mv-$size.txt"
    done
else
    echo "model-viewer warm: skipped (run npm ci in bench/ and install chromium)"
fi

# --- Blender, warm: one background process per size
if ! skip blender && command -v blender > /dev/null; then
    for size in 256x256 1600x1200; do
        models="$lib/bunny.glb"
        [ "$size" = 256x256 ] && models="$models $lib/engine.glb"
        brun=$(( WARM_RUNS / 3 > 2 ? WARM_RUNS / 3 : 2 ))
        # shellcheck disable=SC2086
        blender -b --factory-startup --python "$PS_ROOT/bench/peers/blender_warm.py" -- --size "$size" --runs "$brun" \
            --out "$work/img" $models 2> /dev/null | sed -n 's/^RESULT //p' > "$work/bl-$size.txt"
        while read -r line; do
            eval "$line"
            name=${model%.glb}-${width}
            [ "$width" = 1600 ] && name=${model%.glb}-1600x1200
            printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$name" blender "warm process (Workbench)" "$median_ms" "$p10_ms" "$p90_ms" >> "$tsv"
        done < "$work/bl-$size.txt"
    done
    blender_version=$(blender --version 2>/dev/null | head -1)
else
    echo "blender: skipped (not installed: apt-get install blender python3-numpy)"
fi

# --- primshade: the daemon, same meshes and sizes (and PEERS_ALSO's binaries after it)
for daemon in "primshade=$PRIMSHADE" ${PEERS_ALSO:-}; do
    dname=${daemon%%=*}
    PS_BIN=${daemon#*=}
    MESH_DIR=$lib
    ps_daemon_start "$work/d" --cache-bytes 0 || exit 1
    [ "$dname" = primshade ] && renderer=$(ps_daemon_renderer)
    echo "$WORKLOADS" | while read -r name mesh w h; do
        aa=2
        [ "$w" -gt 256 ] && aa=1
        for st in one six; do
            "$PS_ROOT/bench/variant.py" "$PS_ROOT/bench/styles/$st.json" mesh="$mesh" width="$w" height="$h" antialias="$aa" \
                > "$work/$name-$st.json"
            s=$work/$name-$st.json
            curl -sf -o "$work/img/ps-$name-$st.png" --data-binary @"$s" -H 'Content-Type: application/json' "$PS_URL/v1/render"
            wrk -t 1 -c 4 -d 1s -s "$PS_ROOT/bench/render.lua" "$PS_URL" -- "$s" unique > /dev/null 2>&1
            eval "$(wrk -t 1 -c 1 -d "${DURATION}s" --timeout 30s -s "$PS_ROOT/bench/render.lua" "$PS_URL" -- "$s" unique 2> /dev/null | sed -n 's/^RESULT //p')"
            printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$name" "$dname-$st" "daemon, 1 connection" "$p50_ms" "$p50_ms" "$p90_ms" >> "$tsv"
            eval "$(wrk -t 1 -c 4 -d "${DURATION}s" --timeout 30s -s "$PS_ROOT/bench/render.lua" "$PS_URL" -- "$s" unique 2> /dev/null | sed -n 's/^RESULT //p')"
            per=$(awk -v r="$ok_per_s" 'BEGIN { printf "%.1f", (r > 0 ? 1000 / r : 0) }')
            printf '%s\t%s\t%s\t%s\t%s\t%s\n' "$name" "$dname-$st" "daemon, 4 connections (1/throughput)" "$per" "$per" "$per" >> "$tsv"
        done
    done
    ps_daemon_stop
done

echo "primshade: $renderer; f3d: ${f3d_version:-not run}; ${blender_version:-Blender not run}; screenshot-glb 4.2.1, model-viewer 1.12.1, $(/usr/bin/chromium --version 2>/dev/null | head -1)"
echo
# The table, and the ratios: each tool's time over primshade's six-layer time per image at
# 4 connections (the service's cost per image) and at 1 connection (its latency).
awk -F'\t' '
    NR == 1 { next }
    { key = $1 SUBSEP $2 SUBSEP $3; ms[key] = $4; rows[++n] = key; wl[$1] = 1
      if ($2 == "primshade-six" && $3 ~ /4 connections/) best[$1] = $4
      if ($2 == "primshade-six" && $3 ~ /1 connection$/) lat[$1] = $4 }
    END {
        print "| workload | tool | form | ms per image | tool / primshade six-layer (4 conn.) | tool / primshade six-layer (1 conn.) |"
        print "| --- | --- | --- | --- | --- | --- |"
        for (i = 1; i <= n; i++) {
            split(rows[i], k, SUBSEP)
            r1 = (best[k[1]] > 0 ? sprintf("%.1f", ms[rows[i]] / best[k[1]]) : "-")
            r2 = (lat[k[1]] > 0 ? sprintf("%.1f", ms[rows[i]] / lat[k[1]]) : "-")
            printf "| %s | %s | %s | %.1f | %s | %s |\n", k[1], k[2], k[3], ms[rows[i]], r1, r2
        }
    }' "$tsv"
[ -n "${OUT:-}" ] && cp "$tsv" "$OUT"
exit 0
