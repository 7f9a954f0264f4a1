"""Mesh imports run in a resource-limited child: memory, CPU and wall-clock limits turn a
hostile or huge file into a 4xx while the daemon keeps serving. Also: the content id is
the sha256 of the bytes, checked against hashlib at every padding boundary."""
import os
import sys
import threading
import time
import unittest

sys.path.insert(0, os.path.dirname(__file__))
from psdaemon import Daemon, obj_grid, sha256_hex, small_style  # noqa: E402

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


if __name__ == "__main__":
    unittest.main(verbosity=2)
