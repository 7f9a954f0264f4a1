#!/usr/bin/env python3
"""The soak of `primshade serve`: mixed traffic from several clients on 127.0.0.1 for a long
while, and a report of what happened (python3 standard library only; bench/soak.sh is the
usual way in).

Traffic, per client, picked at random by weight:
  render     a style from a fixed set (presets and variations of size, format, mesh): the
             set is larger than the response cache, so entries are evicted all along
  unique     a render of a style never seen before (a new cache key each time)
  upload     a small OBJ never seen before (201), or one seen before (200)
  mesh       a render of an uploaded mesh (deleted ones give 404)
  delete     a delete of an uploaded mesh (204), or of one already gone (404)
  bad        a malformed or invalid request: bad JSON, a bad field, bad base64url, an
             unknown route, a wrong method, a body over the limit, a broken mesh
  abort      a connection dropped by the client: in the middle of an upload, in the
             middle of the request head, or right after sending a render
  read       /healthz, /metrics, /v1/meshes, /v1/presets
Reported: requests answered per second over time, every non-2xx by request kind, status
and error code, transport failures, and the daemon's RSS over time (VmRSS, with
VmHWM; summed over the daemon and its render processes) against the bound its cache
settings give. The bound:
  RSS_base + cache_bytes + mesh_cache_bytes + workers x gpu_mesh_cache_bytes
           + (queue + workers + 2 x encoders) x largest frame (width x height x 4 x antialias^2)
where RSS_base is the high-water mark (VmHWM, as the peak is measured) of a warm-up that
takes every code path once (every preset at every size on every built-in mesh, both
formats, uploads, errors: every shader variant the GL driver builds, with the transient
memory of its compile, every render target at its largest, the libraries' lazy state)
less what the response and mesh caches hold at its end. With Mesa's shader cache cold (or
MESA_SHADER_CACHE_DISABLE=true) the warm-up compiles every program and RSS_base is far
larger than with it warm, where the programs are loaded instead (docs/SOAK.md). With llvmpipe or softpipe
the "GPU" mesh cache lives in the same process memory, hence its place in the bound. After the caches have filled, the RSS of
the second half of the run must not grow by more than 5 %: the check that fails the
run (exit status 1) when it does, or when the daemon dies or answers a 5xx other than
503, or the bound is exceeded.
"""
import argparse
import http.client
import json
import os
import random
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter, defaultdict

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
MiB = 1024 * 1024
sys.path.insert(0, os.path.join(ROOT, "tests", "http"))
from psdaemon import b64url, obj_grid  # noqa: E402  (the test suite's helpers)


def render_children(pid):
    """The daemon's render processes (not its short-lived import children)."""
    kids = []
    try:
        for task in os.listdir("/proc/%d/task" % pid):
            with open("/proc/%d/task/%s/children" % (pid, task)) as f:
                kids += [int(k) for k in f.read().split()]
    except OSError:
        pass
    out = []
    for k in kids:
        try:
            with open("/proc/%d/cmdline" % k, "rb") as f:
                if b"--render-child" in f.read():
                    out.append(k)
        except OSError:
            pass
    return out


def proc_status(pid):
    """VmRSS and VmHWM of the daemon plus its render processes (summed: the GL contexts'
    memory lives there)."""
    out = {}
    for p in [pid] + render_children(pid):
        try:
            with open("/proc/%d/status" % p) as f:
                for line in f:
                    k, _, v = line.partition(":")
                    if k in ("VmRSS", "VmHWM"):
                        out[k] = out.get(k, 0) + int(v.split()[0]) * 1024
        except OSError:
            pass
    return out


def metric(text, name):
    total = 0.0
    for line in text.splitlines():
        m = re.match(r"([a-zA-Z_:][a-zA-Z0-9_:]*)(\{[^}]*\})? (\S+)$", line)
        if m and m.group(1) == name:
            total += float(m.group(3))
    return total


class Daemon:
    def __init__(self, binary, args, log_path):
        self.data = tempfile.mkdtemp(prefix="ps-soak-")
        self.log = open(log_path, "w")
        self.proc = subprocess.Popen([binary, "serve", "--listen", "127.0.0.1:0", "--data-dir", self.data,
                                      "--no-access-log"] + args, stdin=subprocess.DEVNULL,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        self.port = None
        self.lines = []
        got = threading.Event()

        def read():
            for raw in self.proc.stderr:
                line = raw.decode("utf-8", "replace")
                self.log.write(line)
                self.lines.append(line.rstrip("\n"))
                m = re.search(r"listening on http://127\.0\.0\.1:(\d+)", line)
                if m and not got.is_set():
                    self.port = int(m.group(1))
                    got.set()
            self.log.flush()

        self.reader = threading.Thread(target=read, daemon=True)
        self.reader.start()
        if not got.wait(30):
            raise SystemExit("soak: the daemon did not start:\n" + "\n".join(self.lines))

    def request(self, method, path, body=None, headers=None, timeout=120):
        c = http.client.HTTPConnection("127.0.0.1", self.port, timeout=timeout)
        try:
            c.request(method, path, body=body, headers=headers or {})
            r = c.getresponse()
            data = r.read()
            return r.status, data, r.getheader("Content-Type") or ""
        finally:
            c.close()

    def metrics(self):
        return self.request("GET", "/metrics")[1].decode()

    def stop(self):
        self.proc.send_signal(signal.SIGTERM)
        try:
            code = self.proc.wait(120)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = "killed"
        self.reader.join(10)
        self.log.close()
        return code


class Soak:
    WEIGHTS = {"render": 40, "unique": 10, "upload": 7, "mesh": 8, "delete": 4, "bad": 13, "abort": 8, "read": 10}

    def __init__(self, d, clients, seconds, seed):
        self.d = d
        self.clients = clients
        self.seconds = seconds
        self.rng = random.Random(seed)
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.statuses = Counter()     # (kind, status, code) -> n
        self.failures = Counter()     # (kind, exception) -> n
        self.done = Counter()         # second -> answered requests
        self.kinds = Counter()
        self.uploaded = []            # ids, in upload order
        self.t0 = None
        self.styles = self.make_styles()

    SIZES = [48, 64, 96, 128, 192, 256]

    @staticmethod
    def presets():
        out = []
        for name in sorted(os.listdir(os.path.join(ROOT, "presets"))):
            if name.endswith(".json"):
                with open(os.path.join(ROOT, "presets", name)) as f:
                    out.append(json.load(f))
        return out

    @classmethod
    def preset_styles(cls, copies):
        """Every preset at every size and antialias, copies times (distinct backgrounds)."""
        out = []
        for c in range(copies):
            for i, p in enumerate(cls.presets()):
                for size in cls.SIZES:
                    for aa in (1, 2):
                        m = ("sphere", "torus", "blob", "knot")[(i + size + aa + c) % 4]
                        s = dict(p, width=size, height=size, antialias=aa, mesh="builtin:" + m,
                                 background="#%02x%02x%02x" % (c, i, size % 256))
                        out.append(s)
        return out

    def make_styles(self):
        presets = self.presets()
        meshes = ["builtin:sphere", "builtin:torus", "builtin:blob", "builtin:knot"]
        out = []
        r = random.Random(7)
        for i in range(600):  # more distinct keys than the response cache holds
            s = dict(r.choice(presets))
            size = r.choice(self.SIZES)
            s.update(width=size, height=size, mesh=r.choice(meshes), antialias=r.choice([1, 2]))
            s["background"] = "#%06x" % r.randrange(1 << 24)
            out.append((s, r.choice(["png", "png", "png", "jpeg"])))
        return out

    def record(self, kind, status, body=b"", ctype=""):
        code = ""
        if status >= 300 and ctype.startswith("application/json"):
            try:
                code = json.loads(body.decode())["error"]["code"]
            except (ValueError, KeyError, TypeError):
                code = "?"
        with self.lock:
            self.statuses[(kind, status, code)] += 1
            self.done[int(time.time() - self.t0)] += 1

    def fail(self, kind, e):
        with self.lock:
            self.failures[(kind, type(e).__name__)] += 1

    # ---------------------------------------------------------------- the requests
    def do_render(self, rng):
        s, fmt = rng.choice(self.styles)
        if rng.random() < 0.5:
            return self.d.request("POST", "/v1/render?format=" + fmt, json.dumps(s).encode(),
                                  {"Content-Type": "application/json"})
        return self.d.request("GET", "/v1/render?format=%s&style=%s" % (fmt, b64url(s)))

    def do_unique(self, rng):
        s = {"width": rng.choice([32, 64, 128]), "height": 64, "antialias": 1, "mesh": "builtin:torus",
             "background": "#%06x" % rng.randrange(1 << 24),
             "lights": [{"direction": [rng.uniform(-1, 1), rng.uniform(0.1, 1), 1]}],
             "layers": [{"extent": 180, "color": "#203040"},
                        {"falloff": rng.uniform(0, 90), "cutoff": 90 + rng.uniform(0, 90), "color": "#d08040"}]}
        return self.d.request("POST", "/v1/render", json.dumps(s).encode(), {"Content-Type": "application/json"})

    def do_upload(self, rng):
        with self.lock:
            again = self.uploaded and rng.random() < 0.2
            n = len(self.uploaded)
        body = obj_grid(8 + n % 24, z=(n if not again else 0) * 0.001)
        st, data, ct = self.d.request("POST", "/v1/meshes", body, {"Content-Type": "model/obj"})
        if st in (200, 201):
            with self.lock:
                self.uploaded.append(json.loads(data.decode())["id"])
        return st, data, ct

    def do_mesh(self, rng):
        with self.lock:
            mid = rng.choice(self.uploaded) if self.uploaded else "builtin:blob"
        s = {"mesh": mid, "width": 64, "height": 64, "antialias": 1, "lights": [{"direction": [0.3, 0.6, 1]}],
             "layers": [{"extent": 180, "color": "#102030"}, {"color": "#e0a060"}]}
        return self.d.request("POST", "/v1/render", json.dumps(s).encode(), {"Content-Type": "application/json"})

    def do_delete(self, rng):
        with self.lock:
            mid = self.uploaded.pop(rng.randrange(len(self.uploaded))) if self.uploaded and rng.random() < 0.8 \
                else "sha256:" + "%064x" % rng.getrandbits(256)
        return self.d.request("DELETE", "/v1/meshes/" + mid)

    def do_bad(self, rng):
        J = {"Content-Type": "application/json"}
        k = rng.randrange(8)
        if k == 0:
            return self.d.request("POST", "/v1/render", b'{"width": 64,, }', J)
        if k == 1:
            return self.d.request("POST", "/v1/render", b'{"layers": [{"falloff": 40, "cutoff": 20}]}', J)
        if k == 2:
            return self.d.request("GET", "/v1/render?style=%%%%not-base64")
        if k == 3:
            return self.d.request("GET", "/v1/nothing/here")
        if k == 4:
            return self.d.request("PUT", "/v1/render", b"{}", J)
        if k == 5:
            return self.d.request("POST", "/v1/validate", b" " * (1024 * 1024 + 10), J)
        if k == 6:
            return self.d.request("POST", "/v1/meshes", b"ply\nformat ascii 1.0\nelement vertex 99999999\nend_header\n",
                                  {"Content-Type": "model/ply"})
        return self.d.request("POST", "/v1/render", json.dumps({"width": 9000, "height": 9000}).encode(), J)

    def do_abort(self, rng):
        s = socket.create_connection(("127.0.0.1", self.d.port), timeout=30)
        try:
            k = rng.randrange(3)
            if k == 0:    # in the middle of an upload
                s.sendall(b"POST /v1/meshes HTTP/1.1\r\nHost: x\r\nContent-Type: model/obj\r\n"
                          b"Content-Length: 200000\r\n\r\n" + b"v 0 0 0\n" * 2000)
            elif k == 1:  # in the middle of the request head
                s.sendall(b"GET /v1/render?style=eyJ3aWR0aCI6IDY0fQ HTTP/1.1\r\nHost: x\r\nAcc")
            else:         # a render the client does not wait for
                body = json.dumps({"width": 96, "height": 96, "background": "#%06x" % rng.randrange(1 << 24)}).encode()
                s.sendall(b"POST /v1/render HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
                          b"Content-Length: %d\r\n\r\n%s" % (len(body), body))
            time.sleep(rng.uniform(0, 0.05))
            if rng.random() < 0.5:
                s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, b"\x01\x00\x00\x00\x00\x00\x00\x00")
        finally:
            s.close()
        return None

    def do_read(self, rng):
        return self.d.request("GET", rng.choice(["/healthz", "/metrics", "/v1/meshes", "/v1/presets", "/readyz"]))

    def client(self, k):
        rng = random.Random(self.rng.random() + k)
        kinds = list(self.WEIGHTS)
        weights = [self.WEIGHTS[x] for x in kinds]
        while not self.stop.is_set():
            kind = rng.choices(kinds, weights)[0]
            with self.lock:
                self.kinds[kind] += 1
            try:
                r = getattr(self, "do_" + kind)(rng)
                if r is None:
                    with self.lock:
                        self.statuses[(kind, "dropped", "")] += 1
                else:
                    self.record(kind, *r)
            except (OSError, http.client.HTTPException) as e:
                self.fail(kind, e)

    def run(self, sample_every, on_sample):
        self.t0 = time.time()
        threads = [threading.Thread(target=self.client, args=(k,), daemon=True) for k in range(self.clients)]
        for t in threads:
            t.start()
        next_sample = self.t0
        while time.time() - self.t0 < self.seconds:
            if time.time() >= next_sample:
                on_sample(time.time() - self.t0)
                next_sample += sample_every
            if self.d.proc.poll() is not None:
                break
            time.sleep(0.2)
        on_sample(time.time() - self.t0)
        self.stop.set()
        for t in threads:
            t.join(180)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--primshade", default=os.environ.get("PRIMSHADE", os.path.join(ROOT, "build", "primshade")))
    ap.add_argument("--seconds", type=float, default=float(os.environ.get("SOAK_SECONDS", "600")))
    ap.add_argument("--clients", type=int, default=int(os.environ.get("SOAK_CLIENTS", "6")))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cache-mib", type=int, default=16)
    ap.add_argument("--mesh-cache-mib", type=int, default=16)
    ap.add_argument("--gpu-mesh-cache-mib", type=int, default=8)
    ap.add_argument("--queue", type=int, default=16)
    ap.add_argument("--sample", type=float, default=10.0, help="seconds between samples")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--log", default=os.path.join(tempfile.gettempdir(), "primshade-soak.log"))
    a = ap.parse_args()
    encoders = 2
    args = ["--workers", str(a.workers), "--encoders", str(encoders), "--queue", str(a.queue),
            "--cache-bytes", "%dM" % a.cache_mib, "--mesh-cache-bytes", "%dM" % a.mesh_cache_mib,
            "--gpu-mesh-cache-bytes", "%dM" % a.gpu_mesh_cache_mib, "--max-pixels", str(256 * 256),
            "--max-connections", "128"]
    d = Daemon(a.primshade, args, a.log)
    deadline = time.time() + 60
    while time.time() < deadline:
        try:
            if d.request("GET", "/readyz", timeout=10)[0] == 200:
                break
        except OSError:
            pass
        time.sleep(0.2)
    # Warm-up: every built-in mesh rendered by every worker at the largest size (programs
    # built, render targets at their largest, meshes resident), both formats, a few
    # uploads and errors: so that RSS_warm holds what every code path allocates once and
    # keeps (libraries' lazy state, thread arenas), and what is left is the caches.
    def warm_render(i, m, fmt):
        d.request("POST", "/v1/render?format=" + fmt,
                  json.dumps({"mesh": "builtin:" + m, "width": 256, "height": 256, "antialias": 2,
                              "background": "#00%02x%02x" % (i, len(fmt))}).encode())
    jobs = [threading.Thread(target=warm_render, args=(i, m, fmt)) for i in range(a.workers * 2)
            for m in ("sphere", "torus", "blob", "knot") for fmt in ("png", "jpeg")]
    for t in jobs:
        t.start()
    for t in jobs:
        t.join()
    # ...and every preset at every size the soak uses, on each context: the GL driver
    # builds shader variants per pipeline state (llvmpipe JIT-compiles each one once,
    # megabytes apiece); their number is bounded by the style features, not the traffic.
    warm_styles = Soak.preset_styles(2)
    def warm_presets(k):
        for s in warm_styles[k::8]:
            d.request("POST", "/v1/render", json.dumps(s).encode(), {"Content-Type": "application/json"})
    jobs = [threading.Thread(target=warm_presets, args=(k,)) for k in range(8)]
    for t in jobs:
        t.start()
    for t in jobs:
        t.join()
    for i in range(4):
        st, body, _ = d.request("POST", "/v1/meshes", obj_grid(8 + i, 100 + i), {"Content-Type": "model/obj"})
        if st == 201:
            d.request("DELETE", "/v1/meshes/" + json.loads(body.decode())["id"])
    d.request("POST", "/v1/render", b"{,", {"Content-Type": "application/json"})
    time.sleep(1)
    st = proc_status(d.proc.pid)
    warm, warm_hwm = st.get("VmRSS", 0), st.get("VmHWM", 0)
    m = d.metrics()
    cached = metric(m, "primshade_response_cache_bytes") + metric(m, "primshade_mesh_cache_bytes")
    # What is not a CPU-side cache (the GPU caches stay in: they are not reported), from the
    # warm-up's high-water mark, the measure the peak is taken in: compiling a shading
    # program holds LLVM's memory for a moment, tens of MiB that are freed after it and so
    # are not in the RSS at the end of the warm-up, but are in every later peak.
    base = warm_hwm - cached
    frame = 256 * 256 * 4 * 4  # the largest frame: max pixels, RGBA8, antialias 2 (4 samples)
    bound = (base + (a.cache_mib + a.mesh_cache_mib + a.workers * a.gpu_mesh_cache_mib) * MiB
             + (a.queue + a.workers + 2 * encoders) * frame)

    soak = Soak(d, a.clients, a.seconds, a.seed)
    samples = []
    prev = {"t": 0.0, "n": 0}

    def on_sample(t):
        st = proc_status(d.proc.pid)
        try:
            m = d.metrics()
        except OSError:
            m = ""
        with soak.lock:
            n = sum(soak.done.values())
        rate = (n - prev["n"]) / (t - prev["t"]) if t - prev["t"] > 0.5 else None
        prev.update(t=t, n=n)
        samples.append({"t": t, "rss": st.get("VmRSS", 0), "hwm": st.get("VmHWM", 0), "rate": rate,
                        "cache": metric(m, "primshade_response_cache_bytes"),
                        "mesh_cache": metric(m, "primshade_mesh_cache_bytes"),
                        "store": metric(m, "primshade_mesh_store_meshes"),
                        "queue": metric(m, "primshade_render_queue_depth")})

    soak.run(a.sample, on_sample)
    final_status = proc_status(d.proc.pid)
    try:
        final_metrics = d.metrics()
    except OSError:
        final_metrics = ""
    alive = d.proc.poll() is None
    code = d.stop()

    # ---------------------------------------------------------------- the report
    total = sum(soak.done.values())
    dur = samples[-1]["t"] if samples else a.seconds
    ok = sum(n for (k, s, c), n in soak.statuses.items() if isinstance(s, int) and 200 <= s < 400)
    print("## Soak: %d s, %d clients, %d workers (%s)" % (round(dur), a.clients, a.workers,
                                                         time.strftime("%Y-%m-%d %H:%M")))
    print()
    print("Settings: `--cache-bytes %dM --mesh-cache-bytes %dM --gpu-mesh-cache-bytes %dM --queue %d "
          "--max-pixels 65536 --max-connections 128`; renders 48² to 256², antialias 1 or 2, PNG and JPEG." %
          (a.cache_mib, a.mesh_cache_mib, a.gpu_mesh_cache_mib, a.queue))
    print()
    print("Requests answered: %d (%.1f/s), of which 2xx/3xx %d; connections dropped on purpose: %d." %
          (total, total / max(dur, 1e-9), ok, sum(n for (k, s, c), n in soak.statuses.items() if s == "dropped")))
    print()
    print("### Throughput and memory over time")
    print()
    print("| t (s) | answered/s | RSS (MiB) | peak RSS (MiB) | response cache (MiB) | mesh cache (MiB) | uploads stored | queue |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for s in samples:
        print("| %.0f | %s | %.1f | %.1f | %.1f | %.2f | %d | %d |" % (s["t"], "-" if s["rate"] is None else "%.1f" % s["rate"],
                                                                        s["rss"] / MiB, s["hwm"] / MiB,
                                                                        s["cache"] / MiB, s["mesh_cache"] / MiB,
                                                                        s["store"], s["queue"]))
    print()
    print("### Every answer that was not 2xx, by cause")
    print()
    print("| request | status | code | count |")
    print("| --- | ---: | --- | ---: |")
    for (k, s, c), n in sorted(soak.statuses.items(), key=lambda x: (x[0][0], str(x[0][1]), x[0][2])):
        if isinstance(s, int) and not 200 <= s < 300:
            print("| %s | %d | %s | %d |" % (k, s, c or "-", n))
    for (k, e), n in sorted(soak.failures.items()):
        print("| %s | (transport) | %s | %d |" % (k, e, n))
    print()
    print("Requests sent by kind: " + ", ".join("%s %d" % (k, soak.kinds[k]) for k in Soak.WEIGHTS))
    print()
    print("### Memory bound")
    print()
    rss0 = samples[0]["rss"] if samples else 0
    rss_end = samples[-1]["rss"] if samples else 0
    half = [s for s in samples if s["t"] >= dur / 2]
    growth = (half[-1]["rss"] - half[0]["rss"]) / max(half[0]["rss"], 1) if len(half) >= 2 else 0.0
    peak = max([s["hwm"] for s in samples] + [final_status.get("VmHWM", 0)])
    print("RSS after the warm-up: %.1f MiB, its high-water mark %.1f MiB; of that, %.1f MiB in the response and mesh "
          "caches, so RSS_base = %.1f MiB; at the start of the soak %.1f MiB; at the end %.1f MiB; peak %.1f MiB." %
          (warm / MiB, warm_hwm / MiB, cached / MiB, base / MiB, rss0 / MiB, rss_end / MiB, peak / MiB))
    print()
    print("Bound = RSS_base + cache %d MiB + mesh cache %d MiB + %d x GPU mesh cache %d MiB + (queue %d + workers %d + "
          "2 x encoders %d) x frame %.1f MiB = **%.1f MiB**." %
          (a.cache_mib, a.mesh_cache_mib, a.workers, a.gpu_mesh_cache_mib, a.queue, a.workers, encoders,
           frame / MiB, bound / MiB))
    print()
    print("RSS growth over the second half of the run (caches full): %+.1f %% (limit +5 %%)." % (100 * growth))
    print()
    fivexx = sum(n for (k, s, c), n in soak.statuses.items() if isinstance(s, int) and s >= 500 and s != 503)
    problems = []
    if not alive:
        problems.append("the daemon died during the soak (exit %s)" % d.proc.returncode)
    if code != 0:
        problems.append("the daemon exited %s after SIGTERM" % code)
    if fivexx:
        problems.append("%d answers were 5xx other than 503" % fivexx)
    if peak > bound:
        problems.append("peak RSS %.1f MiB is over the bound %.1f MiB" % (peak / MiB, bound / MiB))
    if growth > 0.05:
        problems.append("RSS grew by %.1f %% over the second half" % (100 * growth))
    if metric(final_metrics, "primshade_response_cache_bytes") > a.cache_mib * MiB:
        problems.append("the response cache holds more than its bound")
    print("Result: " + ("**pass**: no 5xx but 503, the daemon exited 0 after SIGTERM, peak RSS under the bound, "
                        "and RSS flat once the caches were full." if not problems else "**FAIL**: " + "; ".join(problems)))
    print()
    print("(daemon log: %s)" % a.log)
    return 0 if not problems else 1


if __name__ == "__main__":
    sys.exit(main())
