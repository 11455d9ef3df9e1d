"""Run by Blender (`blender -b --factory-startup --python tests/blender_import.py -- JOB.json`), not by
pytest: imports a .glb through Blender's glTF importer and a BVH through its BVH importer, in one
process, and writes what it found as JSON to the job's `report` path.

The job: {"fps": scene frame rate, "glb": path, "joint": a joint's name, "frame": a keyframe's index,
"bvh": path, "report": path}. The report: {"glb_bones", "keyframes" (every keyframe's frame number of
the imported action), "position" (the joint's world position, Blender's Z-up metres, at that
keyframe), "bvh_bones"}.
"""

import builtins
import json
import sys

import bpy
import numpy
from io_anim_bvh import import_bvh

# Debian's Blender 3.4 glTF importer calls `numpy.bool`, an alias that Debian's numpy 1.24 removed
# (the importer stops with AttributeError); the alias meant the builtin bool.
if not hasattr(numpy, "bool"):
    numpy.bool = bool
# Its BVH importer opens files in mode "rU", which Python 3.11 (Debian's, that Blender runs on) refuses;
# it meant universal newlines, which "r" is.
import_bvh.open = lambda path, mode="r", *rest, **named: builtins.open(
    path, mode.replace("U", ""), *rest, **named
)

job = json.loads(open(sys.argv[sys.argv.index("--") + 1]).read())
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps, scene.render.fps_base = job["fps"], 1.0
bpy.ops.import_scene.gltf(filepath=job["glb"])
armature = next(o for o in scene.objects if o.type == "ARMATURE")
action = armature.animation_data.action
keyframes = sorted({point.co[0] for curve in action.fcurves for point in curve.keyframe_points})
scene.frame_set(int(round(keyframes[job["frame"]])))
bpy.context.view_layer.update()
head = armature.matrix_world @ armature.pose.bones[job["joint"]].head
report = {"glb_bones": len(armature.data.bones), "keyframes": keyframes, "position": list(head)}
for thing in list(scene.objects):
    bpy.data.objects.remove(thing, do_unlink=True)
bpy.ops.import_anim.bvh(filepath=job["bvh"])
imported = next(o for o in scene.objects if o.type == "ARMATURE")
report["bvh_bones"] = len(imported.data.bones)
with open(job["report"], "w") as out:
    json.dump(report, out)
