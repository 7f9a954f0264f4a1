"""POST /v1/render/sequence (an animated PNG of a keyframed style) and masks from the
mesh library, against the real daemon."""
import json
import os
import struct
import sys
import unittest
import zlib

sys.path.insert(0, os.path.dirname(__file__))
import psdaemon  # noqa: E402

ANIM = {"width": 40, "height": 40, "antialias": 1, "background": "#000000",
        "layers": [{"extent": {"keys": [[0, -60], [1, 60]]}, "color": "#ffffff"}]}


def apng_frames(data):
    """Splits an APNG into (acTL frame count, [still PNG bytes of each frame])."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, ihdr, actl, frames, seq = 8, None, None, [], 0
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos:pos + 4])
        t, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        (crc,) = struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])
        assert zlib.crc32(t + body) & 0xffffffff == crc, t
        pos += 12 + n
        if t == b"IHDR":
            ihdr = body
        elif t == b"acTL":
            actl = struct.unpack(">II", body)[0]
        elif t == b"fcTL":
            assert struct.unpack(">I", body[:4])[0] == seq
            seq += 1
            frames.append(b"")
        elif t == b"IDAT":
            frames[-1] += body
        elif t == b"fdAT":
            assert struct.unpack(">I", body[:4])[0] == seq
            seq += 1
            frames[-1] += body[4:]

    def chunk(t, b):
        return struct.pack(">I", len(b)) + t + b + struct.pack(">I", zlib.crc32(t + b) & 0xffffffff)
    stills = [b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", f) + chunk(b"IEND", b"") for f in frames]
    return actl, stills


class SequenceTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.lib = psdaemon.scratch_dir("seq-lib")
        cls.d = psdaemon.Daemon("--mesh-dir", cls.lib).start()
        cls.d.wait_ready()

    @classmethod
    def tearDownClass(cls):
        cls.d.stop()

    def post(self, path, doc):
        return self.d.request("POST", path, json.dumps(doc).encode(), {"Content-Type": "application/json"})

    def test_animation(self):
        r = self.post("/v1/render/sequence?from=0&to=1&fps=4", ANIM)
        self.assertEqual(r.status, 200, r)
        self.assertEqual(r.header("content-type"), "image/apng")
        self.assertTrue(r.header("etag"))
        count, stills = apng_frames(r.body)
        self.assertEqual(count, 5)
        self.assertEqual(len(stills), 5)
        imgs = [psdaemon.decode_png(s) for s in stills]
        sums = [sum(i.pixels[0::4]) for i in imgs]
        self.assertEqual(sums, sorted(sums))         # the extent grows with time
        self.assertGreater(sums[-1], 1.5 * sums[0])
        # frame k equals the still render of the style at time k/4
        for k in (0, 2, 4):
            doc = dict(ANIM, time=k / 4)
            still = self.post("/v1/render", doc)
            self.assertEqual(still.status, 200)
            self.assertEqual(psdaemon.decode_png(still.body).max_difference(imgs[k]), 0)
        # the ETag names the frame times: another fps is another image
        r2 = self.post("/v1/render/sequence?from=0&to=1&fps=2", ANIM)
        self.assertEqual(apng_frames(r2.body)[0], 3)
        self.assertNotEqual(r2.header("etag"), r.header("etag"))

    def test_bad_queries(self):
        for q, status, path in (("fps=0", 400, "?fps"), ("fps=abc", 400, "?fps"), ("from=2&to=1", 400, "?to"),
                                ("from=0&to=100&fps=10", 413, "?fps")):
            r = self.post("/v1/render/sequence?" + q, ANIM)
            self.assertEqual(r.status, status, (q, r))
            self.assertEqual(r.json()["error"]["path"], path, q)
        big = dict(ANIM, width=4096, height=4096)
        r = self.post("/v1/render/sequence?from=0&to=1&fps=10", big)
        self.assertEqual(r.status, 413)
        self.assertEqual(r.json()["error"]["path"], "width")
        r = self.post("/v1/render/sequence", {"layers": [{"cutoff": 10, "falloff": 20}]})
        self.assertEqual(r.status, 422)
        self.assertEqual(r.json()["error"]["path"], "layers[0].cutoff")

    def test_mask_from_library(self):
        # a 16x8 PNG, left half white: written with zlib so the daemon reads a real file
        w, h = 16, 8
        raw = b"".join(b"\x00" + b"".join((b"\xff\xff\xff" if x < w // 2 else b"\x00\x00\x00") for x in range(w))
                       for _ in range(h))

        def chunk(t, b):
            return struct.pack(">I", len(b)) + t + b + struct.pack(">I", zlib.crc32(t + b) & 0xffffffff)
        png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)) +
               chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
        with open(os.path.join(self.lib, "left.png"), "wb") as f:
            f.write(png)
        doc = {"width": 64, "height": 64, "antialias": 1, "background": "#000000",
               "camera": {"projection": "orthographic"},
               "layers": [{"extent": 180, "color": "#ff0000",
                           "opacity": {"by": "mask", "image": "left.png", "to": [0, 1]}}]}
        r = self.post("/v1/render", doc)
        self.assertEqual(r.status, 200, r)
        img = psdaemon.decode_png(r.body)
        self.assertGreater(img.pixel(16, 32)[0], 200)  # the sphere's left half: masked in
        self.assertLess(img.pixel(48, 32)[0], 10)      # right half: masked out
        doc["layers"][0]["opacity"]["image"] = "absent.png"
        r = self.post("/v1/render", doc)
        self.assertEqual(r.status, 404)
        self.assertEqual(r.json()["error"]["path"], "layers[0].opacity.image")
        doc["layers"][0]["opacity"]["image"] = "../left.png"
        r = self.post("/v1/render", doc)
        self.assertEqual(r.status, 422)
        self.assertEqual(r.json()["error"]["path"], "layers[0].opacity.image")


if __name__ == "__main__":
    unittest.main()
