#!/usr/bin/python3
"""tests/bench/test_targets.py — bench/targets.py's verdicts on load tables made up for it.

The concurrency target is judged per core that the single worker (one llvmpipe thread)
used: its throughput / its daemon_cores x the machine's cores x 0.9. These tables put the
16-connection point just above and just below that line, where the older reading (2x the
worker's throughput, whatever cores it used) would call both missed, and check the
fallback to that reading for tables without CPU columns.
"""
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TARGETS = os.path.join(ROOT, "bench", "targets.py")
CORES = os.cpu_count() or 1
COLS = ["workers", "lp_threads", "conns", "mode", "ok_per_s", "p50_ms", "p99_ms", "ok", "s503", "s5xx",
        "other", "peak_rss_mib", "rest_rss_mib", "daemon_cores", "cpu_ms_per_req", "machine_busy_cores",
        "contexts"]
failures = 0


def check(what, ok):
    global failures
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        failures += 1


def judge(rows, cols=COLS):
    with tempfile.TemporaryDirectory() as d:
        with open(os.path.join(d, "load.tsv"), "w") as f:
            f.write("\t".join(cols) + "\n")
            for r in rows:
                f.write("\t".join(str(r[c]) for c in cols) + "\n")
        out = subprocess.run([sys.executable, TARGETS, d], capture_output=True, text=True)
        if out.returncode != 0:
            print(out.stderr)
        return out.returncode, out.stdout


def row(workers, lp, conns, ok_per_s, cores_used):
    return {"workers": workers, "lp_threads": lp, "conns": conns, "mode": "render", "ok_per_s": ok_per_s,
            "p50_ms": 10, "p99_ms": 20, "ok": 100, "s503": 0, "s5xx": 0, "other": 0, "peak_rss_mib": 300,
            "rest_rss_mib": 250, "daemon_cores": cores_used,
            "cpu_ms_per_req": round(1000 * cores_used / ok_per_s, 1), "machine_busy_cores": cores_used,
            "contexts": "processes"}


def concurrency_line(text):
    lines = [l for l in text.splitlines() if l.startswith("| concurrency 16")]
    return lines[0] if len(lines) == 1 else ""


# the one-thread worker: 55.4/s on 1.16 cores (47.76/s a core); at one connection 44.7/s on
# 0.97 (46.1/s a core): the better of the two per core is the reference
per_core = 55.4 / 1.16
goal = 0.9 * per_core * CORES
single = [row(1, 1, 1, 44.7, 0.97), row(1, 1, 4, 55.4, 1.16)]

rc, text = judge(single + [row(2, 2, 16, round(goal * 1.02, 1), min(CORES, 1.91))])
line = concurrency_line(text)
check("targets.py runs on a load table alone (rc %d)" % rc, rc == 0)
check("2%% above 0.9 x the per-core throughput x %d cores is met: %s" % (CORES, line), line.endswith("| **met** |"))
check("the row names the per-core reference (55.4/s ÷ 1.16 cores)", "55.4/s ÷ 1.16 cores" in line)
check("the row gives the goal %.1f/s" % goal, ("= %.1f/s" % goal) in line)
strict = 100 * round(goal * 1.02, 1) / (55.4 * CORES)
check("and the share of %d x the one-thread worker (%.0f%%)" % (CORES, strict), ("(%.0f%% of %d ×" % (strict, CORES)) in line)

rc, text = judge(single + [row(2, 2, 16, round(goal * 0.98, 1), min(CORES, 1.91))])
line = concurrency_line(text)
check("2%% below it is not met: %s" % line, rc == 0 and line.endswith("| **not met** |"))

# a table without the CPU columns (older runs): 2 x the one-thread worker's throughput
cols = [c for c in COLS if c not in ("daemon_cores", "cpu_ms_per_req", "machine_busy_cores")]
old_goal = 0.9 * 55.4 * CORES
rc, text = judge(single + [row(2, 2, 16, round(old_goal * 1.02, 1), 1.9)], cols)
line = concurrency_line(text)
check("without CPU columns the goal is 0.9 × 55.4 × %d = %.1f/s: %s" % (CORES, old_goal, line),
      rc == 0 and ("= %.1f/s" % old_goal) in line and line.endswith("| **met** |"))
rc, text = judge(single + [row(2, 2, 16, round(old_goal * 0.98, 1), 1.9)], cols)
check("and below it, not met", rc == 0 and concurrency_line(text).endswith("| **not met** |"))

# a 5xx anywhere is a missed target
bad = row(2, 2, 16, round(goal * 1.02, 1), 1.9)
bad["s5xx"] = 1
rc, text = judge(single + [bad])
check("one 5xx: the 5xx target not met", rc == 0 and any(l.startswith("| no 5xx") and l.endswith("| **not met** |")
                                                        for l in text.splitlines()))

sys.exit(1 if failures else 0)
