"""Import a .glb, .usd* or .fbx in Blender (bpy) and write its evaluated skinned mesh at several times.

Runs in the interop venv (bpy pins its own numpy), not in the toolkit's:

    python blender_eval.py INPUT OUTPUT.npz FPS TIME [TIME ...]

OUTPUT.npz holds ``rest`` (N, 3) and ``posed`` (T, N, 3) in the toolkit's
conventions (meters, +Y up), for every vertex of every mesh object with an
armature modifier or below an armature (parented to a bone), in object order.
"""
import sys

import bpy
import numpy as np


def to_toolkit_axes(points):
    # Blender is Z-up; both importers turn +Y up into +Z up: (x, y, z)_ours = (x, z, -y)_blender.
    return np.stack([points[:, 0], points[:, 2], -points[:, 1]], axis=1)


def world_coords(obj, mesh):
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    m = np.array(obj.matrix_world)
    return co @ m[:3, :3].T + m[:3, 3]


def under_armature(obj):
    """A mesh parented to a bone or below an armature object follows the rig rigidly."""
    parent = obj.parent
    while parent is not None:
        if parent.type == "ARMATURE":
            return True
        parent = parent.parent
    return False


def main(argv):
    source, output, fps = argv[0], argv[1], float(argv[2])
    times = [float(t) for t in argv[3:]]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps = int(round(fps))
    scene.render.fps_base = scene.render.fps / fps
    if source.lower().endswith((".glb", ".gltf")):
        result = bpy.ops.import_scene.gltf(filepath=source)
    elif source.lower().endswith(".fbx"):
        result = bpy.ops.import_scene.fbx(filepath=source)
        scene.render.fps = int(round(fps))  # the importer takes the file's rate; sample at the caller's
        scene.render.fps_base = scene.render.fps / fps
    else:
        result = bpy.ops.wm.usd_import(filepath=source)
    if "FINISHED" not in result:
        raise SystemExit(f"Blender could not import {source}: {result}")
    skinned = [o for o in scene.objects if o.type == "MESH" and (any(m.type == "ARMATURE" for m in o.modifiers)
                                                                  or under_armature(o))]
    if not skinned:
        raise SystemExit(f"no skinned mesh object in {source}")
    # The rest pose: bone-parented objects take their matrix_world from the armature's pose.
    armatures = [o for o in scene.objects if o.type == "ARMATURE"]
    for arm in armatures:
        arm.data.pose_position = "REST"
    bpy.context.view_layer.update()
    rest = np.concatenate([world_coords(o, o.data) for o in skinned])
    for arm in armatures:
        arm.data.pose_position = "POSE"
    bpy.context.view_layer.update()
    # Blender's FBX importer puts the take's first key on the scene's start frame (1), not on frame 0.
    offset = 0.0
    if source.lower().endswith(".fbx"):
        actions = [a.animation_data.action for a in armatures if a.animation_data and a.animation_data.action]
        offset = min((act.frame_range[0] for act in actions), default=0.0)
    posed = []
    for t in times:
        frame = t * fps + offset
        scene.frame_set(int(np.floor(frame + 1e-6)), subframe=float(frame - np.floor(frame + 1e-6)))
        depsgraph = bpy.context.evaluated_depsgraph_get()
        frame_points = []
        for obj in skinned:
            evaluated = obj.evaluated_get(depsgraph)
            mesh = evaluated.to_mesh()
            frame_points.append(world_coords(evaluated, mesh))
            evaluated.to_mesh_clear()
        posed.append(np.concatenate(frame_points))
    np.savez(output, rest=to_toolkit_axes(rest), posed=np.stack([to_toolkit_axes(p) for p in posed]))


if __name__ == "__main__":
    main(sys.argv[1:])
