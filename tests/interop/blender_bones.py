"""Import an .fbx in Blender (bpy) and write its bones' world head positions at several times.

Runs in the interop venv:

    python blender_bones.py INPUT.fbx OUTPUT.json FPS TIME [TIME ...]

OUTPUT.json maps each bone name to a list (one per time) of [x, y, z] in the toolkit's conventions
(meters, +Y up). Blender's FBX importer puts the take's first key on its start frame; times count from it.
"""
import json
import sys

import bpy
import numpy as np


def main(argv):
    source, output, fps = argv[0], argv[1], float(argv[2])
    times = [float(t) for t in argv[3:]]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    result = bpy.ops.import_scene.fbx(filepath=source)
    if "FINISHED" not in result:
        raise SystemExit(f"Blender could not import {source}: {result}")
    scene.render.fps = int(round(fps))
    scene.render.fps_base = scene.render.fps / fps
    arm = next(o for o in scene.objects if o.type == "ARMATURE")
    action = arm.animation_data.action
    offset = action.frame_range[0]
    heads = {b.name: [] for b in arm.pose.bones}
    for t in times:
        frame = t * fps + offset
        scene.frame_set(int(np.floor(frame + 1e-6)), subframe=float(frame - np.floor(frame + 1e-6)))
        m = np.array(arm.matrix_world)
        for bone in arm.pose.bones:
            p = m @ np.append(np.array(bone.head), 1.0)
            heads[bone.name].append([p[0], p[2], -p[1]])  # Blender Z up -> the toolkit's Y up
    with open(output, "w") as f:
        json.dump(heads, f)


if __name__ == "__main__":
    main(sys.argv[1:])
