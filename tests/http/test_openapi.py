"""docs/openapi.yaml and docs/API.md stay true to the daemon: the documented paths and
methods are exactly the route table, every documented route answers (not the router's
404/405), every other method on a documented path is 405, and API.md carries the
settings table generated from the one config table."""
import os
import subprocess
import sys
import unittest

import yaml

sys.path.insert(0, os.path.dirname(__file__))
from psdaemon import PRIMSHADE, SOURCE_DIR, Daemon, b64url, obj_tetrahedron, scratch_dir, small_style  # noqa: E402

METHODS = ("get", "post", "put", "delete", "patch")


def documented():
    with open(os.path.join(SOURCE_DIR, "docs", "openapi.yaml")) as f:
        doc = yaml.safe_load(f)
    assert doc["openapi"].startswith("3."), doc["openapi"]
    out = set()
    for path, item in doc["paths"].items():
        for m in METHODS:
            if m in item:
                out.add((m.upper(), path))
    return doc, out


def route_table():
    p = subprocess.run([PRIMSHADE, "serve", "--list-routes"], stdout=subprocess.PIPE, check=True, timeout=30)
    out = set()
    for line in p.stdout.decode().splitlines():
        parts = line.split()
        if len(parts) >= 2:
            out.add((parts[0], parts[1]))
    return out


class OpenAPI(unittest.TestCase):
    def test_documented_routes_are_the_route_table(self):
        _, doc = documented()
        table = route_table()
        self.assertGreaterEqual(len(table), 10)
        self.assertEqual(doc - table, set(), "documented but not served")
        self.assertEqual(table - doc, set(), "served but not documented")

    def test_every_documented_route_answers_and_others_are_405(self):
        _, doc = documented()
        web = scratch_dir("web")
        with open(os.path.join(web, "index.html"), "w") as f:
            f.write("<!doctype html>\n")
        with Daemon("--web-dir", web) as d:
            preset = d.get("/v1/presets").json()["presets"][0]["name"]
            upload = d.post("/v1/meshes", obj_tetrahedron(scale=0.2)).json()["id"]
            params = {"{id}": upload, "{name}": preset, "{path}": "index.html"}
            bodies = {("POST", "/v1/render"): small_style(width=16, height=16),
                      ("POST", "/v1/render/sequence"): small_style(width=16, height=16),
                      ("POST", "/v1/validate"): small_style(),
                      ("POST", "/v1/meshes"): obj_tetrahedron(scale=0.25)}
            expect = {("DELETE", "/v1/meshes/{id}"): 204, ("POST", "/v1/meshes"): 201}
            paths = {p for _, p in doc}
            # DELETE last: the other routes on {id} use the upload first
            for method, path in sorted(doc, key=lambda mp: mp[0] == "DELETE"):
                url = path
                for k, v in params.items():
                    url = url.replace(k, v)
                if (method, path) == ("GET", "/v1/render"):
                    url += "?style=" + b64url(small_style(width=16, height=16))
                r = d.request(method, url, body=bodies.get((method, path)))
                self.assertEqual(r.status, expect.get((method, path), 200), "%s %s: %r" % (method, url, r))
            for path in paths:
                url = path
                for k, v in params.items():
                    url = url.replace(k, v if k != "{id}" else "builtin:sphere")
                allowed = {m for m, p in doc if p == path}
                for m in ("GET", "POST", "PUT", "DELETE", "PATCH"):
                    if m in allowed:
                        continue
                    r = d.request(m, url, body=b"{}" if m in ("POST", "PUT", "PATCH") else None)
                    self.assertEqual(r.status, 405, "%s %s: %r" % (m, url, r))
                    self.assertEqual({x.strip() for x in r.header("allow").split(",")}, allowed, url)

    def test_api_md_documents_every_route_and_setting(self):
        with open(os.path.join(SOURCE_DIR, "docs", "API.md")) as f:
            api = f.read()
        table = subprocess.run([PRIMSHADE, "serve", "--help-markdown"], stdout=subprocess.PIPE, check=True,
                               timeout=30).stdout.decode()
        self.assertIn(table.strip(), api, "docs/API.md's settings table is not the one `serve --help-markdown` prints")
        for method, path in route_table():
            self.assertIn("`%s %s`" % (method, path), api, "docs/API.md does not document %s %s" % (method, path))


if __name__ == "__main__":
    unittest.main(verbosity=2)
