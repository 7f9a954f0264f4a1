"""The bad-input suite: each case gets its documented status, error code and JSON path,
in the one error-body shape; afterwards the daemon is healthy and still renders."""
import json
import os
import random
import sys
import unittest

sys.path.insert(0, os.path.dirname(__file__))
from psdaemon import ASSIMP_MODELS, SOURCE_DIR, Daemon, b64url, decode_png, obj_grid, obj_tetrahedron, scratch_dir, small_style  # noqa: E402

J = {"Content-Type": "application/json"}


def nested(depth):
    return '{"a":' * depth + "1" + "}" * depth


# (name, method, path, body (bytes/str/dict), headers, status, code, error path or None, extra check)
STYLE_CASES = [
    ("malformed JSON", "POST", "/v1/render", '{"width": 64,', J, 400, "syntax", None),
    ("truncated body", "POST", "/v1/render", '{"layers":[{"color":"#ff', J, 400, "syntax", None),
    ("empty body", "POST", "/v1/render", "", J, 400, "syntax", None),
    ("NaN literal", "POST", "/v1/render", '{"width": NaN}', J, 400, "syntax", None),
    ("Infinity literal", "POST", "/v1/validate", '{"camera": {"fov": Infinity}}', J, 400, "syntax", None),
    ("number overflow", "POST", "/v1/validate", '{"width": 1e400}', J, 400, "syntax", None),
    ("duplicate key", "POST", "/v1/validate", '{"width": 64, "width": 65}', J, 400, "syntax", None),
    ("not an object", "POST", "/v1/validate", "[1, 2]", J, 422, "invalid", None),
    ("wrong type", "POST", "/v1/render", {"width": "64"}, J, 422, "invalid", "width"),
    ("wrong nested type", "POST", "/v1/validate", {"layers": [{"color": 7}]}, J, 422, "invalid", "layers[0].color"),
    ("out of range", "POST", "/v1/render", {"width": 0}, J, 422, "invalid", "width"),
    ("rule broken", "POST", "/v1/validate", {"layers": [{"falloff": 40, "cutoff": 20}]}, J, 422, "invalid",
     "layers[0].cutoff"),
    ("anisotropy limit", "POST", "/v1/validate", {"layers": [{}, {"anisotropy": 1}]}, J, 422, "invalid",
     "layers[1].anisotropy"),
    ("bad colour", "POST", "/v1/validate", {"background": "#ggg"}, J, 422, "invalid", "background"),
    ("unknown field", "POST", "/v1/render", {"colour": "#fff"}, J, 422, "invalid", "colour"),
    ("unknown nested field", "POST", "/v1/validate", {"layers": [{"cutof": 20}]}, J, 422, "invalid",
     "layers[0].cutof"),
    ("huge size", "POST", "/v1/render", {"width": 100000, "height": 100000}, J, 422, "invalid", "width"),
    ("too many pixels", "POST", "/v1/render", {"width": 4096, "height": 4096}, J, 413, "too_large", "width"),
    ("too many layers", "POST", "/v1/validate", {"layers": [{}] * 17}, J, 413, "too_large", "layers"),
    ("too many stops", "POST", "/v1/validate", {"layers": [{"ramp": [{"at": 0, "color": "#fff"}] * 17}]}, J, 413,
     "too_large", "layers[0].ramp"),
    ("deep nesting", "POST", "/v1/render", nested(40), J, 413, "too_large", "a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a"),
    ("body over the cap", "POST", "/v1/render", '{"layers":[],"pad":"' + "x" * (1 << 20) + '"}', J, 413,
     "too_large", None),
    ("mesh path traversal", "POST", "/v1/render", {"mesh": "../../etc/passwd"}, J, 422, "invalid", "mesh"),
    ("mesh absolute path", "POST", "/v1/validate", {"mesh": "/etc/passwd"}, J, 422, "invalid", "mesh"),
    ("mesh symlink escape", "POST", "/v1/render", {"mesh": "escape.obj"}, J, 404, "not_found", "mesh"),
    ("unknown mesh", "POST", "/v1/render", {"mesh": "missing.obj"}, J, 404, "not_found", "mesh"),
    ("unknown upload", "POST", "/v1/render", {"mesh": "sha256:" + "0" * 64}, J, 404, "not_found", "mesh"),
    ("malformed mesh id", "POST", "/v1/render", {"mesh": "sha256:xyz"}, J, 422, "invalid", "mesh"),
    ("unknown builtin", "POST", "/v1/render", {"mesh": "builtin:cube"}, J, 422, "invalid", "mesh"),
    ("style as form", "POST", "/v1/render", "{}", {"Content-Type": "image/png"}, 415, "unsupported", None),
    ("unknown format", "POST", "/v1/render?format=gif", {}, J, 415, "unsupported", "format"),
    ("nothing acceptable", "POST", "/v1/render", {}, {"Content-Type": "application/json", "Accept": "text/html"},
     406, "not_acceptable", None),
    ("GET without style", "GET", "/v1/render", None, {}, 400, "bad_request", "style"),
    ("GET bad base64", "GET", "/v1/render?style=%25%25%25", None, {}, 400, "bad_request", "style"),
    ("GET style breaks a rule", "GET", "/v1/render?style=" + b64url({"width": -1}), None, {}, 422, "invalid",
     "width"),
]

ROUTE_CASES = [
    ("unknown route", "GET", "/v1/nothing", None, {}, 404, "not_found", None),
    ("PUT on render", "PUT", "/v1/render", "{}", J, 405, "method_not_allowed", None),
    ("DELETE on presets", "DELETE", "/v1/presets", None, {}, 405, "method_not_allowed", None),
    ("GET on validate", "GET", "/v1/validate", None, {}, 405, "method_not_allowed", None),
    ("POST to health", "POST", "/healthz", "{}", J, 405, "method_not_allowed", None),
    ("unknown preset", "GET", "/v1/presets/nope", None, {}, 404, "not_found", None),
    ("preset traversal", "GET", "/v1/presets/..%2f..%2fetc%2fpasswd", None, {}, 404, "not_found", None),
    ("mesh id traversal", "GET", "/v1/meshes/..%2f..%2fetc%2fpasswd", None, {}, 404, "not_found", None),
    ("mesh id dot-dot", "GET", "/v1/meshes/..", None, {}, 404, "not_found", None),
    ("unknown mesh id", "GET", "/v1/meshes/sha256:" + "1" * 64, None, {}, 404, "not_found", None),
    ("static traversal", "GET", "/../../../../etc/passwd", None, {}, 404, "not_found", None),
    ("static encoded traversal", "GET", "/%2e%2e/%2e%2e/etc/passwd", None, {}, 404, "not_found", None),
    ("static symlink escape", "GET", "/outside.txt", None, {}, 404, "not_found", None),
    ("static hidden file", "GET", "/.secret", None, {}, 404, "not_found", None),
    ("no directory listing", "GET", "/assets", None, {}, 404, "not_found", None),
    ("static missing", "GET", "/missing.html", None, {}, 404, "not_found", None),
]


class BadInput(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.outside = scratch_dir("outside")
        with open(os.path.join(cls.outside, "secret.obj"), "wb") as f:
            f.write(obj_tetrahedron())
        with open(os.path.join(cls.outside, "secret.txt"), "w") as f:
            f.write("outside the web folder\n")
        cls.lib = scratch_dir("library")
        os.symlink(os.path.join(cls.outside, "secret.obj"), os.path.join(cls.lib, "escape.obj"))
        cls.web = scratch_dir("web")
        with open(os.path.join(cls.web, "index.html"), "w") as f:
            f.write("<!doctype html>\n")
        with open(os.path.join(cls.web, ".secret"), "w") as f:
            f.write("hidden\n")
        os.makedirs(os.path.join(cls.web, "assets"))
        with open(os.path.join(cls.web, "assets", "a.css"), "w") as f:
            f.write("body{}\n")
        os.symlink(os.path.join(cls.outside, "secret.txt"), os.path.join(cls.web, "outside.txt"))
        cls.d = Daemon("--mesh-dir", cls.lib, "--web-dir", cls.web, "--max-upload-bytes", "512K",
                       "--max-vertices", "5000").__enter__()

    @classmethod
    def tearDownClass(cls):
        d = cls.d
        try:
            # After everything: healthy, and a render still works.
            r = d.get("/healthz")
            assert r.status == 200, r
            r = d.render(small_style(width=48, height=48))
            assert r.status == 200, r
            assert not decode_png(r.body).is_blank()
        finally:
            code = d.stop()
        assert code == 0, "exit code %s" % code

    def check(self, name, method, path, body, headers, status, code, epath):
        if isinstance(body, (dict, list)):
            body = json.dumps(body)
        if isinstance(body, str):
            body = body.encode()
        r = self.d.request(method, path, body=body, headers=headers)
        self.assertEqual(r.status, status, "%s: %r" % (name, r))
        self.assertEqual(r.header("content-type"), "application/json", name)
        err = r.json()["error"]
        self.assertEqual(set(err) - {"status", "code", "message", "path", "line", "column"}, set(), name)
        self.assertEqual(err["status"], status, name)
        self.assertEqual(err["code"], code, name)
        self.assertTrue(err["message"], name)
        self.assertEqual(err.get("path"), epath, "%s: %r" % (name, err))
        if code == "syntax":
            self.assertGreaterEqual(err["line"], 1, name)
            self.assertGreaterEqual(err["column"], 1, name)
        return r

    def test_style_documents(self):
        for case in STYLE_CASES:
            with self.subTest(case[0]):
                self.check(*case)

    def test_syntax_error_position(self):
        r = self.check("position", "POST", "/v1/validate", '{\n  "width": 64,\n  "height": ?\n}', J, 400, "syntax", None)
        self.assertEqual(r.json()["error"]["line"], 3)

    def test_very_deep_nesting(self):
        # Far beyond the cap: refused before anything recurses that deep (413 from the
        # depth cap, or 400 from the JSON parser's own limit); never a crash.
        r = self.d.post("/v1/render", nested(100000).encode(), headers=J)
        self.assertIn(r.status, (400, 413), r)
        self.assertEqual(self.d.get("/healthz").status, 200)

    def test_routes_and_paths(self):
        for case in ROUTE_CASES:
            with self.subTest(case[0]):
                r = self.check(*case)
                if r.status == 405:
                    self.assertTrue(r.header("allow"), case[0])
        self.assertEqual(self.d.get("/assets/a.css").status, 200)  # the folder's files are served

    def test_wrong_methods_list_allowed(self):
        r = self.d.request("PUT", "/v1/meshes")
        self.assertEqual(r.status, 405)
        self.assertEqual({m.strip() for m in r.header("allow").split(",")}, {"GET", "POST"})

    def test_malformed_mesh_uploads(self):
        rnd = random.Random(3)
        cases = [
            ("random bytes", bytes(rnd.randrange(256) for _ in range(4096)), {}, 422, "bad_mesh"),
            ("text that is no mesh", b"hello, this is not a mesh\n" * 20, {"Content-Type": "text/plain"}, 422,
             "bad_mesh"),
            ("OBJ index out of range", None, {"Content-Type": "model/obj"}, 422, "bad_mesh"),
            ("OBJ with NaN", None, {"Content-Type": "model/obj"}, 422, "bad_mesh"),
            ("OBJ with lines only", None, {"Content-Type": "model/obj"}, 422, "bad_mesh"),
            ("PLY header only", None, {"Content-Type": "model/ply"}, 422, "bad_mesh"),
            ("empty upload", b"", {"Content-Type": "model/obj"}, 400, "bad_request"),
            ("unknown content type", obj_tetrahedron(), {"Content-Type": "image/png"}, 415, "unsupported"),
            ("unknown ?format", obj_tetrahedron(), {}, 415, "unsupported"),
            ("over the upload cap", b"v 0 0 0\n" * 80000, {"Content-Type": "model/obj"}, 413, "too_large"),
            ("over the vertex limit", obj_grid(72), {"Content-Type": "model/obj"}, 413, "too_large"),
        ]
        files = {"OBJ index out of range": "index_out_of_range.obj", "OBJ with NaN": "nan_vertex.obj",
                 "OBJ with lines only": "lines_only.obj", "PLY header only": "header_only.ply"}
        for name, body, headers, status, code in cases:
            with self.subTest(name):
                if body is None:
                    with open(os.path.join(SOURCE_DIR, "tests", "data", "meshes", files[name]), "rb") as f:
                        body = f.read()
                path = "/v1/meshes?format=gif" if name == "unknown ?format" else "/v1/meshes"
                r = self.d.post(path, body, headers=headers)
                self.assertEqual(r.status, status, "%s: %r" % (name, r))
                err = r.json()["error"]
                self.assertEqual(err["code"], code, name)
                self.assertTrue(err["message"])
        # None of them entered the store.
        uploads = [m for m in self.d.get("/v1/meshes").json()["meshes"] if m["source"] == "upload"]
        self.assertEqual(uploads, [])

    def test_hostile_files_from_assimp_tests(self):
        g = os.path.join(ASSIMP_MODELS, "glTF2")
        names = ["issue_3269/texcoord_crash.gltf", "wrongTypes/badArray.gltf", "wrongTypes/badNumber.gltf",
                 "wrongTypes/badObject.gltf", "wrongTypes/sceneWrongType.gltf", "RecursiveNodes/RecursiveNodes.gltf",
                 "IndexOutOfRange/IndexOutOfRange.gltf", "IncorrectVertexArrays/Cube.gltf",
                 "BoxWithInfinites-glTF-Binary/BoxWithInfinites.glb", "MissingBin/BoxTextured.gltf"]
        tried = 0
        for n in names:
            p = os.path.join(g, n)
            if not os.path.exists(p):
                continue
            tried += 1
            with open(p, "rb") as f:
                data = f.read()
            with self.subTest(n):
                r = self.d.post("/v1/meshes", data)
                # Refused with a 4xx, or (a file assimp repairs) accepted: never a 5xx.
                self.assertTrue(r.status in (200, 201) or 400 <= r.status < 500, "%s: %r" % (n, r))
                self.assertEqual(self.d.get("/healthz").status, 200)
        # a truncated binary glTF
        with open(os.path.join(g, "BoxTextured-glTF-Binary", "BoxTextured.glb"), "rb") as f:
            glb = f.read()
        r = self.d.post("/v1/meshes", glb[: len(glb) // 2], headers={"Content-Type": "model/gltf-binary"})
        self.assertEqual(r.status, 422, r)
        self.assertGreater(tried, 5)
        self.assertEqual(self.d.get("/healthz").status, 200)
        for m in self.d.get("/v1/meshes").json()["meshes"]:
            if m["source"] == "upload":
                self.assertEqual(self.d.request("DELETE", "/v1/meshes/" + m["id"]).status, 204)


if __name__ == "__main__":
    unittest.main(verbosity=2)
