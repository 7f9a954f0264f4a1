"""Many clients at once, more than the queue holds: each gets a PNG or a 503 (with
Retry-After and the JSON error), nothing else; every PNG is the right picture."""
import os
import sys
import threading
import time
import unittest

sys.path.insert(0, os.path.dirname(__file__))
from psdaemon import Daemon, decode_png, obj_grid, small_style  # noqa: E402


def style_for(i):
    # distinct styles (no cache hits), all quick to render
    return small_style(width=64, height=64, background="#%02x%02x%02x" % (i * 7 % 256, 40, 200 - i % 100),
                       layers=[{"name": "a", "extent": 180, "color": "#203040"},
                               {"name": "d", "color": "#%02x8040" % (i * 13 % 256)}])


class Concurrency(unittest.TestCase):
    def test_a_render_racing_the_delete_of_its_mesh_is_404_not_500(self):
        # The render looks its uploaded mesh up, then a worker's loader reads the stored
        # file in the import child: a DELETE in between used to surface as a 500 "io"
        # (the soak met one). Each round uploads a new mesh and sends its render and,
        # 0 to 39 ms later, its DELETE: the render must be drawn (200) or find the mesh
        # gone (404).
        # No imported mesh kept (--mesh-cache-bytes 1): every render reads the stored file.
        with Daemon("--workers", "1", "--cache-bytes", "0", "--mesh-cache-bytes", "1") as d:
            seen = {}
            for i in range(40):
                up = d.post("/v1/meshes", obj_grid(6 + i % 5, z=0.01 * i),
                            headers={"Content-Type": "model/obj"})
                self.assertIn(up.status, (200, 201), up.body)
                mid = up.json()["id"]
                out = {}

                def render():
                    out["render"] = d.render(small_style(width=32, height=32, mesh=mid))

                t = threading.Thread(target=render)
                t.start()
                time.sleep(0.001 * i)  # from before the render's look-up to after its import
                out["delete"] = d.request("DELETE", "/v1/meshes/" + mid)
                t.join()
                self.assertEqual(out["delete"].status, 204, out["delete"].body)
                r = out["render"]
                self.assertIn(r.status, (200, 404), r.body)
                if r.status == 404:
                    self.assertEqual(r.json()["error"]["path"], "mesh", r.body)
                seen[r.status] = seen.get(r.status, 0) + 1
            print("renders racing their mesh's delete:", seen, file=sys.stderr)

    def test_more_clients_than_the_queue(self):
        clients = 24
        with Daemon("--workers", "1", "--queue", "2", "--cache-bytes", "0", "--http-threads", "4",
                    "--max-connections", "64") as d:
            results = [None] * clients
            barrier = threading.Barrier(clients)

            def client(i):
                barrier.wait()
                try:
                    results[i] = d.render(style_for(i), timeout=300)
                except Exception as e:  # noqa: BLE001 - any transport failure is a test failure
                    results[i] = e

            threads = [threading.Thread(target=client, args=(i,)) for i in range(clients)]
            for t in threads:
                t.start()
            for t in threads:
                t.join(600)
            statuses = [getattr(r, "status", repr(r)) for r in results]
            self.assertTrue(all(s in (200, 503) for s in statuses), statuses)
            self.assertIn(503, statuses, "a queue of 2 with one worker should have refused some of %d" % clients)
            self.assertIn(200, statuses)
            for i, r in enumerate(results):
                if r.status == 503:
                    self.assertEqual(r.json()["error"]["code"], "busy")
                    self.assertTrue(r.header("retry-after").isdigit())
                    continue
                self.assertEqual(r.header("content-type"), "image/png")
                img = decode_png(r.body)
                self.assertEqual((img.width, img.height), (64, 64))
                # the right picture: the same style rendered alone, afterwards
                alone = d.render(style_for(i))
                self.assertEqual(alone.status, 200)
                self.assertEqual(img.max_difference(decode_png(alone.body)), 0, "client %d got a wrong image" % i)
                # its own background colour in the corner, not another client's
                want = style_for(i)["background"]
                self.assertEqual(img.pixel(0, 0)[:3], tuple(int(want[k:k + 2], 16) for k in (1, 3, 5)))
            rejected = d.metric("primshade_render_rejected_total")
            self.assertEqual(rejected, statuses.count(503))
            self.assertEqual(d.metric("primshade_render_queue_depth"), 0)
            self.assertEqual(d.get("/healthz").status, 200)

    def test_parallel_clients_all_served_with_a_big_queue(self):
        with Daemon("--workers", "2", "--queue", "64") as d:
            results = [None] * 12

            def client(i):
                results[i] = d.render(style_for(100 + i))

            threads = [threading.Thread(target=client, args=(i,)) for i in range(12)]
            for t in threads:
                t.start()
            for t in threads:
                t.join(600)
            self.assertEqual([r.status for r in results], [200] * 12)
            workers = {w["id"]: w["frames"] for w in d.get("/readyz").json()["workers"]}
            self.assertEqual(sum(workers.values()), 12)


if __name__ == "__main__":
    unittest.main(verbosity=2)
