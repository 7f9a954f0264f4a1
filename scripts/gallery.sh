#!/usr/bin/env bash
# The preset gallery: renders every presets/*.json into docs/gallery/<name>.png and writes
# docs/gallery.md (a table of the images with the paper figure each preset reproduces, its
# primitives, and the variations it uses, read from the preset files themselves).
# Rerunnable: it overwrites the images and the page. Builds build/primshade when it is missing;
# PRIMSHADE=path/to/primshade uses another binary instead. SIZE=WxH (default 320x320) sets the
# size of the images (the presets themselves are 384x384, the golden tests' size).
# Does NOT: touch the golden references (tests/render/golden), or need a daemon.
set -euo pipefail
cd "$(dirname "$0")/.."

size=${SIZE:-320x320}
width=${size%x*}
height=${size#*x}
python=${PYTHON:-python3}

if [ -z "${PRIMSHADE:-}" ]; then
  PRIMSHADE=build/primshade
  if [ ! -x "$PRIMSHADE" ]; then
    echo "== building $PRIMSHADE"
    cmake -S . -B build >/dev/null
    cmake --build build -j 2 --target primshade
  fi
fi
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}

mkdir -p docs/gallery
render() {  # render OUT.png [override...]: the preset on stdin, with JSON overrides key=value
  local out=$1; shift
  "$python" -c '
import json, sys
d = json.load(sys.stdin)
for kv in sys.argv[1:]:
    path, value = kv.split("=", 1)
    obj = d
    keys = path.split(".")
    for k in keys[:-1]:
        obj = obj.setdefault(k, {})
    obj[keys[-1]] = json.loads(value)
json.dump(d, sys.stdout)' "$@" | "$PRIMSHADE" render - -o "$out" --width "$width" --height "$height" --png-level 9
}

for f in presets/*.json; do
  name=$(basename "$f" .json)
  echo "== $name"
  render "docs/gallery/$name.png" < "$f"
done
# Second views of the two presets whose variations depend on the shot (as the paper shows
# two images of each): the sanguine seen from behind, and the impact before it happens.
echo "== sanguine, from behind"
render docs/gallery/sanguine-behind.png camera.azimuth=180 < presets/sanguine.json
echo "== impact, before the impact"
render docs/gallery/impact-before.png time=0.5 < presets/impact.json

echo "== docs/gallery.md"
"$python" - "$width" "$height" <<'PY'
import json, os, sys

width, height = sys.argv[1], sys.argv[2]
# What each preset reproduces: paper figure, then one sentence. Presets not listed here are
# still shown, with their layer names only.
PAPER = {
    "minimal": ("Figure 1, minimal (first example)",
                "A single white specular primitive whose extent is deformed by convexity in an "
                "exaggerated way: the three bumps catch the light, the central dent stays dark."),
    "minimal-opposite": ("Figure 1, minimal (second example)",
                         "Two opposite specular primitives, both deformed by convexity, so that the "
                         "details on both sides of the shape are drawn."),
    "anisotropic-metal": ("Figure 1, minimal (third example)",
                          "Three anisotropic primitives (a half-specular base and two highlights, "
                          "stretched along the torus's mesh tangents) for brushed metal."),
    "comics": ("Figure 1, comics",
               "Seven primitives lit from three directions: flat comics tones whose edges follow "
               "the bumps (enhancement), colours darkened in concavities (concave ramps), a hard "
               "rim and an ink contour from a camera-bound light behind the object."),
    "cartoon-6": ("Figure 7, cartoon (left, 6 primitives)",
                  "Hard steps (cutoff = falloff = 0, extent > 0) for two lit bands and a highlight, "
                  "an embossing band and a contour from camera-bound lights."),
    "cartoon-4": ("Figure 7, cartoon (right, 4 primitives)",
                  "The simplest cartoon: shadow colour, one lit step, a hard highlight and a "
                  "contour from a light bound to the camera."),
    "glossy": ("Figure 7, glossy (6 primitives)",
               "Diffuse body, two reflections, a broad gloss and an exaggerated rim, with the same "
               "shape-based deformation on the diffuse and highlight primitives; the lights sit in "
               "the common illumination frame (turned 15 degrees), as the paper's two dog images "
               "differ only in colour and light positions."),
    "velvet": ("Figure 7, anisotropic (velvet, 4 primitives)",
               "A dark pile colour and a soft diffuse body, with two anisotropic sheens: one a "
               "specular primitive lit from behind (the model's exaggerated rim) for the grazing "
               "shine of velvet."),
    "gold": ("Figure 7, anisotropic (gold, 4 primitives)",
             "Dark bronze ambient, a gold diffuse ramp shaped by curvature, and two highlights "
             "stretched along meridian tangents."),
    "sanguine": ("Figure 8, sanguine (3 primitives)",
                 "Red chalk on toned paper: the reddish and whitish primitives change profile, "
                 "extent, colour and opacity when the object is seen from behind (by facing); the "
                 "ambient paper tone stays constant. Second image: the same preset from behind."),
    "beetle": ("Figure 8, beetle (7 primitives)",
               "Sharp, strong highlights only on top of the shell (profiles and opacity mapped by "
               "height), while the bottom is depicted by an exaggerated shape-based deformation of "
               "a diffuse primitive (enhancement mapped by height)."),
    "impact": ("Figure 8, elephant (keyframed)",
               "Shape-based deformations switched on at each impact (t = 1 s and t = 2 s) and "
               "decaying over 0.6 s, with a thicker contour; rendered at t = 1.1 s. Second image: "
               "the same preset at t = 0.5 s, before the impact."),
    "aerial": ("Figure 8, aerial perspective (landscape)",
               "Depth mapped onto the primitives: the diffuse primitive's colour fades into the haze "
               "and its shape deformation is suppressed with depth; a slightly specular primitive "
               "appears only in the foreground."),
    "phong": ("reference behaviour (not a paper figure)",
              "Ambient, Lambert diffuse and Phong specular with the geometric term."),
    "half-lambert": ("reference behaviour (not a paper figure)",
                     "A Half-Lambert ramp (cutoff 180) and a convexity-enhanced highlight."),
    "cartoon": ("reference behaviour (not a paper figure)",
                "Three hard steps: shadow, lit band and highlight."),
}
EXTRA = {"sanguine": ("sanguine-behind", "seen from behind (camera azimuth 180)"),
         "impact": ("impact-before", "at t = 0.5 s, before the impact")}
ORDER = ["minimal", "minimal-opposite", "anisotropic-metal", "comics", "cartoon-6", "cartoon-4",
         "glossy", "velvet", "gold", "sanguine", "beetle", "impact", "aerial",
         "phong", "half-lambert", "cartoon"]
ANGLES = {"extent", "falloff", "cutoff", "enhancement"}
PARAMS = ["specularity", "extent", "falloff", "cutoff", "anisotropy", "enhancement",
          "transition", "opacity", "color"]

def num(x):
    return ("%g" % x) if isinstance(x, (int, float)) else "`%s`" % x

def unit(field):
    return "°" if field in ANGLES else ""

def describe(field, v):
    """One variation in words."""
    u = unit(field)
    if "keys" in v:
        keys = ", ".join("t=%s: %s%s" % (num(t), num(x), u) for t, x in v["keys"])
        return "`%s` keyframed (%s): %s" % (field, v.get("interp", "linear"), keys)
    by = v["by"]
    lo, hi = v.get("from", [0, 180] if by == "facing" else [0, 1])
    qty = {"depth": "view depth %s..%s (0 nearest)" % (num(lo), num(hi)),
           "facing": "facing %s°..%s° (angle between the view and the object's %s axis)"
                     % (num(lo), num(hi), "+Z" if "axis" not in v else v["axis"]),
           "height": "height %s..%s (0 bottom, 1 top)" % (num(lo), num(hi)),
           "mask": "mask `%s` %s..%s" % (v.get("image"), num(lo), num(hi))}[by]
    a, b = v["to"]
    return "`%s` by %s: %s%s → %s%s (%s)" % (field, qty, num(a), u, num(b), u, v.get("ease", "linear"))

def variations(layer):
    out = []
    for p in PARAMS:
        if isinstance(layer.get(p), dict):
            out.append(describe(p, layer[p]))
    for i, stop in enumerate(layer.get("ramp", [])):
        if isinstance(stop.get("color"), dict):
            out.append(describe("ramp[%d].color" % i, stop["color"]))
    if "ramp_concave" in layer:
        out.append("a second ramp for concavities (blended by tanh(κχ), χ = %s)"
                   % num(layer.get("transition", 1)))
    if layer.get("enhancement") and not isinstance(layer["enhancement"], dict):
        out.append("extent deformed by curvature (µ = %s°, χ = %s)"
                   % (num(layer["enhancement"]), num(layer.get("transition", 1))))
    if layer.get("anisotropy") and not isinstance(layer["anisotropy"], dict):
        out.append("anisotropic (λ = %s, %s tangents)" % (num(layer["anisotropy"]),
                                                           layer.get("tangents", "mesh")))
    return out

names = sorted(f[:-5] for f in os.listdir("presets") if f.endswith(".json"))
names = [n for n in ORDER if n in names] + [n for n in names if n not in ORDER]
rows = []
for n in names:
    with open(os.path.join("presets", n + ".json")) as f:
        d = json.load(f)
    layers = d.get("layers", [])
    lights = {l.get("id", str(i)): l for i, l in enumerate(d.get("lights", []))}
    fig, summary = PAPER.get(n, ("—", ""))
    img = '<img src="gallery/%s.png" width="%s" alt="%s">' % (n, width, n)
    if n in EXTRA:
        extra, what = EXTRA[n]
        img += '<br><img src="gallery/%s.png" width="%s" alt="%s"><br><sub>%s</sub>' % (extra, width, extra, what)
    head = ["**%s**" % n, "*%s*" % fig, "%d primitive%s, %d light%s, `%s`"
            % (len(layers), "" if len(layers) == 1 else "s", len(lights), "" if len(lights) == 1 else "s",
               d.get("mesh", "builtin:sphere"))]
    if "time" in d:
        head.append("`time` = %s s" % num(d["time"]))
    if d.get("illumination"):
        head.append("illumination frame: %s" % ", ".join("%s %s°" % (k, num(v)) for k, v in d["illumination"].items()))
    if summary:
        head.append(summary)
    prims = []
    for i, l in enumerate(layers):
        light = l.get("light", 0)
        lt = d.get("lights", [])[light] if isinstance(light, int) else lights.get(light, {})
        space = lt.get("space", "camera")
        text = "%d. %s <sub>(light `%s`, %s space, blend %s)</sub>" % (
            i + 1, l.get("name", "layer %d" % i), light, space, l.get("blend", "alpha"))
        for v in variations(l):
            text += "<br>&nbsp;&nbsp;&nbsp;– " + v
        prims.append(text)
    rows.append("| %s | %s | %s |" % (img, "<br>".join(head), "<br>".join(prims)))

page = """# Gallery: the paper's styles as presets

Every style in `presets/` rendered on a built-in mesh, bottom primitive (layer) first. The
styles reproduce, as closely as the text of *Dynamic Stylized Shading Primitives*
(Vanderhaeghe et al., NPAR 2011) allows, its Figures 1, 7 and 8, each with the number of
primitives the paper states (the paper does not give counts for the elephant and the
landscape). Each primitive's name says what it does; the variations (keyframes over
`time`, mappings of depth, facing or height) are listed under it. The fields are documented
in [STYLE.md](STYLE.md) and the renderer's units (κ in 1/output pixels, so `transition` is
about the size in pixels of the features that respond) in [RENDERING.md](RENDERING.md).

Generated by `scripts/gallery.sh` (rerun it after changing a preset): images %sx%s, the
presets themselves are 384x384, the size of their golden references
(`tests/render/golden/preset-<name>.png`). Curvature effects depend on the on-screen size
(κ is per pixel), so a smaller image shows slightly stronger deformations.

| image | preset | primitives, bottom to top |
| --- | --- | --- |
%s
""" % (width, height, "\n".join(rows))
with open("docs/gallery.md", "w") as f:
    f.write(page)
PY
echo "done: docs/gallery.md, docs/gallery/*.png"
