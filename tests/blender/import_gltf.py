"""Run inside Blender (`blender -b --factory-startup -noaudio --python import_gltf.py -- GLB OUT
FPS FRAMES`): imports a glTF/GLB with Blender's own importer (`bpy.ops.import_scene.gltf`) and
writes to OUT as JSON the world position of every pose bone's head (Blender's world: metres,
+Z up) at the given 0-based keyframes, found from the imported action's own keyframe times.

The importer may turn bones to its liking ("bone guessing"), but a bone's head is its joint's
position whatever the bone's orientation, so heads are what the test compares."""

import json
import sys

import bpy
import numpy as np

# Blender 3.4's glTF importer still uses `np.bool`, which NumPy 1.24 removed.
if "bool" not in np.__dict__:
    np.bool = bool


def main() -> None:
    argv = sys.argv[sys.argv.index("--") + 1 :]
    path, out_path, fps = argv[0], argv[1], float(argv[2])
    frames = [int(f) for f in argv[3].split(",")]
    scene = bpy.context.scene
    # The importer turns keyframe times into scene frames at the scene's rate.
    scene.render.fps = round(fps)
    scene.render.fps_base = round(fps) / fps
    bpy.ops.import_scene.gltf(filepath=path)
    arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
    meshes = [o for o in bpy.data.objects if o.type == "MESH"]
    if len(arms) != 1:
        raise SystemExit(f"expected one armature, got {len(arms)}")
    arm = arms[0]
    action = arm.animation_data.action if arm.animation_data else None
    if action is None:
        raise SystemExit("the armature has no action")
    keys = sorted({round(k.co[0], 4) for fc in action.fcurves for k in fc.keyframe_points})
    result = {
        "keys": len(keys),
        "first_key": keys[0],
        "bones": len(arm.pose.bones),
        "meshes": [m.name for m in meshes],
        "skinned": [m.name for m in meshes if any(md.type == "ARMATURE" for md in m.modifiers)],
        "frames": {},
    }
    for f in frames:
        at = keys[f]
        scene.frame_set(int(at // 1), subframe=at - at // 1)
        result["frames"][str(f)] = {
            pb.name: list(arm.matrix_world @ pb.head) for pb in arm.pose.bones
        }
    with open(out_path, "w") as fh:
        json.dump(result, fh)


main()
