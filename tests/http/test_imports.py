"""Mesh imports run in a resource-limited child: memory, CPU and wall-clock limits turn a
hostile or huge file into a 4xx while the daemon keeps serving. Also: the content id is
the sha256 of the bytes, checked against hashlib at every padding boundary."""
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import unittest

sys.path.insert(0, os.path.dirname(__file__))
from psdaemon import PRIMSHADE, Daemon, obj_grid, obj_tetrahedron, scratch_dir, sha256_hex, small_style  # noqa: E402

BIG = obj_grid(600)  # 361k vertices, 720k triangles, ~25 MB of OBJ


class Imports(unittest.TestCase):
    def assert_healthy(self, d):
        self.assertEqual(d.get("/healthz").status, 200)
        self.assertEqual(d.render(small_style(width=24, height=24)).status, 200)

    def test_ids_are_sha256_of_the_bytes(self):
        with Daemon() as d:
            tri = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"  # 32 bytes
            # 55/56 and 63/64/65: where SHA-256 padding needs one block or two
            for n in (32, 55, 56, 63, 64, 65, 119, 120, 127, 128, 129, 1000, 4095, 65537, 300001):
                body = tri if n == 32 else b"#" + b"x" * (n - 34) + b"\n" + tri
                self.assertEqual(len(body), n)
                r = d.post("/v1/meshes", body, headers={"Content-Type": "model/obj"})
                self.assertIn(r.status, (200, 201), r)
                self.assertEqual(r.json()["id"], "sha256:" + sha256_hex(body), "length %d" % len(body))
                self.assertEqual(r.json()["bytes"], len(body))

    def test_memory_limit(self):
        with Daemon("--import-memory", "768M") as d:
            r = d.post("/v1/meshes", BIG, headers={"Content-Type": "model/obj"})
            if "sanitizer build: mesh imports run without the memory limit" in d.log():
                # AddressSanitizer cannot run under RLIMIT_AS: documented, and said at start
                self.assertEqual(r.status, 201, r)
                return
            self.assertEqual(r.status, 422, r)
            self.assertEqual(r.json()["error"]["code"], "bad_mesh")
            self.assertEqual(d.metric("primshade_mesh_imports_total", {"result": "failed"}), 1)
            self.assert_healthy(d)
        with Daemon() as d:  # the same file within the default limit imports
            r = d.post("/v1/meshes", BIG, headers={"Content-Type": "model/obj"})
            self.assertEqual(r.status, 201, r)
            self.assertEqual(r.json()["triangles"], 2 * 600 * 600)

    def test_cpu_limit(self):
        with Daemon("--import-cpu", "1") as d:
            r = d.post("/v1/meshes", BIG + obj_grid(300), headers={"Content-Type": "model/obj"})
            self.assertEqual(r.status, 422, r)
            self.assertIn("CPU", r.json()["error"]["message"])
            self.assert_healthy(d)

    def test_wall_clock_limit(self):
        with Daemon("--import-timeout", "1") as d:
            r = d.post("/v1/meshes", BIG + obj_grid(300), headers={"Content-Type": "model/obj"})
            self.assertEqual(r.status, 422, r)
            self.assertIn("longer than 1 s", r.json()["error"]["message"])
            self.assert_healthy(d)

    def test_import_slots_are_bounded(self):
        with Daemon("--imports", "1") as d:
            results = []
            lock = threading.Lock()

            def up(i):
                r = d.post("/v1/meshes", obj_grid(400, z=i * 0.1), headers={"Content-Type": "model/obj"})
                with lock:
                    results.append(r)

            threads = [threading.Thread(target=up, args=(i,)) for i in range(3)]
            for t in threads:
                t.start()
            for t in threads:
                t.join(300)
            statuses = sorted(r.status for r in results)
            self.assertIn(201, statuses)
            self.assertIn(503, statuses, statuses)
            for r in results:
                if r.status == 503:
                    self.assertEqual(r.json()["error"]["code"], "busy")
                    self.assertTrue(r.header("retry-after"))
            self.assert_healthy(d)

    def test_reupload_needs_no_import(self):
        """The same bytes again are answered from the store (200, same entry) without an
        import: the import counter does not move, and a re-upload gets through while the
        only import slot is taken (where new bytes get 503). The format checks still apply."""
        small = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\n"
        with Daemon("--imports", "1") as d:
            first = d.post("/v1/meshes", small, headers={"Content-Type": "model/obj"})
            self.assertEqual(first.status, 201, first)
            for _ in range(3):
                again = d.post("/v1/meshes", small, headers={"Content-Type": "model/obj"})
                self.assertEqual(again.status, 200, again)
                self.assertEqual(again.json(), first.json())
                self.assertEqual(again.header("location"), "/v1/meshes/" + first.json()["id"])
            self.assertEqual(d.metric("primshade_mesh_imports_total", {"result": "ok"}), 1)
            bad = d.post("/v1/meshes", small, headers={"Content-Type": "image/png"})
            self.assertEqual(bad.status, 415, bad)

            # the one slot busy with a long import
            slow = []
            t = threading.Thread(target=lambda: slow.append(
                d.post("/v1/meshes", BIG + obj_grid(300), headers={"Content-Type": "model/obj"}, timeout=300)))
            t.start()
            deadline = time.time() + 120
            while d.metric("primshade_imports_running") != 1 and time.time() < deadline:
                time.sleep(0.02)
            self.assertEqual(d.metric("primshade_imports_running"), 1, "the long import never started")
            again = d.post("/v1/meshes", small, headers={"Content-Type": "model/obj"})
            busy = d.post("/v1/meshes", small + b"f 2 3 4\n", headers={"Content-Type": "model/obj"})
            running = d.metric("primshade_imports_running")
            t.join(300)
            self.assertEqual(running, 1, "the long import ended before the checks: they prove nothing")
            self.assertEqual(again.status, 200, again)
            self.assertEqual(busy.status, 503, busy)
            self.assertEqual(slow[0].status, 201, slow[0])
            self.assert_healthy(d)

    # ---------------------------------------------------------------- the importer binary
    def upload_tetrahedron(self, d):
        r = d.post("/v1/meshes", obj_tetrahedron(), headers={"Content-Type": "model/obj"})
        self.assertEqual(r.status, 201, (r, d.log()))
        self.assertEqual((r.json()["vertices"], r.json()["triangles"]), (4, 4))
        return r

    def test_importer_beside_the_daemon(self):
        """Imports run in primshade-import, built beside primshade, which loads a handful of
        libraries where the daemon loads hundreds (what makes it start fast)."""
        importer = os.path.join(os.path.dirname(PRIMSHADE), "primshade-import")
        self.assertTrue(os.access(importer, os.X_OK), importer)
        with Daemon() as d:
            self.assertIn("primshade: mesh imports run in %s" % os.path.realpath(importer), d.log_lines())
            self.upload_tetrahedron(d)
            self.assertEqual(d.metric("primshade_mesh_imports_total", {"result": "ok"}), 1)
        libs = lambda exe: [l for l in subprocess.run(["ldd", exe], capture_output=True, text=True).stdout.splitlines()
                            if "=>" in l]
        small, big = libs(importer), libs(PRIMSHADE)
        self.assertLess(len(small), 20, small)
        self.assertGreater(len(big), 5 * len(small))
        self.assertFalse([l for l in small if "OpenImageIO" in l or "EGL" in l or "microhttpd" in l], small)
        # run by hand, it says what it is and does nothing
        p = subprocess.run([importer], capture_output=True, text=True)
        self.assertEqual(p.returncode, 2)
        self.assertIn("run by it", p.stderr)

    def copy_daemon(self, importer_script=None):
        folder = tempfile.mkdtemp(prefix="ps-importer-", dir=scratch_dir("importer"))
        exe = os.path.join(folder, "primshade")
        shutil.copy2(PRIMSHADE, exe)
        if importer_script is not None:
            path = os.path.join(folder, "primshade-import")
            with open(path, "w") as f:
                f.write(importer_script)
            os.chmod(path, 0o755)
        return exe

    def test_without_the_importer_the_daemon_imports_itself(self):
        with Daemon(binary=self.copy_daemon()) as d:
            self.assertTrue([l for l in d.log_lines() if l.startswith("primshade: mesh imports run in this binary")],
                            d.log())
            self.upload_tetrahedron(d)
            self.assert_healthy(d)

    def test_an_importer_of_another_build_is_not_used(self):
        """An importer that does not know this build's wire token (here one that answers as
        a child of another build does: exit 86, nothing written) is passed over: the daemon
        imports itself, the upload succeeds."""
        with Daemon(binary=self.copy_daemon("#!/bin/sh\nexit 86\n")) as d:
            self.assertIn("primshade-import", d.log())
            self.upload_tetrahedron(d)
            self.assertEqual(d.metric("primshade_mesh_imports_total", {"result": "ok"}), 1)

    def test_an_importer_that_lies_is_not_believed(self):
        """Whatever an importer writes, the daemon checks it: garbage is a 422 for that
        upload, not a crash."""
        script = "#!/bin/sh\nhead -c 4096 /dev/urandom\nexit 0\n"
        with Daemon(binary=self.copy_daemon(script)) as d:
            r = d.post("/v1/meshes", obj_tetrahedron(), headers={"Content-Type": "model/obj"})
            self.assertEqual(r.status, 422, r)
            self.assertEqual(r.json()["error"]["code"], "bad_mesh")
            self.assert_healthy(d)


if __name__ == "__main__":
    unittest.main(verbosity=2)
