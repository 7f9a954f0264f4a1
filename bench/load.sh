#!/bin/sh
# bench/load.sh — HTTP load on `primshade serve`: POST /v1/render driven by wrk at
# several concurrencies, for each daemon configuration (workers x llvmpipe threads).
#
# usage: bench/load.sh [STYLE.json]          (default bench/styles/six.json: the bunny, 256²)
# env:   PRIMSHADE     the binary (default build-bench/primshade)
#        DURATION      seconds per point (default 8)
#        CONNS         concurrencies (default "1 4 16")
#        CONFIGS       WORKERS:LP_NUM_THREADS pairs (default "1:1 1:2 2:1 2:2"; 0 threads
#                      means Mesa's default, one per core)
#        OUT           also write the TSV of the results there
#
# Every request renders: the daemon runs with --cache-bytes 0 (one extra point, "cache",
# runs identical requests with the cache on, to show what a hit costs). For each point:
# requests per second answered 200, latency p50/p99 (wrk's, per request, including the
# queue), 503 count, other 5xx, and the daemon's peak RSS during that point (VmHWM, reset
# before each point). RSS at rest (ready, nothing rendered) and its largest mappings are
# printed per configuration. Loopback only.
set -eu
PS_ROOT=$(cd "$(dirname "$0")/.." && pwd)
. "$PS_ROOT/bench/lib.sh"
STYLE=${1:-$PS_ROOT/bench/styles/six.json}
DURATION=${DURATION:-8}
CONNS=${CONNS:-1 4 16}
CONFIGS=${CONFIGS:-1:1 1:2 2:1 2:2}
command -v wrk > /dev/null || { echo "bench/load.sh: wrk is not installed (apt-get install wrk)" >&2; exit 2; }
[ -x "$PRIMSHADE" ] || { echo "bench/load.sh: no primshade at $PRIMSHADE (set PRIMSHADE)" >&2; exit 2; }

work=$(mktemp -d "${TMPDIR:-/tmp}/ps-load.XXXXXX")
trap 'ps_daemon_stop; rm -rf "$work"' EXIT INT TERM
tsv=$work/load.tsv
printf 'workers\tlp_threads\tconns\tmode\tok_per_s\tp50_ms\tp99_ms\tok\ts503\ts5xx\tother\tpeak_rss_mib\trest_rss_mib\n' > "$tsv"

echo "**HTTP load: $(basename "$STYLE"), ${DURATION} s per point**"
echo
echo "machine: $(ps_machine)"

point() { # conns mode workers threads rest
    ps_hwm_reset "$PS_PID"
    _r=$(wrk -t 1 -c "$1" -d "${DURATION}s" --timeout 30s -s "$PS_ROOT/bench/render.lua" "$PS_URL" -- "$STYLE" \
        $([ "$2" = render ] && echo unique) 2> /dev/null | sed -n 's/^RESULT //p')
    _hwm=$(ps_hwm_kb "$PS_PID")
    eval "$_r"
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%.1f\t%.1f\n' "$3" "$4" "$1" "$2" "$ok_per_s" "$p50_ms" \
        "$p99_ms" "$ok" "$s503" "$s5xx" "$other" "$(echo "$_hwm" | awk '{ print $1 / 1024 }')" "$5" >> "$tsv"
    printf '| %s | %s | %s | %s | %s | %s | %s | %s | %s | %.0f |\n' "$3" "$4" "$1" "$2" "$ok_per_s" "$p50_ms" \
        "$p99_ms" "$s503" "$s5xx" "$(echo "$_hwm" | awk '{ print $1 / 1024 }')"
}

header_done=
for cfg in $CONFIGS; do
    w=${cfg%%:*}
    t=${cfg#*:}
    ps_daemon_start "$work/d" --workers "$w" --llvmpipe-threads "$t" --cache-bytes 0 || exit 1
    if [ -z "$header_done" ]; then
        echo "backend, renderer: $(ps_daemon_renderer)"
        echo
        echo "| workers | LP threads | connections | requests | ok/s | p50 ms | p99 ms | 503 | other 5xx | peak RSS MiB |"
        echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
        header_done=1
    fi
    rest=$(ps_rss_kb "$PS_PID" | awk '{ print $1 / 1024 }')
    echo "rest $w:$t $rest MiB: $(ps_rss_top "$PS_PID" 5)" >> "$work/rest.txt"
    # one request first, so that the mesh import is not in the measured time, then a second
    # of load so that every worker has uploaded the mesh and compiled its programs
    curl -sf -o /dev/null --data-binary @"$STYLE" -H 'Content-Type: application/json' "$PS_URL/v1/render"
    wrk -t 1 -c $((2 * w)) -d 1s -s "$PS_ROOT/bench/render.lua" "$PS_URL" -- "$STYLE" unique > /dev/null 2>&1
    for c in $CONNS; do point "$c" render "$w" "$t" "$rest"; done
    echo "after $w:$t $(ps_rss_kb "$PS_PID" | awk '{ print $1 / 1024 }') MiB: $(ps_rss_top "$PS_PID" 5)" >> "$work/rest.txt"
    ps_daemon_stop
done
# the response cache: identical requests, default configuration
ps_daemon_start "$work/d" || exit 1
rest=$(ps_rss_kb "$PS_PID" | awk '{ print $1 / 1024 }')
curl -sf -o /dev/null --data-binary @"$STYLE" -H 'Content-Type: application/json' "$PS_URL/v1/render"
point 16 cache default default "$rest"
ps_daemon_stop
echo
echo "RSS at rest (ready, nothing rendered) and after the load, largest mappings:"
sed 's/^/    /' "$work/rest.txt"
[ -n "${OUT:-}" ] && cp "$tsv" "$OUT"
exit 0
