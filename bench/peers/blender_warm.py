"""blender_warm.py — Blender's Workbench engine in one background process, fed model after
model: the warm form of a Blender thumbnailer. The scene (engine, size, camera) is set up
once; each image: remove the last model, import the glTF, frame it with the camera on its
bounding box, render to a PNG file. Prints one line
per model:
  RESULT model=NAME width=W height=H runs=N median_ms=... p10_ms=... p90_ms=... first_ms=...
usage: blender -b --factory-startup --python bench/peers/blender_warm.py -- \
           --size WxH --runs N [--aa OFF|FXAA|5|8|...] --out DIR MODEL.glb...
"""
import math
import os
import sys
import time

import bpy
from mathutils import Vector

try:  # Blender 3.4's glTF importer uses np.bool, which Debian 12's numpy 1.24 removed
    import numpy

    if not hasattr(numpy, "bool"):
        numpy.bool = bool
except ImportError:
    pass  # the importer then says that it needs numpy (Debian: python3-numpy)


def args():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    size, runs, out, models, aa = (256, 256), 10, "/tmp", [], ""
    i = 0
    while i < len(argv):
        if argv[i] == "--size":
            size = tuple(int(x) for x in argv[i + 1].split("x"))
            i += 1
        elif argv[i] == "--runs":
            runs = int(argv[i + 1])
            i += 1
        elif argv[i] == "--aa":
            aa = argv[i + 1]
            i += 1
        elif argv[i] == "--out":
            out = argv[i + 1]
            i += 1
        else:
            models.append(os.path.abspath(argv[i]))
        i += 1
    return size, runs, out, models, aa


def setup(size, aa):
    """The scene, once: Workbench, the size, a camera."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = True
    scene.render.image_settings.file_format = "PNG"
    scene.display.shading.light = "STUDIO"
    if aa:
        scene.display.render_aa = aa  # Workbench's anti-aliasing samples: OFF, FXAA, 5, 8 (default), 11, 16, 32
    cam_data = bpy.data.cameras.new("cam")
    cam_data.angle = math.radians(30)
    cam = bpy.data.objects.new("cam", cam_data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    return scene, cam


def render_one(scene, cam, path, out):
    """One thumbnail: drop the last model, import this one, frame it, render."""
    for o in list(scene.objects):
        if o is not cam:
            bpy.data.objects.remove(o, do_unlink=True)
    for block in (bpy.data.meshes, bpy.data.materials, bpy.data.images):
        for item in list(block):
            if item.users == 0:
                block.remove(item)
    bpy.ops.import_scene.gltf(filepath=path)
    meshes = [o for o in scene.objects if o.type == "MESH"]
    pts = [o.matrix_world @ Vector(c) for o in meshes for c in o.bound_box]
    lo = Vector([min(p[k] for p in pts) for k in range(3)])
    hi = Vector([max(p[k] for p in pts) for k in range(3)])
    center, radius = (lo + hi) / 2, max((hi - lo).length / 2, 1e-6)
    dist = radius / math.sin(cam.data.angle / 2)
    cam.location = center + Vector((0, -dist, 0))
    cam.rotation_euler = (math.radians(90), 0, 0)
    cam.data.clip_start, cam.data.clip_end = dist / 100, dist * 4
    scene.render.filepath = os.path.join(out, "blender-" + os.path.basename(path) + ".png")
    bpy.ops.render.render(write_still=True)


def quantile(v, p):
    s = sorted(v)
    x = p * (len(s) - 1)
    i = int(x)
    return s[i] + (x - i) * (s[i + 1] - s[i]) if i + 1 < len(s) else s[i]


def main():
    size, runs, out, models, aa = args()
    scene, cam = setup(size, aa)
    for path in models:
        times = []
        first = 0.0
        for r in range(runs + 1):  # run 0: the first image (start-up work) is reported apart
            t0 = time.perf_counter()
            render_one(scene, cam, path, out)
            ms = (time.perf_counter() - t0) * 1e3
            if r == 0:
                first = ms
            else:
                times.append(ms)
        print("RESULT model=%s aa=%s width=%d height=%d runs=%d median_ms=%.1f p10_ms=%.1f p90_ms=%.1f first_ms=%.1f"
              % (os.path.basename(path), aa or scene.display.render_aa, size[0], size[1], runs, quantile(times, 0.5), quantile(times, 0.1),
                 quantile(times, 0.9), first), flush=True)


main()
