"""Run inside Blender (`blender -b --factory-startup --python import_bvh.py -- BVH OUT FRAMES`):
imports BVH with Blender's own importer (no axis conversion, scale 1) and writes the world
positions of every pose bone's head and tail at the given 0-based frames to OUT as JSON."""

import builtins
import json
import sys

import bpy
from io_anim_bvh import import_bvh
from mathutils import Matrix


def open_without_u(file, mode="r", *args, **kwargs):
    # Python 3.11 removed the 'U' open mode that this importer still passes.
    return builtins.open(file, mode.replace("U", ""), *args, **kwargs)


import_bvh.open = open_without_u


def main() -> None:
    argv = sys.argv[sys.argv.index("--") + 1 :]
    bvh_path, out_path = argv[0], argv[1]
    frames = [int(f) for f in argv[2].split(",")]
    import_bvh.load(
        bpy.context,
        bvh_path,
        target="ARMATURE",
        rotate_mode="NATIVE",
        global_scale=1.0,
        global_matrix=Matrix.Identity(4),
        frame_start=1,
        use_fps_scale=False,
        update_scene_fps=True,
        update_scene_duration=True,
    )
    arm = next(o for o in bpy.data.objects if o.type == "ARMATURE")
    scene = bpy.context.scene
    result = {"fps": scene.render.fps / scene.render.fps_base, "frames": {}}
    for f in frames:
        scene.frame_set(1 + f)
        bones = {}
        for pb in arm.pose.bones:
            head = arm.matrix_world @ pb.head
            tail = arm.matrix_world @ pb.tail
            bones[pb.name] = {"head": list(head), "tail": list(tail)}
        result["frames"][str(f)] = bones
    with open(out_path, "w") as fh:
        json.dump(result, fh)


main()
