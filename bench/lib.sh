# bench/lib.sh — helpers shared by the scripts in bench/ (sourced, POSIX sh).
#
# ps_daemon_start DIR [FLAGS...]  starts `primshade serve` on 127.0.0.1 (a free port; library
#                                 MESH_DIR, default bench/data), waits
#                                 until /readyz answers 200, sets PS_PID and PS_URL; the binary
#                                 is PS_BIN when set, else PRIMSHADE
# ps_daemon_stop                  SIGTERM, then waits for it
# ps_tree PID                     PID and its children (the daemon's render processes)
# ps_rss_kb PID / ps_hwm_kb PID   resident set / its peak, in KiB, from /proc, summed over
#                                 ps_tree (pages shared between them counted in each)
# ps_pss_kb PID                   proportional set (shared pages divided), summed over ps_tree
# ps_hwm_reset PID                resets the peaks (clear_refs 5) so that each phase has its own
# ps_rss_top PID N                the N mappings holding the most resident memory (over ps_tree)
# ps_machine                      one line: CPU model, cores, memory, kernel
: "${PRIMSHADE:=$PS_ROOT/build-bench/primshade}"

ps_daemon_start() {
    _dir=$1
    shift
    mkdir -p "$_dir/data"
    "${PS_BIN:-$PRIMSHADE}" serve --listen 127.0.0.1:0 --data-dir "$_dir/data" --mesh-dir "${MESH_DIR:-$PS_ROOT/bench/data}" \
        --no-access-log "$@" 2> "$_dir/daemon.log" &
    PS_PID=$!
    _i=0
    PS_URL=
    while [ $_i -lt 300 ]; do
        _port=$(sed -n 's|.*listening on http://127\.0\.0\.1:\([0-9]*\).*|\1|p' "$_dir/daemon.log" | head -1)
        if [ -n "$_port" ] && curl -sf -o /dev/null "http://127.0.0.1:$_port/readyz"; then
            PS_URL=http://127.0.0.1:$_port
            return 0
        fi
        kill -0 "$PS_PID" 2>/dev/null || break
        sleep 0.1
        _i=$((_i + 1))
    done
    echo "bench: the daemon did not become ready; its log:" >&2
    cat "$_dir/daemon.log" >&2
    kill "$PS_PID" 2>/dev/null
    return 1
}

ps_daemon_stop() {
    [ -n "${PS_PID:-}" ] || return 0
    kill -TERM "$PS_PID" 2>/dev/null && wait "$PS_PID" 2>/dev/null
    PS_PID=
}

ps_tree() { echo "$1"; pgrep -P "$1" 2> /dev/null || true; }
ps_sum_status() { # FIELD PID
    for _p in $(ps_tree "$2"); do awk -v f="$1:" '$1 == f { print $2 }' "/proc/$_p/status" 2> /dev/null; done |
        awk '{ s += $1 } END { print s + 0 }'
}
ps_rss_kb() { ps_sum_status VmRSS "$1"; }
ps_hwm_kb() { ps_sum_status VmHWM "$1"; }
ps_pss_kb() {
    for _p in $(ps_tree "$1"); do awk '$1 == "Pss:" { print $2 }' "/proc/$_p/smaps_rollup" 2> /dev/null; done |
        awk '{ s += $1 } END { print s + 0 }'
}
ps_hwm_reset() { for _p in $(ps_tree "$1"); do echo 5 > "/proc/$_p/clear_refs" 2> /dev/null || true; done; }

ps_rss_top() {
    for _p in $(ps_tree "$1"); do cat "/proc/$_p/smaps" 2> /dev/null; done | awk -v n="$2" '
        /^[0-9a-f]+-[0-9a-f]+ / { name = (NF >= 6 ? $6 : "[anonymous]"); sub(/.*\//, "", name); next }
        /^Rss:/ { rss[name] += $2 }
        END { for (k in rss) printf "%d %s\n", rss[k], k }' |
        sort -rn | head -n "$2" | awk '{ printf "%s %.1f MiB; ", $2, $1 / 1024 } END { print "" }'
}

ps_machine() {
    _cpu=$(sed -n 's/^model name[[:space:]]*: //p' /proc/cpuinfo | head -1)
    _mem=$(awk '/^MemTotal:/ { printf "%.0f GiB", $2 / 1048576 }' /proc/meminfo)
    echo "$_cpu, $(nproc) cores, $_mem, Linux $(uname -r)"
}

# The GL renderer the daemon's workers run on, from /readyz.
ps_daemon_renderer() {
    curl -s "$PS_URL/readyz" | sed -n 's/.*"backend":"\([^"]*\)","renderer":"\([^"]*\)".*/\1, \2/p' | head -1
}
