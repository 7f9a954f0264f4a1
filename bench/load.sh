#!/bin/sh
# bench/load.sh — HTTP load on `primshade serve`: POST /v1/render driven by wrk at
# several concurrencies, for each daemon configuration (workers x llvmpipe threads).
#
# usage: bench/load.sh [STYLE.json]          (default bench/styles/six.json: the bunny, 256²)
# env:   PRIMSHADE     the binary (default build-bench/primshade)
#        DURATION      seconds per point (default 8)
#        CONNS         concurrencies (default "1 4 16")
#        CONFIGS       WORKERS:LP_NUM_THREADS[:t] (default "1:1 1:2 2:1 2:2 1:2:t 2:2:t"; 0
#                      threads means the daemon's default; :t runs the workers' contexts
#                      as threads of the daemon, --no-render-processes, else each is in a
#                      render process of its own, the daemon's default)
#        OUT           also write the TSV of the results there
#
# Every request renders: the daemon runs with --cache-bytes 0 (one extra point, "cache",
# runs identical requests with the cache on, to show what a hit costs). For each point:
# requests per second answered 200, latency p50/p99 (wrk's, per request, including the
# queue), 503 count, other 5xx, the daemon's peak RSS during that point (VmHWM, reset
# before each point), the CPU the daemon used (all its threads, /proc/PID/stat utime +
# stime: cores on average and milliseconds per request answered) and how busy the whole
# machine was (/proc/stat: cores not idle, wrk and other tenants included). RSS at rest (ready, nothing rendered) and its largest mappings are
# printed per configuration. Loopback only.
set -eu
PS_ROOT=$(cd "$(dirname "$0")/.." && pwd)
. "$PS_ROOT/bench/lib.sh"
STYLE=${1:-$PS_ROOT/bench/styles/six.json}
DURATION=${DURATION:-8}
CONNS=${CONNS:-1 4 16}
CONFIGS=${CONFIGS:-1:1 1:2 2:1 2:2 1:2:t 2:2:t}
command -v wrk > /dev/null || { echo "bench/load.sh: wrk is not installed (apt-get install wrk)" >&2; exit 2; }
[ -x "$PRIMSHADE" ] || { echo "bench/load.sh: no primshade at $PRIMSHADE (set PRIMSHADE)" >&2; exit 2; }

work=$(mktemp -d "${TMPDIR:-/tmp}/ps-load.XXXXXX")
trap 'ps_daemon_stop; rm -rf "$work"' EXIT INT TERM
tsv=$work/load.tsv
printf 'workers\tlp_threads\tconns\tmode\tok_per_s\tp50_ms\tp99_ms\tok\ts503\ts5xx\tother\tpeak_rss_mib\trest_rss_mib\tdaemon_cores\tcpu_ms_per_req\tmachine_busy_cores\tcontexts\n' > "$tsv"

echo "**HTTP load: $(basename "$STYLE"), ${DURATION} s per point**"
echo
echo "machine: $(ps_machine)"

TCK=$(getconf CLK_TCK)
# CPU ticks of a process (all threads: utime + stime; the fields after the ") " of comm)
cpu_ticks() { # summed over the daemon and its render processes
    for _p in $(ps_tree "$1"); do sed 's/^.*) //' "/proc/$_p/stat" 2> /dev/null; done | awk '{ s += $12 + $13 } END { print s + 0 }'
}
# ticks the machine's cores were not idle (user nice system irq softirq steal)
busy_ticks() { awk '$1 == "cpu" { print $2 + $3 + $4 + $7 + $8 + $9; exit }' /proc/stat; }
now_s() { date +%s.%N; }

point() { # conns mode workers threads rest contexts
    ps_hwm_reset "$PS_PID"
    _c0=$(cpu_ticks "$PS_PID") _b0=$(busy_ticks) _t0=$(now_s)
    _r=$(wrk -t 1 -c "$1" -d "${DURATION}s" --timeout 30s -s "$PS_ROOT/bench/render.lua" "$PS_URL" -- "$STYLE" \
        $([ "$2" = render ] && echo unique) 2> /dev/null | sed -n 's/^RESULT //p')
    _c1=$(cpu_ticks "$PS_PID") _b1=$(busy_ticks) _t1=$(now_s)
    _hwm=$(ps_hwm_kb "$PS_PID")
    eval "$_r"
    _cpu=$(awk -v c0="$_c0" -v c1="$_c1" -v b0="$_b0" -v b1="$_b1" -v t0="$_t0" -v t1="$_t1" -v k="$TCK" -v n="$ok" \
        'BEGIN { s = (c1 - c0) / k; w = t1 - t0; printf "%.2f\t%.1f\t%.2f", s / w, (n > 0 ? 1000 * s / n : 0), (b1 - b0) / k / w }')
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%.1f\t%.1f\t%s\t%s\n' "$3" "$4" "$1" "$2" "$ok_per_s" "$p50_ms" \
        "$p99_ms" "$ok" "$s503" "$s5xx" "$other" "$(echo "$_hwm" | awk '{ print $1 / 1024 }')" "$5" "$_cpu" "$6" >> "$tsv"
    printf '| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %.0f | %s |\n' "$6" "$3" "$4" "$1" "$2" "$ok_per_s" "$p50_ms" \
        "$p99_ms" "$s503" "$s5xx" "$(echo "$_hwm" | awk '{ print $1 / 1024 }')" "$(echo "$_cpu" | sed 's/\t/ | /g')"
}

header_done=
for cfg in $CONFIGS; do
    w=${cfg%%:*}
    t=${cfg#*:}
    ctx=processes
    flag=--render-processes
    case $t in *:t) t=${t%:t} ctx=threads flag=--no-render-processes ;; esac
    ps_daemon_start "$work/d" --workers "$w" --llvmpipe-threads "$t" --cache-bytes 0 $flag || exit 1
    if [ -z "$header_done" ]; then
        echo "backend, renderer: $(ps_daemon_renderer)"
        echo
        echo "| contexts | workers | LP threads | connections | requests | ok/s | p50 ms | p99 ms | 503 | other 5xx | peak RSS MiB | daemon CPU, cores | CPU ms per request | machine busy, cores |"
        echo "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
        header_done=1
    fi
    rest=$(ps_rss_kb "$PS_PID" | awk '{ print $1 / 1024 }')
    echo "rest $ctx $w:$t $rest MiB (PSS $(ps_pss_kb "$PS_PID" | awk '{ print $1 / 1024 }') MiB, $(ps_tree "$PS_PID" | wc -l) processes): $(ps_rss_top "$PS_PID" 5)" >> "$work/rest.txt"
    # one request first, so that the mesh import is not in the measured time, then a second
    # of load so that every worker has uploaded the mesh and compiled its programs
    curl -sf -o /dev/null --data-binary @"$STYLE" -H 'Content-Type: application/json' "$PS_URL/v1/render"
    wrk -t 1 -c $((2 * w)) -d 1s -s "$PS_ROOT/bench/render.lua" "$PS_URL" -- "$STYLE" unique > /dev/null 2>&1
    for c in $CONNS; do point "$c" render "$w" "$t" "$rest" "$ctx"; done
    echo "after $ctx $w:$t $(ps_rss_kb "$PS_PID" | awk '{ print $1 / 1024 }') MiB (PSS $(ps_pss_kb "$PS_PID" | awk '{ print $1 / 1024 }') MiB): $(ps_rss_top "$PS_PID" 5)" >> "$work/rest.txt"
    ps_daemon_stop
done
# the response cache: identical requests, default configuration
ps_daemon_start "$work/d" || exit 1
rest=$(ps_rss_kb "$PS_PID" | awk '{ print $1 / 1024 }')
curl -sf -o /dev/null --data-binary @"$STYLE" -H 'Content-Type: application/json' "$PS_URL/v1/render"
point 16 cache default default "$rest" processes
ps_daemon_stop
echo
echo "RSS at rest (ready, nothing rendered) and after the load, largest mappings:"
sed 's/^/    /' "$work/rest.txt"
[ -n "${OUT:-}" ] && cp "$tsv" "$OUT"
exit 0
