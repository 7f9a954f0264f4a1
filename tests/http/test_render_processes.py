"""Render processes: each worker's GL context lives in a child process (primshade-render),
so that a driver crash or hang costs one frame and a restart, never the daemon; they
render the same bytes as contexts inside the daemon, and they end with it."""
import os
import signal
import sys
import threading
import time
import unittest

sys.path.insert(0, os.path.dirname(__file__))
from psdaemon import ASSIMP_MODELS, Daemon, decode_png, small_style  # noqa: E402


def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is not alive either (its parent reaps it), once its threads are gone too: the
    # leader of a multi-threaded process shows Z while the others are still exiting, and
    # only then can it be reaped (llvmpipe's threads)
    try:
        with open("/proc/%d/status" % pid) as f:
            status = dict(line.split(":", 1) for line in f.read().splitlines() if ":" in line)
    except FileNotFoundError:
        return False
    return not (status["State"].strip().startswith("Z") and int(status["Threads"]) <= 1)


def workers(d):
    return d.get("/readyz").json()["workers"]


def wait_worker(d, index, pred, timeout=30):
    deadline = time.time() + timeout
    while time.time() < deadline:
        w = workers(d)[index]
        if pred(w):
            return w
        time.sleep(0.02)
    raise AssertionError("worker %d never reached the state wanted: %r\n%s" % (index, w, d.log()))


def minor_faults(pid):
    with open("/proc/%d/stat" % pid) as f:
        return int(f.read().rsplit(")", 1)[1].split()[7])


def status_kib(pid, field):
    with open("/proc/%d/status" % pid) as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise AssertionError("no %s in /proc/%d/status" % (field, pid))


def exe_of(pid):
    return os.path.basename(os.readlink("/proc/%d/exe" % pid))


class RenderProcesses(unittest.TestCase):
    def test_each_worker_has_its_own_render_process(self):
        with Daemon("--workers", "2") as d:
            ws = [wait_worker(d, i, lambda w: w["state"] == "ready" and w.get("pid")) for i in range(2)]
            pids = [w["pid"] for w in ws]
            self.assertEqual(len(set(pids)), 2)
            for pid in pids:
                self.assertNotEqual(pid, d.proc.pid)
                self.assertTrue(alive(pid))
                with open("/proc/%d/stat" % pid) as f:
                    ppid = int(f.read().rsplit(")", 1)[1].split()[1])
                self.assertEqual(ppid, d.proc.pid, "a render process is the daemon's child")
                self.assertEqual(exe_of(pid), "primshade-render")
            r = d.render(small_style(width=40, height=30))
            self.assertEqual(r.status, 200)
            self.assertFalse(decode_png(r.body).is_blank())
            # what a render process has mapped, after a frame: the driver and the renderer,
            # none of the libraries of importing, encoding or serving (the mesh module's
            # importer is a file of its own, core/mesh_import.c, that it does not link)
            for pid in pids:
                with open("/proc/%d/maps" % pid) as f:
                    libs = {line.split()[-1] for line in f if ".so" in line}
                self.assertTrue([l for l in libs if "libEGL" in l], libs)
                for name in ("libassimp", "libOpenImageIO", "libmicrohttpd", "libcurl", "libpng"):
                    self.assertFalse([l for l in libs if name in l], "a render process maps %s" % name)

    def test_same_pixels_as_contexts_in_the_daemon(self):
        style = small_style(width=96, height=64, antialias=2, mesh="builtin:knot")
        with Daemon("--workers", "1", "--cache-bytes", "0") as a:
            ra = a.render(style)
        with Daemon("--workers", "1", "--cache-bytes", "0", "--no-render-processes") as b:
            self.assertNotIn("pid", workers(b)[0])
            rb = b.render(style)
        self.assertEqual((ra.status, rb.status), (200, 200))
        self.assertEqual(decode_png(ra.body).max_difference(decode_png(rb.body)), 0)

    def test_a_crash_while_idle_costs_no_request(self):
        # In the sanitizer tree AddressSanitizer would catch the SIGSEGV sent below, report
        # it as a bug of the render process and abort: this one is sent on purpose, so the
        # render processes leave it to the kernel (the other options stay as the suite set).
        opts = os.environ.get("ASAN_OPTIONS", "")
        env = {"ASAN_OPTIONS": (opts + ":" if opts else "") + "handle_segv=0"}
        with Daemon("--workers", "1", "--cache-bytes", "0", env=env) as d:
            self.assertEqual(d.render(small_style(width=20, height=20)).status, 200)
            old = wait_worker(d, 0, lambda w: w.get("pid"))["pid"]
            os.kill(old, signal.SIGSEGV)
            deadline = time.time() + 10
            while alive(old) and time.time() < deadline:
                time.sleep(0.01)
            for i in range(3):  # the next request finds it gone, restarts it, and renders
                r = d.render(small_style(width=21 + i, height=20))
                self.assertEqual(r.status, 200, r)
                self.assertFalse(decode_png(r.body).is_blank())
            w = workers(d)[0]
            self.assertEqual((w["state"], w["rebuilds"]), ("ready", 1))
            self.assertNotEqual(w["pid"], old)
            self.assertEqual(d.metric("primshade_worker_rebuilds"), 1)
            self.assertIn("its render process ended while idle (signal 11", d.log())
            self.assertEqual(d.get("/healthz").status, 200)

    def test_a_crash_in_a_frame_fails_that_frame_only(self):
        # the render process is killed while it draws a frame far larger than the others
        with Daemon("--workers", "1", "--cache-bytes", "0") as d:
            self.assertEqual(d.render(small_style(width=16, height=16)).status, 200)
            pid = wait_worker(d, 0, lambda w: w.get("pid"))["pid"]
            result = {}

            def big():
                result["r"] = d.render(small_style(width=1024, height=1024, antialias=4, mesh="builtin:knot"))

            t = threading.Thread(target=big)
            t.start()
            time.sleep(0.3)  # in the frame: it takes seconds on llvmpipe
            os.kill(pid, signal.SIGKILL)
            t.join(60)
            r = result["r"]
            self.assertEqual(r.status, 503, r)
            self.assertEqual(r.json()["error"]["code"], "gl")
            self.assertIn("render process ended (signal 9", r.json()["error"]["message"])
            w = wait_worker(d, 0, lambda w: w["state"] == "ready" and w["rebuilds"] == 1)
            self.assertNotEqual(w["pid"], pid)
            r = d.render(small_style(width=17, height=16))
            self.assertEqual(r.status, 200)
            self.assertFalse(decode_png(r.body).is_blank())

    def test_a_hung_render_process_is_stopped_at_the_timeout(self):
        with Daemon("--workers", "1", "--cache-bytes", "0", "--render-timeout", "1") as d:
            self.assertEqual(d.render(small_style(width=16, height=16)).status, 200)
            pid = wait_worker(d, 0, lambda w: w.get("pid"))["pid"]
            os.kill(pid, signal.SIGSTOP)  # as if the driver deadlocked
            t0 = time.time()
            r = d.render(small_style(width=18, height=16))
            took = time.time() - t0
            self.assertEqual(r.status, 503, r)
            self.assertIn("took longer than 1 s", r.json()["error"]["message"])
            self.assertLess(took, 10)
            w = wait_worker(d, 0, lambda w: w["state"] == "ready" and w["rebuilds"] == 1)
            self.assertNotEqual(w["pid"], pid)
            self.assertFalse(alive(pid), "the hung process was killed")
            self.assertEqual(d.render(small_style(width=19, height=16)).status, 200)

    def test_idle_workers_build_the_programs_frames_asked_for(self):
        # A layer structure new to a worker is shaded by a stand-in (the program for the
        # style's features, the layers in a loop); the program specialised to each layer
        # is built when the worker is idle (render_prepare), in the render process and in
        # the daemon alike, and the frames after use it: the same pixels, one deferred frame.
        # At antialias 2 both shade 2x2 samples an invocation; at antialias 1 the stand-in
        # shades a pixel an invocation and the specialised program four, into four planes
        # (core/render.c), so the two paths must agree there too.
        style = small_style(width=97, height=83, layers=[
            {"extent": 180, "color": "#203040"},
            {"falloff": 40, "cutoff": 110, "enhancement": 20, "color": "#c08040"},
            {"falloff": 0, "cutoff": 0, "extent": 20, "specularity": 1, "color": "#ffffff", "blend": "add"},
        ])
        for mode, aa in (([], 2), (["--no-render-processes"], 2), ([], 1)):
            with self.subTest(mode=mode or "render processes", antialias=aa), \
                    Daemon("--workers", "1", *mode) as d:
                wait_worker(d, 0, lambda w: w["state"] == "ready")
                first = d.render(dict(style, time=0, antialias=aa))
                self.assertEqual(first.status, 200, first.body)
                self.assertEqual(d.metric("primshade_frames_deferred"), 1)
                time.sleep(1.5)  # idle: the worker builds the program the frame asked for
                second = d.render(dict(style, time=1, antialias=aa))
                self.assertEqual(second.status, 200, second.body)
                self.assertEqual(d.metric("primshade_frames_deferred"), 1, "the second frame is specialised")
                self.assertGreaterEqual(d.metric("primshade_render_prepared"), 1, d.log())
                a, b = decode_png(first.body), decode_png(second.body)
                self.assertLessEqual(max(abs(x - y) for x, y in zip(a.pixels, b.pixels)), 1)
                self.assertGreater(sum(a.pixels[0::a.channels]), 0)

    def test_frames_of_a_large_mesh_do_not_fault_memory_in_again(self):
        # The process that draws sets malloc's thresholds (rproc_tune_malloc): with glibc's
        # moving ones, the driver's buffers for a 110k-triangle mesh are given back to the
        # kernel after each frame and faulted in again by the next: 6,000-6,900 page faults
        # a frame here (1.15-1.25x the frame). With the settings a render process faults
        # none; the daemon with the contexts in its threads 30-40 (its HTTP threads fault
        # their buffers in). Before the settings kept one arena, that daemon faulted 2,300
        # a frame in two runs of three: the worker's thread arena mapped a second heap for
        # each frame's driver buffers and unmapped it after (server/rproc.h).
        glb = os.path.join(ASSIMP_MODELS, "glTF2", "2CylinderEngine-glTF-Binary", "2CylinderEngine.glb")
        with open(glb, "rb") as f:
            data = f.read()
        style = small_style(width=256, height=256, antialias=2, layers=[
            {"extent": 180, "color": "#203040"},
            {"falloff": 40, "cutoff": 110, "enhancement": 20, "color": "#c08040"},
        ])
        for mode in ([], ["--no-render-processes"]):
            with self.subTest(mode=mode or "render processes"), \
                    Daemon("--workers", "1", "--cache-bytes", "0", *mode) as d:
                up = d.post("/v1/meshes", data, headers={"Content-Type": "model/gltf-binary"})
                self.assertIn(up.status, (200, 201), up.body)
                st = dict(style, mesh=up.json()["id"])
                w = wait_worker(d, 0, lambda w: w["state"] == "ready")
                pid = w["pid"] if not mode else d.proc.pid
                for i in range(4):  # the mesh's upload, the programs, the heap's first growth
                    self.assertEqual(d.render(dict(st, time=i)).status, 200)
                time.sleep(1.5)     # the idle worker's specialised program, then steady frames
                self.assertEqual(d.render(dict(st, time=9)).status, 200)
                f0, n = minor_faults(pid), 8
                for i in range(n):
                    self.assertEqual(d.render(dict(st, time=10 + i)).status, 200)
                per_frame = (minor_faults(pid) - f0) / n
                if os.environ.get("PS_SANITIZED"):
                    continue  # ASan's allocator replaces glibc's (and ignores mallopt)
                self.assertLess(per_frame, 400 if mode else 200, "page faults a frame of the 110k-triangle mesh")

    def test_a_large_frame_gives_its_memory_back(self):
        # A frame whose render targets exceed --target-keep-bytes (1024x768 at antialias 2:
        # 3.1M samples, 94 MB of planes, which llvmpipe zeroes when it makes them) leaves
        # none of them behind: the worker, idle a second, shrinks them back (render_trim),
        # the process's RSS returns to what it was before but for the heap's growth (up to
        # 32 MiB kept free at its top, RPROC_TRIM_THRESHOLD: 17.5 MB here, 91 MB without
        # the trim), and the next frame counts the trim.
        small = small_style(width=128, height=128, antialias=2)
        big = dict(small, width=1024, height=768)
        for mode in ([], ["--no-render-processes"]):
            with self.subTest(mode=mode or "render processes"), \
                    Daemon("--workers", "1", "--cache-bytes", "0", "--target-keep-bytes", "16M", *mode) as d:
                w = wait_worker(d, 0, lambda w: w["state"] == "ready")
                pid = w["pid"] if not mode else d.proc.pid
                for i in range(3):
                    self.assertEqual(d.render(dict(small, time=i)).status, 200)
                time.sleep(1.5)  # the idle worker's specialised programs, then steady frames
                self.assertEqual(d.render(dict(small, time=9)).status, 200)
                time.sleep(0.5)
                rss0 = status_kib(pid, "VmRSS")
                r = d.render(dict(big, time=10))
                self.assertEqual(r.status, 200, r.body)
                self.assertEqual(int.from_bytes(r.body[16:20], "big"), 1024)  # the PNG's IHDR width
                deadline, rss = time.time() + 10, None
                while time.time() < deadline:
                    rss = status_kib(pid, "VmRSS")
                    if rss - rss0 <= 40 * 1024:
                        break
                    time.sleep(0.1)
                peak = status_kib(pid, "VmHWM")
                self.assertEqual(d.render(dict(small, time=11)).status, 200)
                self.assertEqual(d.metric("primshade_render_targets_trimmed"), 1, d.log())
                if os.environ.get("PS_SANITIZED"):
                    continue  # ASan's allocator holds freed blocks (its quarantine)
                self.assertGreater(peak - rss0, 64 * 1024, "the large frame did not show in the peak RSS")
                self.assertLessEqual(rss - rss0, 40 * 1024,
                                     "RSS %d KiB before the large frame, %d KiB 10 s after it (peak %d)" % (rss0, rss, peak))

    def test_render_processes_end_with_the_daemon(self):
        for sig in (signal.SIGTERM, signal.SIGKILL):
            d = Daemon("--workers", "2").start()
            d.wait_ready()
            pids = [wait_worker(d, i, lambda w: w.get("pid"))["pid"] for i in range(2)]
            if sig == signal.SIGTERM:
                self.assertEqual(d.stop(sig), 0)
            else:
                d.kill()
            deadline = time.time() + 10
            while any(alive(p) for p in pids) and time.time() < deadline:
                time.sleep(0.02)
            self.assertFalse(any(alive(p) for p in pids), "render processes outlived the daemon (%s)" % sig)


if __name__ == "__main__":
    unittest.main()
