"""Import a BVH with Blender's own importer (bpy.ops.import_anim.bvh) and write its joints' world positions.

Runs in the interop venv (bpy pins its own numpy), not in the toolkit's:

    python blender_bvh_eval.py INPUT.bvh OUTPUT.npz FRAME [FRAME ...]

FRAME is a BVH frame index k; Blender keys BVH frame k at scene frame k + 1 (its
importer starts at frame 1). OUTPUT.npz holds ``names`` (J,) and ``heads``
(F, J, 3): each bone's head (= the BVH joint) in world space, in the toolkit's
axes (+Y up) and the file's units.
"""
import sys

import bpy
import numpy as np


def main(argv):
    source, output, frames = argv[0], argv[1], [int(f) for f in argv[2:]]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_anim.bvh(filepath=source, global_scale=1.0, frame_start=1, use_fps_scale=False,
                            rotate_mode="NATIVE", axis_forward="-Z", axis_up="Y")
    rig = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
    names = [b.name for b in rig.pose.bones]
    world = np.array(rig.matrix_world)
    heads = np.empty((len(frames), len(names), 3))
    for i, k in enumerate(frames):
        bpy.context.scene.frame_set(k + 1)
        local = np.array([tuple(b.head) for b in rig.pose.bones])
        blender = local @ world[:3, :3].T + world[:3, 3]
        heads[i] = np.stack([blender[:, 0], blender[:, 2], -blender[:, 1]], axis=1)  # Z-up back to +Y up
    np.savez(output, names=np.array(names), heads=heads)


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:])
