"""`primshade thumbnails`: a folder of real meshes to PNGs, locally and through a daemon.

The tree holds meshes of five formats from assimp's test models in nested folders, one
broken file (a truncated .glb) and two files that are not meshes. Checked: the PNGs land
at the right relative paths with the right size and are not blank; exactly one failure is
reported, naming the broken file, with exit status 1; a second run skips everything but
retries the broken file; a changed mesh, a deleted PNG and a changed style are rendered
again; usage errors exit 2. Then the same through --server against a real daemon on a
free port, including that meshes the daemon already holds are not uploaded again (its
access log on stderr shows no second POST /v1/meshes for them).

Env (set by ctest): PS_PRIMSHADE, PS_ASSIMP_MODELS, PS_TEST_OUT (optional).
"""
import json
import os
import pty
import re
import select
import shutil
import struct
import subprocess
import tempfile
import threading
import time
import unittest
import urllib.request
import zlib

PRIMSHADE = os.environ.get("PS_PRIMSHADE", "")
MODELS = os.environ.get("PS_ASSIMP_MODELS", "/usr/share/assimp/models")
W, H = 96, 64  # not square: catches width and height swapped
BACKGROUND = (0xF4, 0xEF, 0xE6)

# source in assimp's models -> path in the test tree
MESHES = {
    "OBJ/box.obj": "box.obj",
    "OBJ/spider.obj": "models/spider.obj",
    "PLY/cube.ply": "models/ply/cube.ply",
    "STL/Spider_binary.stl": "models/stl/Spider_binary.stl",
    "OFF/Cube.off": "off/Cube.off",
    "glTF2/BoxTextured-glTF-Binary/BoxTextured.glb": "gltf/deep/er/BoxTextured.glb",
}
BROKEN = "gltf/broken.glb"
NOT_MESHES = ["notes.txt", "models/ply/README.md"]
EXPECTED_PNGS = sorted(os.path.splitext(p)[0] + ".png" for p in MESHES.values())


def style_doc(color):
    return {
        "background": "#%02x%02x%02x" % BACKGROUND,
        "lights": [{"id": "key", "direction": [-0.4, 0.7, 0.8]}],
        "layers": [
            {"name": "shadow", "extent": 180, "color": "#3d5a80"},
            {"name": "lit", "extent": 70, "falloff": 0, "cutoff": 0, "color": color},
        ],
    }


def png_decode(path):
    """(width, height, rows of RGB(A) tuples) of an 8-bit RGB or RGBA PNG."""
    with open(path, "rb") as f:
        data = f.read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "%s: not a PNG" % path
    pos, idat, ihdr = 8, b"", None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos:pos + 4])
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        pos += 12 + n
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        elif kind == b"IEND":
            break
    w, h, depth, ctype, _, _, interlace = ihdr
    assert depth == 8 and ctype in (2, 6) and interlace == 0, "unexpected PNG format %r" % (ihdr,)
    bpp = 4 if ctype == 6 else 3
    raw = zlib.decompress(idat)
    stride = w * bpp
    rows, prev = [], bytearray(stride)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
                line[i] = (line[i] + pred) & 255
        rows.append([tuple(line[x * bpp:(x + 1) * bpp]) for x in range(w)])
        prev = line
    return w, h, rows


def png_size(path):
    with open(path, "rb") as f:
        head = f.read(24)
    assert head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR", "%s: not a PNG" % path
    return struct.unpack(">II", head[16:24])


def foreground_pixels(path):
    """Number of pixels that differ clearly from the background colour."""
    _, _, rows = png_decode(path)
    return sum(1 for row in rows for px in row
               if max(abs(px[0] - BACKGROUND[0]), abs(px[1] - BACKGROUND[1]), abs(px[2] - BACKGROUND[2])) > 24)


SUMMARY = re.compile(r"thumbnails: (\d+) rendered, (\d+) skipped \(unchanged\), (\d+) failed, (\d+) ignored")
UPLOADS = re.compile(r"uploads: (\d+) uploaded, (\d+) already on the server")


def scratch_dir(name):
    base = os.environ.get("PS_TEST_OUT")
    if base:
        os.makedirs(base, exist_ok=True)
    return tempfile.mkdtemp(prefix=name + "-", dir=base or None)


def build_tree(root):
    inp = os.path.join(root, "in")
    for src, dst in MESHES.items():
        path = os.path.join(inp, dst)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        shutil.copyfile(os.path.join(MODELS, src), path)
    with open(os.path.join(MODELS, "glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb"), "rb") as f:
        head = f.read(300)  # the header promises far more than is there
    os.makedirs(os.path.join(inp, os.path.dirname(BROKEN)), exist_ok=True)
    with open(os.path.join(inp, BROKEN), "wb") as f:
        f.write(head)
    for p in NOT_MESHES:
        with open(os.path.join(inp, p), "w") as f:
            f.write("not a mesh\n")
    return inp


def write_style(path, color):
    with open(path, "w") as f:
        json.dump(style_doc(color), f)


def clean_env():
    env = dict(os.environ)
    env.pop("PRIMSHADE_TOKEN", None)
    return env


class Run:
    def __init__(self, args, timeout=300):
        p = subprocess.run([PRIMSHADE, "thumbnails"] + args, capture_output=True, text=True, timeout=timeout,
                           env=clean_env())
        self.rc, self.out, self.err = p.returncode, p.stdout, p.stderr
        m = SUMMARY.search(self.out)
        self.counts = tuple(int(x) for x in m.groups()) if m else None
        m = UPLOADS.search(self.out)
        self.uploads = tuple(int(x) for x in m.groups()) if m else None
        self.failures = [line for line in self.out.splitlines() if line.startswith("failed: ")]

    def __str__(self):
        return "rc=%s\nstdout:\n%s\nstderr:\n%s" % (self.rc, self.out, self.err)


def pngs_under(out):
    found = []
    for d, _, files in os.walk(out):
        for f in files:
            if f.endswith(".png"):
                found.append(os.path.relpath(os.path.join(d, f), out))
    return sorted(found)


def mtimes(out):
    return {p: os.stat(os.path.join(out, p)).st_mtime_ns for p in pngs_under(out)}


class ThumbnailsMixin:
    """Checks shared by the local and the server runs."""

    def check_first_run(self, r, out):
        self.assertEqual(r.rc, 1, r)
        self.assertEqual(r.counts, (len(MESHES), 0, 1, len(NOT_MESHES)), r)
        self.assertEqual(pngs_under(out), EXPECTED_PNGS, r)
        for p in EXPECTED_PNGS:
            self.assertEqual(png_size(os.path.join(out, p)), (W, H), p)
            self.assertGreater(foreground_pixels(os.path.join(out, p)), 50, "%s looks blank" % p)
        self.assertEqual(len(r.failures), 1, r)
        self.assertIn("broken.glb", r.failures[0], r)
        self.assertIn("broken.glb", r.err, "the failure is reported as it happens too")
        self.assertFalse(os.path.exists(os.path.join(out, "gltf/broken.png")))
        with open(os.path.join(out, ".primshade-thumbnails.json")) as f:
            manifest = json.load(f)
        self.assertEqual(sorted(manifest["entries"]), EXPECTED_PNGS, "failures are not recorded as done")

    def check_second_run(self, r, out, before):
        self.assertEqual(r.rc, 1, r)
        self.assertEqual(r.counts, (0, len(MESHES), 1, len(NOT_MESHES)), r)
        self.assertEqual(len(r.failures), 1, r)
        self.assertIn("broken.glb", r.failures[0], "the broken file is tried again")
        self.assertEqual(mtimes(out), before, "skipped PNGs are not rewritten")


class ThumbnailsLocal(ThumbnailsMixin, unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.root = scratch_dir("thumbnails-local")
        cls.inp = build_tree(cls.root)
        cls.style = os.path.join(cls.root, "style.json")
        write_style(cls.style, "#98c1d9")
        cls.out = os.path.join(cls.root, "out")

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.root, ignore_errors=True)

    def run_local(self, *extra, style=None, out=None, inputs=None):
        return Run(["--style", style or self.style, "--size", "%dx%d" % (W, H), "-j", "2", "-o", out or self.out]
                   + list(extra) + (inputs or [self.inp]))

    def test_1_first_run_renders_every_mesh(self):
        r = self.run_local()
        self.check_first_run(r, self.out)
        self.assertNotIn("\r", r.err, "no progress bar when stderr is not a terminal")
        self.assertIn("rendered", r.err)

    def test_2_second_run_skips_everything(self):
        before = mtimes(self.out)
        time.sleep(0.05)  # a rewrite would show in the nanosecond mtimes
        self.check_second_run(self.run_local(), self.out, before)

    def test_3_changed_mesh_and_missing_png_are_rendered_again(self):
        with open(os.path.join(self.inp, "box.obj"), "a") as f:
            f.write("# touched: the bytes changed\n")
        os.unlink(os.path.join(self.out, "models/ply/cube.png"))
        before = mtimes(self.out)
        r = self.run_local()
        self.assertEqual(r.counts, (2, len(MESHES) - 2, 1, len(NOT_MESHES)), r)
        after = mtimes(self.out)
        self.assertNotEqual(after["box.png"], before["box.png"])
        self.assertIn("models/ply/cube.png", after)
        for p in EXPECTED_PNGS:
            if p not in ("box.png", "models/ply/cube.png"):
                self.assertEqual(after[p], before[p], p)

    def test_4_changed_style_renders_everything(self):
        old = png_decode(os.path.join(self.out, "models/spider.png"))[2]
        style2 = os.path.join(self.root, "style2.json")
        write_style(style2, "#e07a5f")
        r = self.run_local(style=style2)
        self.assertEqual(r.rc, 1, r)
        self.assertEqual(r.counts, (len(MESHES), 0, 1, len(NOT_MESHES)), r)
        new = png_decode(os.path.join(self.out, "models/spider.png"))[2]
        self.assertNotEqual(old, new, "the new style shows in the picture")
        # the same style again: nothing to do; --force: everything again
        self.assertEqual(self.run_local(style=style2).counts, (0, len(MESHES), 1, len(NOT_MESHES)))
        self.assertEqual(self.run_local("--force", style=style2).counts, (len(MESHES), 0, 1, len(NOT_MESHES)))
        # a different size is a different style
        r = Run(["--style", style2, "--size", "40x30", "-o", self.out, self.inp])
        self.assertEqual(r.counts, (len(MESHES), 0, 1, len(NOT_MESHES)), r)
        self.assertEqual(png_size(os.path.join(self.out, "box.png")), (40, 30))

    def test_5_exit_zero_without_failures_and_file_inputs(self):
        out = os.path.join(self.root, "out-files")
        files = [os.path.join(self.inp, "models/spider.obj"), os.path.join(self.inp, "off/Cube.off")]
        r = self.run_local(out=out, inputs=files)
        self.assertEqual(r.rc, 0, r)
        self.assertEqual(r.counts, (2, 0, 0, 0), r)
        self.assertEqual(pngs_under(out), ["Cube.png", "spider.png"], "a file INPUT gives its base name")

    def test_6_name_clash_keeps_the_extension(self):
        d = os.path.join(self.root, "clash")
        os.makedirs(d, exist_ok=True)
        shutil.copyfile(os.path.join(MODELS, "PLY/cube.ply"), os.path.join(d, "cube.ply"))
        shutil.copyfile(os.path.join(MODELS, "OFF/Cube.off"), os.path.join(d, "cube.off"))
        out = os.path.join(self.root, "out-clash")
        r = self.run_local(out=out, inputs=[d])
        self.assertEqual(r.rc, 0, r)
        self.assertEqual(pngs_under(out), ["cube.off.png", "cube.ply.png"], r)

    def test_7_usage_errors_exit_2(self):
        out = os.path.join(self.root, "out-usage")
        cases = [
            ["-o", out, self.inp],                                          # no --style
            ["--style", self.style, self.inp],                              # no -o
            ["--style", self.style, "-o", out],                             # no INPUT
            ["--style", self.style, "-o", out, os.path.join(self.root, "nope")],
            ["--style", self.style, "--size", "96", "-o", out, self.inp],
            ["--style", self.style, "--size", "0x10", "-o", out, self.inp],
            ["--style", self.style, "-j", "0", "-o", out, self.inp],
            ["--style", self.style, "--bogus", "-o", out, self.inp],
            ["--style", self.style, "--server", "ftp://x", "-o", out, self.inp],
            ["--style", os.path.join(self.root, "missing.json"), "-o", out, self.inp],
        ]
        for args in cases:
            r = Run(args)
            self.assertEqual(r.rc, 2, "%s\n%s" % (args, r))
            self.assertTrue(r.err.strip(), "a usage error says what is wrong: %s" % args)
        bad = os.path.join(self.root, "bad-style.json")
        with open(bad, "w") as f:
            json.dump({"layers": [{"falloff": 40, "cutoff": 20}]}, f)
        r = Run(["--style", bad, "-o", out, self.inp])
        self.assertEqual(r.rc, 2, r)
        self.assertIn("layers[0].cutoff", r.err, "the style error names its JSON path")

    def test_8_progress_bar_on_a_terminal(self):
        out = os.path.join(self.root, "out-tty")
        master, slave = pty.openpty()
        p = subprocess.Popen([PRIMSHADE, "thumbnails", "--style", self.style, "--size", "%dx%d" % (W, H), "-o", out,
                              self.inp], stdout=subprocess.PIPE, stderr=slave, env=clean_env())
        os.close(slave)
        chunks = []
        deadline = time.time() + 300
        while time.time() < deadline:
            ready, _, _ = select.select([master], [], [], 1.0)
            if ready:
                try:
                    data = os.read(master, 65536)
                except OSError:  # EIO: the child closed its end
                    break
                if not data:
                    break
                chunks.append(data)
            elif p.poll() is not None:
                break
        os.close(master)
        stdout = p.stdout.read().decode()
        p.stdout.close()
        self.assertEqual(p.wait(timeout=60), 1)
        tty = b"".join(chunks).decode(errors="replace")
        self.assertIn("\r[", tty, "the bar is redrawn in place")
        self.assertRegex(tty, r"\d+/%d " % (len(MESHES) + 1), "count/total")
        self.assertRegex(tty, r"[\d.]+/s", "rate")
        self.assertIn("ETA", tty)
        self.assertIn("failed   ", tty, "a failure gets its own line above the bar")
        self.assertIn("broken.glb", tty)
        self.assertEqual(SUMMARY.search(stdout).groups(), (str(len(MESHES)), "0", "1", str(len(NOT_MESHES))))


class Daemon:
    """A real `primshade serve` on a free port, its stderr collected line by line."""

    def __init__(self, data_dir):
        self.lines = []
        self.lock = threading.Lock()
        self.proc = subprocess.Popen([PRIMSHADE, "serve", "--listen", "127.0.0.1:0", "--data-dir", data_dir],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=clean_env())
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()
        self.url = None
        deadline = time.time() + 120
        while time.time() < deadline and self.proc.poll() is None:
            with self.lock:
                for line in self.lines:
                    m = re.search(r"primshade: listening on (http://127\.0\.0\.1:\d+)", line)
                    if m:
                        self.url = m.group(1)
                ready = any("ready:" in line for line in self.lines)
            if self.url and ready:
                return
            time.sleep(0.05)
        self.stop()
        raise RuntimeError("the daemon did not start:\n" + "".join(self.lines))

    def _read(self):
        for line in self.proc.stderr:
            with self.lock:
                self.lines.append(line)

    def access(self, method, path_prefix):
        """Access-log lines so far for method and a path starting with path_prefix."""
        pat = re.compile(r"primshade: access \S+ %s %s\S* \d+ " % (re.escape(method), re.escape(path_prefix)))
        with self.lock:
            return [line for line in self.lines if pat.search(line)]

    def settle(self):
        """Waits until every request made so far has its access-log line: the log is
        written when a request completes, which may be just after the client saw the
        reply. A marker request made last shows up once the earlier ones have."""
        marker = "/v1/meshes/sha256:" + "%064x" % int(time.time() * 1e6)
        try:
            urllib.request.urlopen(self.url + marker, timeout=10)
        except Exception:
            pass  # 404 is expected
        deadline = time.time() + 10
        while time.time() < deadline and not self.access("GET", marker):
            time.sleep(0.02)
        time.sleep(0.3)

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.reader.join(timeout=10)
        self.proc.stderr.close()


class ThumbnailsServer(ThumbnailsMixin, unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.root = scratch_dir("thumbnails-server")
        cls.inp = build_tree(cls.root)
        cls.style = os.path.join(cls.root, "style.json")
        write_style(cls.style, "#98c1d9")
        cls.out = os.path.join(cls.root, "out")
        cls.daemon = Daemon(os.path.join(cls.root, "data"))

    @classmethod
    def tearDownClass(cls):
        cls.daemon.stop()
        shutil.rmtree(cls.root, ignore_errors=True)

    def run_server(self, *extra, out=None):
        return Run(["--style", self.style, "--size", "%dx%d" % (W, H), "-j", "3", "--server", self.daemon.url,
                    "-o", out or self.out] + list(extra) + [self.inp])

    def counts_now(self):
        """POST /v1/meshes and POST /v1/render answered so far. A 503 (the daemon runs
        only so many imports at once) is retried by the client and is not an upload."""
        self.daemon.settle()
        def answered(method, path):
            return len([line for line in self.daemon.access(method, path) if " 503 " not in line])
        return answered("POST", "/v1/meshes"), answered("POST", "/v1/render")

    def test_1_first_run_uploads_and_renders(self):
        uploads0, renders0 = self.counts_now()
        r = self.run_server()
        self.check_first_run(r, self.out)
        self.assertEqual(r.uploads, (len(MESHES), 0), r)
        self.assertIn("server: uploading the mesh: HTTP 4", r.failures[0], "the daemon's reason is passed on")
        uploads, renders = self.counts_now()
        self.assertEqual(uploads - uploads0, len(MESHES) + 1, "one upload per mesh, the broken one included")
        self.assertEqual(renders - renders0, len(MESHES))

    def test_2_second_run_skips_without_asking_the_daemon_to_render(self):
        before = mtimes(self.out)
        uploads0, renders0 = self.counts_now()
        time.sleep(0.05)
        r = self.run_server()
        self.check_second_run(r, self.out, before)
        uploads, renders = self.counts_now()
        self.assertEqual(uploads - uploads0, 1, "only the broken file is sent again")
        self.assertEqual(renders - renders0, 0)

    def test_3_meshes_the_daemon_has_are_not_uploaded_again(self):
        out = os.path.join(self.root, "out-fresh")  # no manifest: everything is rendered
        uploads0, renders0 = self.counts_now()
        r = self.run_server(out=out)
        self.assertEqual(r.rc, 1, r)
        self.assertEqual(r.counts, (len(MESHES), 0, 1, len(NOT_MESHES)), r)
        self.assertEqual(r.uploads, (0, len(MESHES)), r)
        uploads, renders = self.counts_now()
        self.assertEqual(uploads - uploads0, 1, "no second POST /v1/meshes for a mesh the daemon holds")
        self.assertEqual(renders - renders0, len(MESHES))
        looked_up = self.daemon.access("GET", "/v1/meshes/sha256:")
        self.assertTrue(any(" 200 " in line for line in looked_up), "the look-ups found the meshes")
        self.assertEqual(pngs_under(out), EXPECTED_PNGS)
        for p in EXPECTED_PNGS:
            self.assertEqual(png_size(os.path.join(out, p)), (W, H), p)

    def test_4_same_bytes_under_several_names_are_uploaded_once(self):
        d = os.path.join(self.root, "copies")
        for name in ("a/one.stl", "b/two.stl", "c/three.stl", "four.stl"):
            os.makedirs(os.path.dirname(os.path.join(d, name)), exist_ok=True)
            shutil.copyfile(os.path.join(MODELS, "STL/sphereWithHole.stl"), os.path.join(d, name))
        uploads0, renders0 = self.counts_now()
        r = Run(["--style", self.style, "--size", "%dx%d" % (W, H), "-j", "4", "--server", self.daemon.url, "-o",
                 os.path.join(self.root, "out-copies"), d])
        self.assertEqual(r.rc, 0, r)
        self.assertEqual(r.counts, (4, 0, 0, 0), r)
        self.assertEqual(r.uploads, (1, 3), r)
        uploads, renders = self.counts_now()
        self.assertEqual(uploads - uploads0, 1, "four workers, one upload of the shared bytes")
        self.assertEqual(renders - renders0, 4)

    def test_5_unreachable_server_fails_the_run(self):
        # a port that was free a moment ago: nothing listens there
        import socket
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
        s.close()
        r = Run(["--style", self.style, "--server", "http://127.0.0.1:%d" % port, "-o",
                 os.path.join(self.root, "out-down"), self.inp])
        self.assertEqual(r.rc, 1, r)
        self.assertIn("127.0.0.1:%d" % port, r.err, "the error names the server")


if __name__ == "__main__":
    if not PRIMSHADE or not os.access(PRIMSHADE, os.X_OK):
        raise SystemExit("PS_PRIMSHADE must name the built primshade binary")
    unittest.main(verbosity=2)
