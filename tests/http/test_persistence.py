"""The mesh store survives restarts, and kill -9 in the middle of uploads leaves no
partial mesh: after a restart the store lists exactly whole meshes (their bytes hash to
their names), including every one acknowledged with 201."""
import hashlib
import os
import signal
import subprocess
import sys
import threading
import time
import unittest

sys.path.insert(0, os.path.dirname(__file__))
from psdaemon import PRIMSHADE, Daemon, decode_png, obj_grid, obj_tetrahedron, scratch_dir, sha256_hex, small_style  # noqa: E402


def uploads(d):
    return {m["id"]: m for m in d.get("/v1/meshes").json()["meshes"] if m["source"] == "upload"}


def check_store_files(test, data_dir, listed):
    meshes = os.path.join(data_dir, "meshes")
    names = sorted(os.listdir(meshes))
    byte_files = [n for n in names if not n.endswith(".meta")]
    metas = [n for n in names if n.endswith(".meta")]
    test.assertEqual(sorted("sha256:" + n.split(".")[0] for n in byte_files), sorted(listed))
    test.assertEqual(sorted(n.split(".")[0] for n in metas), sorted(n.split(".")[0] for n in byte_files))
    for n in byte_files:
        with open(os.path.join(meshes, n), "rb") as f:
            test.assertEqual(hashlib.sha256(f.read()).hexdigest(), n.split(".")[0], n)
    test.assertEqual(os.listdir(os.path.join(data_dir, "tmp")), [], "temporary files left behind")


class Persistence(unittest.TestCase):
    def test_restart_keeps_uploads(self):
        data = scratch_dir("store")
        body = obj_tetrahedron(scale=0.6)
        with Daemon(data_dir=data) as d:
            r = d.post("/v1/meshes", body, headers={"Content-Type": "model/obj"})
            self.assertEqual(r.status, 201, r)
            mid = r.json()["id"]
            before = d.render(small_style(mesh=mid, width=40, height=40))
            self.assertEqual(before.status, 200)
        with Daemon(data_dir=data) as d:
            listed = uploads(d)
            self.assertIn(mid, listed)
            self.assertEqual(listed[mid]["triangles"], 4)
            self.assertEqual(listed[mid]["bytes"], len(body))
            self.assertEqual(d.get("/v1/meshes/" + mid).status, 200)
            after = d.render(small_style(mesh=mid, width=40, height=40))
            self.assertEqual(after.status, 200)
            self.assertEqual(decode_png(after.body).pixels, decode_png(before.body).pixels)
            check_store_files(self, data, [mid])
            self.assertEqual(d.metric("primshade_mesh_store_meshes"), 1)
            self.assertEqual(d.metric("primshade_mesh_store_bytes"), len(body))

    def test_one_daemon_per_data_dir(self):
        data = scratch_dir("store-lock")
        with Daemon(data_dir=data):
            p = subprocess.run([PRIMSHADE, "serve", "--listen", "127.0.0.1:0", "--data-dir", data],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, timeout=30)
            self.assertEqual(p.returncode, 1)
            self.assertIn(b"in use", p.stderr)

    def test_corrupted_file_is_dropped_at_start(self):
        data = scratch_dir("store-corrupt")
        with Daemon(data_dir=data) as d:
            good = d.post("/v1/meshes", obj_tetrahedron(scale=0.4)).json()["id"]
            bad = d.post("/v1/meshes", obj_tetrahedron(scale=0.9)).json()["id"]
        path = [os.path.join(data, "meshes", n) for n in os.listdir(os.path.join(data, "meshes"))
                if n.startswith(bad[7:]) and not n.endswith(".meta")][0]
        with open(path, "ab") as f:
            f.write(b"# changed behind the daemon's back\n")
        # a leftover temporary file and an orphaned .meta, as a crash would leave them
        with open(os.path.join(data, "tmp", "upload-XXXXXX"), "wb") as f:
            f.write(b"partial")
        with open(os.path.join(data, "meshes", "f" * 64 + ".meta"), "w") as f:
            f.write("{}")
        with Daemon(data_dir=data) as d:
            self.assertEqual(sorted(uploads(d)), [good])
            check_store_files(self, data, [good])

    def test_kill_9_during_uploads(self):
        data = scratch_dir("store-kill")
        bodies = {}
        for i in range(12):
            b = obj_grid(120 + i, z=i * 0.01)  # ~1 MB each, distinct
            bodies["sha256:" + sha256_hex(b)] = b
        acked = set()
        lock = threading.Lock()
        d = Daemon("--imports", "4", data_dir=data).start()
        d.wait_ready()
        stop = threading.Event()

        def uploader(items):
            for mid, b in items:
                if stop.is_set():
                    return
                try:
                    r = d.post("/v1/meshes", b, headers={"Content-Type": "model/obj"}, timeout=60)
                except OSError:
                    return
                if r.status == 201:
                    with lock:
                        acked.add(r.json()["id"])

        items = list(bodies.items())
        threads = [threading.Thread(target=uploader, args=(items[k::3],)) for k in range(3)]
        for t in threads:
            t.start()
        deadline = time.time() + 60
        while time.time() < deadline:
            with lock:
                if len(acked) >= 3:
                    break
            time.sleep(0.01)
        d.proc.send_signal(signal.SIGKILL)  # at whatever point the other uploads are
        d.proc.wait()
        stop.set()
        for t in threads:
            t.join(60)
        d.kill()
        self.assertGreaterEqual(len(acked), 3)
        self.assertLess(len(acked), len(bodies), "every upload finished before the kill: the test proved nothing")

        with Daemon(data_dir=data) as d2:
            listed = uploads(d2)
            self.assertTrue(acked <= set(listed), "acknowledged but lost: %s" % (acked - set(listed)))
            self.assertTrue(set(listed) <= set(bodies), "a mesh nobody uploaded")
            for mid, m in listed.items():
                self.assertEqual(m["bytes"], len(bodies[mid]))
            check_store_files(self, data, list(listed))
            some = sorted(acked)[0]
            r = d2.render(small_style(mesh=some, width=32, height=32))
            self.assertEqual(r.status, 200, r)
            self.assertFalse(decode_png(r.body).is_blank())


if __name__ == "__main__":
    unittest.main(verbosity=2)
