"""The response cache and conditional requests."""
import os
import sys
import unittest

sys.path.insert(0, os.path.dirname(__file__))
from psdaemon import Daemon, b64url, decode_png, small_style  # noqa: E402


class Cache(unittest.TestCase):
    def test_same_style_twice_is_a_hit(self):
        with Daemon() as d:
            style = small_style(width=50, height=40)
            hits0 = d.metric("primshade_response_cache_hits_total")
            miss0 = d.metric("primshade_response_cache_misses_total")
            first = d.render(style)
            self.assertEqual(first.status, 200)
            self.assertEqual(first.header("x-cache"), "miss")
            self.assertEqual(d.metric("primshade_response_cache_misses_total"), miss0 + 1)
            # the same style written differently (key order, defaults spelled out) is the same key
            second = d.render(dict(reversed(list(style.items())), antialias=2, mesh="builtin:sphere"))
            self.assertEqual(second.status, 200)
            self.assertEqual(second.header("x-cache"), "hit")
            self.assertEqual(d.metric("primshade_response_cache_hits_total"), hits0 + 1)
            self.assertEqual(second.header("etag"), first.header("etag"))
            self.assertEqual(second.body, first.body)
            self.assertIn("cache", second.header("server-timing"))
            self.assertGreater(d.metric("primshade_response_cache_bytes"), len(first.body))
            # a different style is a different entry
            other = d.render(small_style(width=50, height=40, background="#ffffff"))
            self.assertNotEqual(other.header("etag"), first.header("etag"))
            self.assertEqual(other.header("x-cache"), "miss")
            # the format is part of the key
            jpeg = d.post("/v1/render?format=jpeg", style)
            if jpeg.status == 200:
                self.assertNotEqual(jpeg.header("etag"), first.header("etag"))

    def test_if_none_match_gives_304(self):
        with Daemon() as d:
            style = small_style(width=30, height=30)
            r = d.get("/v1/render?style=" + b64url(style))
            etag = r.header("etag")
            self.assertEqual(r.status, 200)
            for method in ("GET", "POST"):
                if method == "GET":
                    c = d.get("/v1/render?style=" + b64url(style), headers={"If-None-Match": etag})
                else:
                    c = d.post("/v1/render", style, headers={"If-None-Match": etag, "Content-Type": "application/json"})
                self.assertEqual(c.status, 304, method)
                self.assertEqual(c.body, b"")
                self.assertEqual(c.header("etag"), etag)
                self.assertIn("max-age", c.header("cache-control"))
            c = d.get("/v1/render?style=" + b64url(style), headers={"If-None-Match": 'W/"nope", ' + etag})
            self.assertEqual(c.status, 304)
            c = d.get("/v1/render?style=" + b64url(style), headers={"If-None-Match": '"something-else"'})
            self.assertEqual(c.status, 200)
            self.assertEqual(decode_png(c.body).width, 30)

    def test_cache_can_be_disabled(self):
        with Daemon("--cache-bytes", "0") as d:
            style = small_style(width=20, height=20)
            d.render(style)
            r = d.render(style)
            self.assertEqual(r.header("x-cache"), "miss")
            self.assertEqual(d.metric("primshade_response_cache_hits_total"), 0)


if __name__ == "__main__":
    unittest.main(verbosity=2)
