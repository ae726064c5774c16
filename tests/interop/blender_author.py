"""Author small rigged scenes in Blender (bpy), export them with Blender's own exporters, record its deformation.

Runs in the interop venv (bpy pins its own numpy), not in the toolkit's:

    python blender_author.py OUTDIR CASE [CASE ...]

For each case OUTDIR/CASE/ gets the files Blender's glTF and USD exporters write (src.*) and truth.npz:
``rest`` (N, 3), ``posed_<clip>`` (T, N, 3) at ``frames`` (24 fps), every vertex of every mesh that an
armature deforms or that is parented to one, in object order, in the toolkit's conventions (meters, +Y up).
"""
import math
import os
import sys

import bpy
import numpy as np
from mathutils import Matrix, Quaternion

FRAMES = [0, 3, 5, 8, 10, 13, 17, 20]


def reset():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    s = bpy.context.scene
    s.render.fps = 24
    s.frame_start = 0
    s.frame_end = 20


def column(name, height=3.0, rings=13, sides=8, radius=0.2, x=0.0):
    verts, faces = [], []
    for r in range(rings):
        z = height * r / (rings - 1)
        for s in range(sides):
            t = 2 * math.pi * s / sides
            verts.append((x + radius * math.cos(t), radius * math.sin(t), z))
    for r in range(rings - 1):
        for s in range(sides):
            a, b = r * sides + s, r * sides + (s + 1) % sides
            faces.append((a, b, b + sides, a + sides))
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], faces)
    uv = me.uv_layers.new(name="UVMap")
    for poly in me.polygons:
        for li in poly.loop_indices:
            v = me.vertices[me.loops[li].vertex_index].co
            uv.data[li].uv = ((math.atan2(v.y, v.x - x) / (2 * math.pi)) % 1.0, v.z / height)
    me.update()
    obj = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def armature(name, bones, loc=(0, 0, 0), rot=(0, 0, 0), scale=(1, 1, 1)):
    """bones: list of (name, head, tail, parent, deform, roll)."""
    arm_data = bpy.data.armatures.new(name)
    arm = bpy.data.objects.new(name, arm_data)
    bpy.context.scene.collection.objects.link(arm)
    arm.location, arm.rotation_euler, arm.scale = loc, rot, scale
    bpy.context.view_layer.objects.active = arm
    bpy.ops.object.mode_set(mode="EDIT")
    for bname, head, tail, parent, deform, roll in bones:
        eb = arm_data.edit_bones.new(bname)
        eb.head, eb.tail, eb.roll = head, tail, roll
        eb.use_deform = deform
        if parent:
            eb.parent = arm_data.edit_bones[parent]
    bpy.ops.object.mode_set(mode="OBJECT")
    return arm


def chain(prefix="", x=0.0, n=3, length=1.0):
    out = []
    for i in range(n):
        out.append((f"{prefix}b{i}", (x, 0, i * length), (x, 0, (i + 1) * length),
                    f"{prefix}b{i - 1}" if i else None, True, 0.0))
    return out


def skin(obj, arm, bone_names, heights, max_influences=None, zero_below=None, parent=True):
    """Smooth weights by height; optionally keep every bone (many influences); zero for z < zero_below."""
    mod = obj.modifiers.new("Armature", "ARMATURE")
    mod.object = arm
    if parent:
        obj.parent = arm
    groups = [obj.vertex_groups.new(name=b) for b in bone_names]
    for v in obj.data.vertices:
        z = v.co.z
        if zero_below is not None and z < zero_below:
            continue
        w = np.exp(-((z - np.asarray(heights)) ** 2) / 0.5)
        if max_influences:
            keep = np.argsort(-w)[:max_influences]
            mask = np.zeros_like(w, bool)
            mask[keep] = True
            w = np.where(mask, w, 0)
        w = w / w.sum()
        for g, wi in zip(groups, w):
            if wi > 0:
                g.add([v.index], float(wi), "REPLACE")


def key_rot(arm, bone, frame, axis, deg):
    pb = arm.pose.bones[bone]
    pb.rotation_mode = "QUATERNION"
    pb.rotation_quaternion = Quaternion(axis, math.radians(deg))
    pb.keyframe_insert("rotation_quaternion", frame=frame)


def key_loc(arm, bone, frame, loc):
    pb = arm.pose.bones[bone]
    pb.location = loc
    pb.keyframe_insert("location", frame=frame)


def wave(arm, prefix="", amp=30.0, axis=(1, 0, 0)):
    for f, a in ((0, 0), (10, amp), (20, -amp * 0.5)):
        key_rot(arm, f"{prefix}b1", f, axis, a)
        key_rot(arm, f"{prefix}b2", f, (0, 1, 0), a * 0.7)
    key_loc(arm, f"{prefix}b0", 0, (0, 0, 0))
    key_loc(arm, f"{prefix}b0", 20, (0.3, 0.1, 0.2))


def set_interp(arm, kind):
    act = arm.animation_data.action
    for fc in fcurves(act):
        for kp in fc.keyframe_points:
            kp.interpolation = kind


def fcurves(act):
    if hasattr(act, "layers") and act.layers:
        out = []
        for layer in act.layers:
            for strip in layer.strips:
                for bag in strip.channelbags:
                    out.extend(bag.fcurves)
        return out
    return list(act.fcurves)


def case_arm_transform(out):
    arm = armature("Armature", chain(), loc=(1.0, -2.0, 0.5), rot=(math.radians(90), 0, math.radians(30)),
                   scale=(0.5, 0.5, 0.5))
    body = column("Body")
    skin(body, arm, ["b0", "b1", "b2"], [0.5, 1.5, 2.5])
    wave(arm)


def case_arm_transform_cm(out):
    """An FBX-style armature: 0.01 scale, +90 X, the mesh parented with its own offset."""
    bones = [(n, tuple(100 * c for c in h), tuple(100 * c for c in t), p, d, r) for n, h, t, p, d, r in chain()]
    arm = armature("Armature", bones, rot=(math.radians(90), 0, 0), scale=(0.01, 0.01, 0.01))
    body = column("Body", height=300.0, radius=20.0)
    skin(body, arm, ["b0", "b1", "b2"], [50, 150, 250])
    # the weights above use metres: redo for cm
    for g in list(body.vertex_groups):
        body.vertex_groups.remove(g)
    groups = [body.vertex_groups.new(name=b) for b in ("b0", "b1", "b2")]
    for v in body.data.vertices:
        w = np.exp(-((v.co.z / 100 - np.array([0.5, 1.5, 2.5])) ** 2) / 0.5)
        w /= w.sum()
        for g, wi in zip(groups, w):
            g.add([v.index], float(wi), "REPLACE")
    body.parent = arm
    body.matrix_parent_inverse = Matrix.Identity(4)
    body.location = (0, 0, 0)
    for f, a in ((0, 0), (10, 30), (20, -15)):
        key_rot(arm, "b1", f, (1, 0, 0), a)
        key_rot(arm, "b2", f, (0, 1, 0), a)
    key_loc(arm, "b0", 0, (0, 0, 0))
    key_loc(arm, "b0", 20, (30, 10, 20))


def case_multi_mesh(out):
    arm = armature("Armature", chain())
    a = column("Left", x=-0.5)
    b = column("Right", x=0.5, radius=0.15)
    skin(a, arm, ["b0", "b1", "b2"], [0.5, 1.5, 2.5])
    skin(b, arm, ["b1", "b2"], [1.5, 2.5])
    prop = column("Prop", height=0.4, rings=3, radius=0.1)
    bpy.context.view_layer.update()
    prop.parent = arm
    prop.parent_type = "BONE"
    prop.parent_bone = "b2"
    bpy.context.view_layer.update()
    prop.matrix_world = Matrix.Translation((0.4, 0, 2.4))
    wave(arm)


def case_influences(out):
    bones = chain(n=6, length=0.5)
    arm = armature("Armature", bones)
    body = column("Body")
    skin(body, arm, [b[0] for b in bones], [0.25 + 0.5 * i for i in range(6)], zero_below=0.3)
    for f, a in ((0, 0), (10, 20), (20, -10)):
        for i in range(1, 6):
            key_rot(arm, f"b{i}", f, (1, 0, 0) if i % 2 else (0, 1, 0), a)
    key_loc(arm, "b0", 0, (0, 0, 0))
    key_loc(arm, "b0", 20, (0.3, 0.1, 0.2))


def case_step(out):
    arm = armature("Armature", chain())
    body = column("Body")
    skin(body, arm, ["b0", "b1", "b2"], [0.5, 1.5, 2.5])
    wave(arm)
    set_interp(arm, "CONSTANT")


def case_draco_shapes(out):
    """Skinned, with a shape key at weight 0.7 on the top rings; exported Draco-compressed (sequential
    encoding, as Blender's encoder does for meshes with morph targets; weights quantized to 12 bits)."""
    arm = armature("Armature", chain())
    body = column("Body")
    skin(body, arm, ["b0", "b1", "b2"], [0.5, 1.5, 2.5])
    body.shape_key_add(name="Basis")
    key = body.shape_key_add(name="Top")
    for i, v in enumerate(body.data.vertices):
        if v.co.z > 2.2:
            key.data[i].co = (v.co.x * 1.6, v.co.y * 1.6, v.co.z + 0.1)
    key.value = 0.7
    wave(arm)


CASES = {k[5:]: v for k, v in globals().items() if k.startswith("case_")}

# export variants per case: (suffix, kind, options)
GLB = dict(export_format="GLB", export_animations=True, export_skins=True, export_morph=True)
USD = dict(export_animation=True, export_armatures=True, export_shapekeys=True)
VARIANTS = {
    "default": [("glb", GLB), ("usdc", USD)],
    "influences": [("glb", dict(GLB, export_all_influences=True)), ("usdc", USD)],
    "step": [("glb", dict(GLB, export_force_sampling=False)), ("usdc", USD)],
    "draco_shapes": [("glb", dict(GLB, export_draco_mesh_compression_enable=True))],
}


def deformed_objects():
    out = []
    for o in bpy.context.scene.objects:
        if o.type != "MESH":
            continue
        if any(m.type == "ARMATURE" for m in o.modifiers) or (o.parent and o.parent.type == "ARMATURE"):
            out.append(o)
    return out


def world(obj, mesh):
    co = np.empty(len(mesh.vertices) * 3)
    mesh.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    m = np.array(obj.matrix_world)
    return co @ m[:3, :3].T + m[:3, 3]


def axes(p):
    return np.stack([p[:, 0], p[:, 2], -p[:, 1]], axis=1)


def reset_pose(arm):
    for pb in arm.pose.bones:
        pb.location = (0, 0, 0)
        pb.rotation_quaternion = (1, 0, 0, 0)
        pb.scale = (1, 1, 1)


def truth(out_npz):
    scene = bpy.context.scene
    objs = deformed_objects()
    arms = [o for o in scene.objects if o.type == "ARMATURE"]
    for a in arms:
        a.data.pose_position = "REST"
    scene.frame_set(0)
    bpy.context.view_layer.update()
    rest = np.concatenate([world(o, o.data) for o in objs])
    counts = [len(o.data.vertices) for o in objs]
    for a in arms:
        a.data.pose_position = "POSE"
    result = {"rest": axes(rest), "counts": np.array(counts), "frames": np.array(FRAMES),
              "names": np.array([o.name for o in objs])}
    actions = {}
    for a in arms:
        ad = a.animation_data
        if ad and ad.nla_tracks:
            actions = {t.name: t.strips[0].action for t in ad.nla_tracks}
    clips = list(actions) or ["_"]
    for name in clips:
        if actions:
            arms[0].animation_data.action = actions[name]
            reset_pose(arms[0])
        posed = []
        for f in FRAMES:
            scene.frame_set(f)
            dg = bpy.context.evaluated_depsgraph_get()
            pts = []
            for o in objs:
                ev = o.evaluated_get(dg)
                me = ev.to_mesh()
                pts.append(world(ev, me))
                ev.to_mesh_clear()
            posed.append(axes(np.concatenate(pts)))
        result["posed_" + name] = np.stack(posed)
    if actions:
        arms[0].animation_data.action = actions[clips[0]]
        reset_pose(arms[0])
    scene.frame_set(0)
    np.savez(out_npz, **result)


def main(argv):
    outdir = argv[0]
    names = argv[1:] or list(CASES)
    for name in names:
        d = os.path.join(outdir, name)
        os.makedirs(d, exist_ok=True)
        reset()
        CASES[name](d)
        bpy.context.view_layer.update()
        truth(os.path.join(d, "truth.npz"))
        for suffix, opts in VARIANTS.get(name, VARIANTS["default"]):
            path = os.path.join(d, "src." + suffix)
            if suffix.endswith("glb"):
                r = bpy.ops.export_scene.gltf(filepath=path, **opts)
            else:
                r = bpy.ops.wm.usd_export(filepath=path, **opts)
            print(name, suffix, r, flush=True)


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:])
