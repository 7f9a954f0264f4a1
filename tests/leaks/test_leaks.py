"""valgrind memcheck over the CLI and a short daemon run: no definitely-lost bytes, and no
memory error, outside the named driver internals of valgrind.supp.

- `primshade render` on every built-in mesh;
- `primshade thumbnails` over one small file of every format an upload may have (the
  importer, assimp included, in-process);
- `primshade validate` on a full-featured style and a broken one;
- `primshade serve` with one worker, through mixed requests: health, metrics, presets,
  validations, renders (POST, GET base64url, JPEG, a cache hit, a 304), an upload, a
  render of it, a bad upload, deletes, static files, errors, a client that hangs up in
  the middle of an upload; then SIGTERM (the leak check runs at exit).

Why these settings: the renders use llvmpipe, the driver the service runs on
(GALLIUM_DRIVER=llvmpipe), through OSMesa, at 24 to 48 pixels; under valgrind its LLVM
compiles make the test take about two minutes. softpipe (Mesa's interpreter) took one
until the shading programs were unrolled per layer: its translation of them to TGSI
reads an uninitialised stack value in Mesa 22.3 (27 reports at the first draw of each
program, whatever the frame size; the pixels are right, and llvmpipe reports nothing), a
driver internal that a suppression of every uninitialised use inside OSMesa would have
had to hide along with ours. Mesh imports of the daemon run in a
child process that valgrind does not follow (--trace-children=no): the importer is
checked in-process by the thumbnails run instead.

Where the CPU's CPUID does not report RDTSCP (some virtual machines), valgrind cannot
decode that instruction, which libhwy (through OpenImageIO) runs in a constructor:
tests/leaks/no_rdtscp.c, preloaded then, takes that one call (it says why).

Each run writes valgrind's XML; every <error> in it (suppressed ones are not listed)
fails the test with its kind and stack."""
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import unittest
import xml.etree.ElementTree as ET
from concurrent.futures import ThreadPoolExecutor

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "http"))
from psdaemon import (ASSIMP_MODELS, PRIMSHADE, SOURCE_DIR, b64url, decode_png, obj_tetrahedron,  # noqa: E402
                      scratch_dir, small_style)

VALGRIND = shutil.which("valgrind") or "/usr/bin/valgrind"
SUPPRESSIONS = os.path.join(HERE, "valgrind.supp")


def tiny(mesh="builtin:torus", size=24):
    return small_style(mesh=mesh, width=size, height=size, antialias=1)


def cpu_reports_rdtscp():
    with open("/proc/cpuinfo") as f:
        for line in f:
            if line.startswith("flags"):
                return "rdtscp" in line.split()
    return True


def env():
    e = dict(os.environ)
    e.update({"GALLIUM_DRIVER": "llvmpipe", "XDG_RUNTIME_DIR": e.get("XDG_RUNTIME_DIR", "/tmp"),
              "MESA_SHADER_CACHE_DISABLE": "true"})
    e.pop("ASAN_OPTIONS", None)
    if not cpu_reports_rdtscp():
        # valgrind 3.19 cannot decode RDTSCP here, which libhwy runs at load time:
        # tests/leaks/no_rdtscp.c (built by leaks.cmake) takes that one call
        shim = os.environ.get("PS_NO_RDTSCP")
        if not shim or not os.path.exists(shim):
            raise AssertionError("this CPU does not report RDTSCP and PS_NO_RDTSCP (tests/leaks/no_rdtscp.c, "
                                 "built by leaks.cmake) is not there: %r" % shim)
        e["LD_PRELOAD"] = shim
    return e


def valgrind_cmd(xml_path, *args):
    return [VALGRIND, "--tool=memcheck", "--leak-check=full", "--show-leak-kinds=definite",
            "--errors-for-leak-kinds=definite", "--error-exitcode=99", "--num-callers=40",
            "--suppressions=" + SUPPRESSIONS, "--xml=yes", "--xml-file=" + xml_path, "--trace-children=no",
            PRIMSHADE] + list(args)


def valgrind_errors(xml_path):
    """The errors of a valgrind XML report, each as 'kind: what\\n  at fn (file:line)...'."""
    root = ET.parse(xml_path).getroot()
    states = [st.findtext("state") for st in root.findall("status")]  # RUNNING, then FINISHED
    state = states[-1] if states else None
    out = []
    for e in root.findall("error"):
        kind = e.findtext("kind")
        what = e.findtext("xwhat/text") or e.findtext("what") or ""
        frames = []
        for f in e.findall("stack/frame")[:12]:
            fn = f.findtext("fn") or "?"
            where = f.findtext("file")
            where = "%s:%s" % (where, f.findtext("line")) if where else os.path.basename(f.findtext("obj") or "?")
            frames.append("  at %s (%s)" % (fn, where))
        out.append("%s: %s\n%s" % (kind, what, "\n".join(frames)))
    return state, out


class Leaks(unittest.TestCase):
    maxDiff = None

    @classmethod
    def setUpClass(cls):
        head = open(PRIMSHADE, "rb").read()
        if b"__asan_init" in head:
            raise AssertionError("%s is an AddressSanitizer build: valgrind cannot check it (register tests/leaks "
                                 "only in the plain tree, see tests/leaks/leaks.cmake)" % PRIMSHADE)
        cls.out = scratch_dir("leaks")

    def check_run(self, name, cmd_args, expect_exit=0, timeout=600, stdin=None):
        xml = os.path.join(self.out, name + ".xml")
        p = subprocess.run(valgrind_cmd(xml, *cmd_args), stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env(),
                           timeout=timeout, cwd=self.out, input=stdin)
        state, errors = valgrind_errors(xml)
        self.assertEqual(state, "FINISHED", "%s: valgrind did not finish:\n%s" % (name, p.stderr.decode()[-2000:]))
        self.assertEqual(errors, [], "%s: valgrind found errors:\n%s" % (name, "\n".join(errors)))
        self.assertEqual(p.returncode, expect_exit, "%s exited %d:\n%s" % (name, p.returncode, p.stderr.decode()[-2000:]))
        return p

    def write_style(self, name, style):
        path = os.path.join(self.out, name + ".json")
        with open(path, "w") as f:
            json.dump(style, f)
        return path

    def test_cli_render_every_builtin_mesh(self):
        meshes = ["sphere", "torus", "blob", "knot"]

        def one(m):
            src = self.write_style("render-" + m, tiny("builtin:" + m, 32))
            png = os.path.join(self.out, "render-%s.png" % m)
            self.check_run("render-" + m, ["render", src, "-o", png, "--backend", "osmesa"])
            with open(png, "rb") as f:
                img = decode_png(f.read())
            self.assertEqual((img.width, img.height), (32, 32))
            self.assertFalse(img.is_blank(), m)

        with ThreadPoolExecutor(2) as pool:
            for r in [pool.submit(one, m) for m in meshes]:
                r.result()

    def test_cli_thumbnails_of_every_upload_format(self):
        src = os.path.join(self.out, "thumb-in")
        os.makedirs(src, exist_ok=True)
        with open(os.path.join(src, "tet.obj"), "wb") as f:
            f.write(obj_tetrahedron())
        with open(os.path.join(src, "tri.off"), "w") as f:
            f.write("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
        for rel in ("PLY/cube.ply", "STL/triangle.stl", "glTF2/BoxTextured-glTF-Embedded/BoxTextured.gltf",
                    "glTF2/BoxBadNormals-glTF-Binary/BoxBadNormals.glb"):
            shutil.copy(os.path.join(ASSIMP_MODELS, rel), src)
        style = self.write_style("thumb", tiny(size=24))
        dst = os.path.join(self.out, "thumb-out")
        self.check_run("thumbnails", ["thumbnails", "--style", style, "-o", dst, "--backend", "osmesa", "-j", "1",
                                      src])
        pngs = sorted(n for n in os.listdir(dst) if n.endswith(".png"))
        self.assertEqual(pngs, sorted(["BoxBadNormals.png", "BoxTextured.png", "cube.png", "tet.png", "triangle.png",
                                       "tri.png"]))

    def test_cli_validate(self):
        good = os.path.join(SOURCE_DIR, "tests", "fuzz", "corpus", "style", "everything.json")
        p = self.check_run("validate-good", ["validate", good])
        self.assertEqual(json.loads(p.stdout.decode())["mesh"], "builtin:knot")
        bad = self.write_style("validate-bad", {"layers": [{"falloff": 40, "cutoff": 20}],
                                                "lights": [{"direction": [0, 0, 1]}]})
        p = self.check_run("validate-bad", ["validate", bad], expect_exit=1)
        self.assertIn(b"cutoff", p.stderr)

    def test_daemon_mixed_requests(self):
        data = scratch_dir("leaks-data")
        xml = os.path.join(self.out, "serve.xml")
        args = ["serve", "--listen", "127.0.0.1:0", "--data-dir", data, "--workers", "1", "--encoders", "1",
                "--http-threads", "2", "--backend", "osmesa", "--web-dir", os.path.join(SOURCE_DIR, "web")]
        proc = subprocess.Popen(valgrind_cmd(xml, *args), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                env=env())
        lines = []
        port = []
        got_port = threading.Event()

        def read():
            for raw in proc.stderr:
                line = raw.decode("utf-8", "replace").rstrip("\n")
                lines.append(line)
                if "listening on http://127.0.0.1:" in line and not port:
                    port.append(int(line.rsplit(":", 1)[1]))
                    got_port.set()

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        try:
            self.assertTrue(got_port.wait(120), "the daemon did not start:\n" + "\n".join(lines))
            base = ("127.0.0.1", port[0])
            import http.client

            def req(method, path, body=None, headers=None, timeout=180):
                c = http.client.HTTPConnection(*base, timeout=timeout)
                try:
                    c.request(method, path, body=body, headers=headers or {})
                    r = c.getresponse()
                    return r.status, r.read(), {k.lower(): v for k, v in r.getheaders()}
                finally:
                    c.close()

            deadline = time.time() + 300
            while time.time() < deadline:
                try:
                    if req("GET", "/readyz", timeout=30)[0] == 200:
                        break
                except OSError:
                    pass
                time.sleep(0.5)
            else:
                self.fail("the daemon never became ready:\n" + "\n".join(lines))
            style = json.dumps(tiny()).encode()
            J = {"Content-Type": "application/json"}
            self.assertEqual(req("GET", "/healthz")[0], 200)
            self.assertEqual(req("GET", "/metrics")[0], 200)
            self.assertEqual(req("GET", "/v1/presets")[0], 200)
            self.assertEqual(req("GET", "/v1/presets/cartoon")[0], 200)
            self.assertEqual(req("POST", "/v1/validate", style, J)[0], 200)
            self.assertEqual(req("POST", "/v1/validate", b'{"width": "x"}', J)[0], 422)
            self.assertEqual(req("POST", "/v1/render", b'{"width": 1,,', J)[0], 400)
            st, png, h = req("POST", "/v1/render", style, J)
            self.assertEqual(st, 200)
            self.assertFalse(decode_png(png).is_blank())
            self.assertEqual(req("POST", "/v1/render", style, J)[2].get("x-cache"), "hit")
            self.assertEqual(req("GET", "/v1/render", headers={"If-None-Match": h["etag"]})[0], 400)  # no ?style=
            self.assertEqual(req("GET", "/v1/render?style=" + b64url(tiny()), headers={"If-None-Match": h["etag"]})[0],
                             304)
            self.assertEqual(req("GET", "/v1/render?format=jpeg&style=" + b64url(tiny(size=20)))[0], 200)
            st, body, _ = req("POST", "/v1/meshes", obj_tetrahedron(0.8), {"Content-Type": "model/obj"})
            self.assertEqual(st, 201, body)
            mid = json.loads(body)["id"]
            self.assertEqual(req("POST", "/v1/render", json.dumps(tiny(mid)).encode(), J)[0], 200)
            self.assertEqual(req("GET", "/v1/meshes")[0], 200)
            self.assertEqual(req("GET", "/v1/meshes/" + mid)[0], 200)
            self.assertEqual(req("POST", "/v1/meshes", b"ply\nformat ascii 1.0\nelement vertex 99999999\n",
                                 {"Content-Type": "model/ply"})[0], 422)
            self.assertEqual(req("DELETE", "/v1/meshes/" + mid)[0], 204)
            self.assertEqual(req("DELETE", "/v1/meshes/" + mid)[0], 404)
            self.assertEqual(req("DELETE", "/v1/meshes/builtin:torus")[0], 403)
            self.assertEqual(req("GET", "/")[0], 200)
            self.assertEqual(req("GET", "/../etc/passwd")[0], 404)
            self.assertEqual(req("PUT", "/v1/render", b"{}")[0], 405)
            self.assertEqual(req("POST", "/v1/render", b" " * (2 * 1024 * 1024), J)[0], 413)
            # a client that hangs up in the middle of an upload
            s = socket.create_connection(base)
            s.sendall(b"POST /v1/meshes HTTP/1.1\r\nHost: x\r\nContent-Length: 100000\r\n\r\n" + b"v 0 0 0\n" * 1000)
            time.sleep(0.5)
            s.close()
            time.sleep(1)
            self.assertEqual(req("GET", "/healthz")[0], 200)
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
            try:
                code = proc.wait(300)
            except subprocess.TimeoutExpired:
                proc.kill()
                code = proc.wait()
            reader.join(10)
            proc.stderr.close()
        state, errors = valgrind_errors(xml)
        self.assertEqual(state, "FINISHED", "\n".join(lines[-30:]))
        self.assertEqual(errors, [], "the daemon: valgrind found errors:\n%s" % "\n".join(errors))
        self.assertEqual(code, 0, "\n".join(lines[-30:]))
        self.assertIn("primshade: stopped", lines)


if __name__ == "__main__":
    unittest.main(verbosity=2)
