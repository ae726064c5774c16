"""What Blender's own exporters write, rebuilt at test time, read and converted as Blender and UsdSkel see it.

Found by exporting rigged scenes from Blender 4.5 (bpy.ops.export_scene.gltf, bpy.ops.wm.usd_export) and
comparing the toolkit's deformation with Blender's (tests/interop/test_blender_exports.py does it with
Blender itself when it is installed). Each case here reproduces one trait of those files without Blender.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from armature_rig import write_armature_rig
from rigs import random_quats, random_skeleton, random_skin
from toolkit import io
from toolkit.model import Animation, Asset, Mesh, Skeleton, Skin
from toolkit.ops.lbs import skin_asset
from usd_reference import baked_points, validation_errors


def _world_baked(path, codes: list[float]) -> np.ndarray:
    """BakeSkinning's points (in each mesh's own space) taken to the stage's world, all meshes, (T, N, 3)."""
    from pxr import Usd, UsdGeom

    baked = baked_points(path, codes)
    stage = Usd.Stage.Open(str(path))
    out = []
    for name, points in baked.items():
        prim = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh) and p.GetName() == name)
        frames = []
        for t, p in zip(codes, points):
            m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode(t))).T
            frames.append(p @ m[:3, :3].T + m[:3, 3])
        out.append(np.stack(frames))
    return np.concatenate(out, axis=1)


def _our_world(asset) -> np.ndarray:
    return np.concatenate([p for p in skin_asset(asset) if p is not None], axis=1)


@pytest.mark.parametrize("animated", [False, True], ids=["static", "animated"])
def test_an_armature_transform_authored_as_time_samples_only_is_read(tmp_path, animated):
    """Blender's USD exporter writes the armature object's transform (the SkelRoot's xformOps) as time
    samples with no default value; read at the Default time those ops were absent, and the figure sat at
    the stage origin, unrotated and unscaled (3.2 m off Blender and BakeSkinning on a rotated, scaled,
    moved armature). An armature object with keys moves the whole figure per frame."""
    from pxr import Gf, Usd, UsdGeom, UsdSkel

    asset = io.read(write_armature_rig(tmp_path / "rig.glb"))
    path = tmp_path / "blender.usda"
    io.write(asset, path)
    stage = Usd.Stage.Open(str(path))
    root = next(p for p in stage.Traverse() if p.IsA(UsdSkel.Root))
    xf = UsdGeom.Xformable(root)
    translate, rotate, scale = xf.AddTranslateOp(), xf.AddRotateXYZOp(), xf.AddScaleOp()
    codes = [float(c) for c in stage.GetPrimAtPath(root.GetPath()).GetStage().GetPrimAtPath(
        next(p.GetPath() for p in stage.Traverse() if p.IsA(UsdSkel.Animation))).GetAttribute(
        "rotations").GetTimeSamples()]
    for k, t in enumerate(codes if animated else codes[:1]):
        translate.Set(Gf.Vec3d(1.0 + 0.5 * k, -2.0, 0.5), t)
        rotate.Set(Gf.Vec3f(90.0, 0.0, 30.0 + 10 * k), t)
        scale.Set(Gf.Vec3f(0.5, 0.5, 0.5), t)
    stage.Save()
    assert validation_errors(path) == []
    expected = _world_baked(path, codes)
    ours = _our_world(io.read(path))
    assert np.abs(expected[0]).max() > 0.5  # the transform moved the figure away from where it was bound
    assert np.abs(ours - expected).max() < 1e-5
    out = tmp_path / "out.usdc"
    io.write(io.read(path), out)  # converted, the figure stays where Blender shows it
    assert np.abs(_world_baked(out, codes) - expected).max() < 1e-5


def _six_influence_asset() -> Asset:
    rng = np.random.default_rng(6)
    skeleton = random_skeleton(rng, 8)
    points = rng.uniform(-1, 1, (30, 3))
    faces = np.array([[i, (i + 1) % 30, (i + 2) % 30] for i in range(0, 30, 3)])
    skin = random_skin(rng, 30, 8, 6)
    frames = 4
    clip = Animation(name="take", fps=24.0, times=np.arange(frames) / 24.0,
                     rotations=random_quats(rng, (frames, 8)),
                     translations=np.broadcast_to(skeleton.rest_local[:, :3, 3], (frames, 8, 3)).copy())
    return Asset(skeleton=skeleton, meshes=(Mesh(name="body", points=points, faces=faces),), skins=(skin,),
                 animations=(clip,))


def test_convert_keeps_more_than_four_influences_in_usd(tmp_path):
    """Blender exports every influence (``export_all_influences``, and its USD exporter always): ``toolkit
    convert`` cut them to 4 for a USD output too (the --max-influences default meant for glTF), moving a
    6-influence Blender rig 0.012 m; UsdSkel takes any count per point."""
    from toolkit.pipeline import convert

    source = tmp_path / "six.glb"
    io.write(_six_influence_asset(), source, max_influences=8)
    asset = io.read(source)
    assert asset.skins[0].influences == 6
    out = tmp_path / "six.usdc"
    convert(source, out)
    assert io.read(out).skins[0].influences == 6
    clip = asset.animations[0]
    codes = [float(c) for c in np.round(clip.times * clip.fps)]
    assert np.abs(_world_baked(out, codes) - _our_world(asset)).max() < 1e-5
    glb = tmp_path / "four.glb"
    convert(source, glb)  # glTF keeps its documented default of 4
    assert io.read(glb).skins[0].influences == 4
    convert(source, tmp_path / "four.usda", max_influences=4)  # and an explicit limit still applies
    assert io.read(tmp_path / "four.usda").skins[0].influences == 4


def test_a_skin_over_two_root_joints_is_written_with_a_common_root(tmp_path):
    """Blender's glTF exporter adds a ``neutral_bone`` root joint for vertices without weights: one mesh
    skinned to two root hierarchies. Converting such a .glb to .glb failed ("a glTF skin's joints need one
    common root"); the writer now puts both roots under a plain node, and Khronos finds no error."""
    from gltf_validator import assert_valid

    asset = io.read(write_armature_rig(tmp_path / "rig.glb"))
    skel = asset.skeleton
    neutral = Skeleton(names=list(skel.names) + ["neutral_bone"], parents=np.append(skel.parents, -1),
                       rest_local=np.concatenate([skel.rest_local, np.eye(4)[None]]),
                       bind_world=np.concatenate([skel.bind_world, np.eye(4)[None]]))
    skin = asset.skins[0]
    idx, w = skin.joint_indices.copy(), skin.weights.copy()
    idx[:4], w[:4] = skel.joint_count, np.eye(w.shape[1])[0]  # the bottom ring: only the neutral bone
    clips = tuple(dataclasses.replace(
        c, rotations=np.concatenate([c.rotations, np.tile([0, 0, 0, 1.0], (c.frame_count, 1, 1))], axis=1),
        translations=np.concatenate([c.translations, np.zeros((c.frame_count, 1, 3))], axis=1),
        scales=None if c.scales is None else np.concatenate([c.scales, np.ones((c.frame_count, 1, 3))], axis=1))
        for c in asset.animations)
    two_roots = Asset(skeleton=neutral, meshes=asset.meshes,
                      skins=(Skin(joint_indices=idx, weights=w, geom_bind=skin.geom_bind),), animations=clips)
    out = tmp_path / "out.glb"
    io.write(two_roots, out)
    assert_valid(out)
    back = io.read(out)
    assert np.abs(_our_world(back) - _our_world(two_roots)).max() < 1e-5
    rest = np.concatenate([p for p in skin_asset(two_roots, None)], axis=1)
    assert np.abs(_our_world(two_roots)[:, :4] - rest[:, :4]).max() < 1e-9  # the neutral bone holds them still


def test_usd_channels_sampled_at_different_times_are_valid_and_read_as_usdskel_does(tmp_path):
    """Blender's USD exporter writes only the samples a channel needs (a constant-interpolation key is two
    samples, an unkeyed channel none): translations, rotations and scales at different time codes are
    valid UsdSkel. ``toolkit validate`` called it an error (exit 1 on Blender's own file); a warning now,
    and the reader's clip deforms as BakeSkinning does at every code."""
    from pxr import Usd, UsdSkel

    from toolkit.validation import validate_file

    asset = io.read(write_armature_rig(tmp_path / "rig.glb"))
    path = tmp_path / "sparse.usda"
    io.write(asset, path)
    stage = Usd.Stage.Open(str(path))
    anim = next(p for p in stage.Traverse() if p.IsA(UsdSkel.Animation))
    translations = anim.GetAttribute("translations")
    codes = translations.GetTimeSamples()
    for t in codes[1:-1]:  # translations keep their ends only: USD interpolates between them
        translations.ClearAtTime(t)
    stage.Save()
    findings = validate_file(path).findings
    assert [f.code for f in findings if f.severity == "error"] == []
    assert "USD_ANIM_SAMPLES_DIFFER" in [f.code for f in findings]
    ours = io.read(path)
    expected = _world_baked(path, [float(c) for c in codes])
    assert np.abs(_our_world(ours) - expected).max() < 1e-5


def test_a_usd_mesh_whose_animated_transform_follows_a_joint_moves_with_it(tmp_path):
    """Blender's USD exporter writes a mesh parented to a bone as an Xform with the bone's motion baked into
    time samples (USD cannot parent to a joint). Read as static geometry it stood still while the figure
    moved (0.15 m off Blender); it is read as rigidly bound to the joint it follows, and so converts to a
    .glb (Khronos-clean) that moves the same."""
    from pxr import Gf, Usd, UsdGeom, UsdSkel

    from gltf_validator import assert_valid
    from toolkit.ops.fk import forward_kinematics

    asset = io.read(write_armature_rig(tmp_path / "rig.glb"))
    path = tmp_path / "prop.usda"
    io.write(asset, path)
    back = io.read(path)
    clip = back.animations[0]
    j = back.skeleton.index("j2")
    world = forward_kinematics(back.skeleton, clip)[:, j]
    offset = np.eye(4)
    offset[:3, 3] = [0.1, 0.2, 0.0]
    stage = Usd.Stage.Open(str(path))
    root = next(p for p in stage.Traverse() if p.IsA(UsdSkel.Root))
    holder = UsdGeom.Xform.Define(stage, root.GetPath().AppendChild("Prop"))
    op = holder.AddTransformOp()
    codes = np.round(clip.times * clip.fps)
    for t, m in zip(codes, world):
        op.Set(Gf.Matrix4d((m @ offset).T.tolist()), float(t))
    tri = UsdGeom.Mesh.Define(stage, holder.GetPath().AppendChild("Prop"))
    points = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0]], float)
    tri.GetPointsAttr().Set([Gf.Vec3f(*p) for p in points])
    tri.GetFaceVertexCountsAttr().Set([3])
    tri.GetFaceVertexIndicesAttr().Set([0, 1, 2])
    stage.Save()
    ours = io.read(path)
    k = [m.name for m in ours.meshes].index("Prop")
    expected = (world @ offset)[:, None, :3, :3] @ points[None, :, :, None]
    expected = expected[..., 0] + (world @ offset)[:, None, :3, 3]
    assert np.abs(skin_asset(ours)[k] - expected).max() < 1e-5
    glb = tmp_path / "prop.glb"
    io.write(ours, glb)
    assert_valid(glb)
    assert np.abs(skin_asset(io.read(glb))[k] - expected).max() < 1e-5


def test_usd_points_without_weights_stay_in_place_as_in_blender(tmp_path):
    """Blender's USD exporter writes vertices in no vertex group as all-zero influences (Blender leaves them
    where they are; UsdSkel collapses them onto the skeleton's origin). The reader refused the file ("no
    positive weight to normalize"); it binds them to an added ``neutral_bone`` root, as Blender's glTF
    exporter does, and the .glb and .usdc it writes deform like Blender (UsdSkel agreeing)."""
    from pxr import Usd, UsdGeom

    from gltf_validator import assert_valid

    asset = io.read(write_armature_rig(tmp_path / "rig.glb"))
    path = tmp_path / "unweighted.usda"
    io.write(asset, path)
    stage = Usd.Stage.Open(str(path))
    mesh = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    weights = mesh.GetAttribute("primvars:skel:jointWeights")
    size = weights.GetMetadata("elementSize")
    w = np.array(weights.Get()).reshape(-1, size)
    w[:4] = 0.0  # the bottom ring
    weights.Set(w.ravel().tolist())
    stage.Save()
    ours = io.read(path)
    assert ours.skeleton.names[-1] == "neutral_bone"
    moved = _our_world(ours)
    rest = UsdGeom.Mesh(mesh).GetPointsAttr().Get()
    assert np.abs(moved[:, :4] - np.array(rest)[None, :4]).max() < 1e-6
    expected = _our_world(asset)
    assert np.abs(moved[:, 4:] - expected[:, 4:]).max() < 1e-5 and np.abs(expected[:, :4] - moved[:, :4]).max() > 0.01
    glb, usdc = tmp_path / "out.glb", tmp_path / "out.usdc"
    io.write(ours, glb)
    io.write(ours, usdc)
    assert_valid(glb)
    assert validation_errors(usdc) == []
    assert np.abs(_our_world(io.read(glb)) - moved).max() < 1e-5
    clip = ours.animations[0]
    assert np.abs(_world_baked(usdc, [float(c) for c in np.round(clip.times * clip.fps)]) - moved).max() < 1e-5


@pytest.mark.parametrize("delta, flagged", [(6e-7, False), (3e-6, True)])
def test_weight_sums_of_many_influences_are_judged_as_khronos_does(tmp_path, delta, flagged):
    """The Khronos validator sums a vertex's weights in float32 and allows 2e-7 per non-zero weight;
    ``toolkit validate`` allowed 1.2e-7 in all and called Blender's 6-influence export (sums 1 +- a few
    float32 ulps, Khronos-clean) an error."""
    import pygltflib

    from gltf_validator import validate
    from toolkit.validation import validate_file

    source = tmp_path / "six.glb"
    io.write(_six_influence_asset(), source, max_influences=8)
    doc = pygltflib.GLTF2().load(str(source))
    blob = bytearray(doc.binary_blob())
    accessor = doc.accessors[doc.meshes[0].primitives[0].attributes.WEIGHTS_0]
    view = doc.bufferViews[accessor.bufferView]
    start = view.byteOffset + (accessor.byteOffset or 0)
    weights = np.frombuffer(bytes(blob[start:start + accessor.count * 16]), dtype=np.float32).reshape(-1, 4).copy()
    weights[:, 0] += np.float32(delta)
    blob[start:start + weights.nbytes] = weights.tobytes()
    doc.set_binary_blob(bytes(blob))
    path = tmp_path / "sums.glb"
    doc.save_binary(str(path))
    khronos = [m["code"] for m in validate(path)[0]["issues"]["messages"] if m["severity"] == 0]
    ours = [f.code for f in validate_file(path).findings if f.severity == "error"]
    assert ("ACCESSOR_WEIGHTS_NON_NORMALIZED" in khronos) == flagged
    assert ("SKIN_WEIGHT_SUM" in ours) == flagged


def test_a_centimeter_rig_below_a_scaled_armature_keeps_its_scale_exact_in_usd(tmp_path):
    """An FBX-style rig (bones in centimeters below an armature object scaled 0.01, as Blender exports
    Mixamo characters to glTF): the toolkit folds that scale into the root joints, and UsdSkel stores
    animation scales as halves (0.01 -> 0.0099945), which moved the points 6.4e-4 m in BakeSkinning, and
    Blender's USD importer, dropping the scale of the binds, put them 3 m off. The writer puts that scale on
    the SkelRoot (double) and writes the joints unscaled."""
    from toolkit.transforms import compose_trs

    rng = np.random.default_rng(1)
    joints, frames = 6, 5
    base = random_skeleton(rng, joints, bind_at_rest=True)
    t = base.rest_local[:, :3, 3] * 100.0  # centimeters below the root
    roots = base.parents < 0
    t[roots] = [0.2, 0.0, 0.1]
    scale = np.where(roots[:, None], 0.01, 1.0) * np.ones((joints, 3))
    q = random_quats(rng, (joints,))
    skeleton = Skeleton(names=base.names, parents=base.parents, rest_local=compose_trs(t, q, scale))
    clip = Animation(name="take", fps=24.0, times=np.arange(frames) / 24.0,
                     rotations=random_quats(rng, (frames, joints)),
                     translations=np.broadcast_to(t, (frames, joints, 3)).copy(),
                     scales=np.broadcast_to(scale, (frames, joints, 3)).copy())
    points = rng.uniform(-1, 1, (30, 3))
    faces = np.array([[i, (i + 1) % 30, (i + 2) % 30] for i in range(0, 30, 3)])
    asset = Asset(skeleton=skeleton, meshes=(Mesh(name="body", points=points, faces=faces),),
                  skins=(random_skin(rng, 30, joints, 4),), animations=(clip,))
    out = tmp_path / "cm.usdc"
    io.write(asset, out)
    assert validation_errors(out) == []
    expected = _our_world(asset)
    assert np.abs(_world_baked(out, [float(c) for c in range(frames)]) - expected).max() < 1e-5
    assert np.abs(_our_world(io.read(out)) - expected).max() < 1e-5


def test_writing_glb_with_fewer_slots_than_influences_warns(tmp_path):
    """The default 4 glTF influences drop weights of a 6-influence rig (0.012 m on Blender's): a warning
    that names the option keeping them, not an info line nobody sees."""
    import logging

    records: list[logging.LogRecord] = []
    handler = logging.Handler(logging.WARNING)
    handler.emit = records.append   # type: ignore[method-assign]
    logger = logging.getLogger("toolkit")   # the CLI may have turned its propagation off, or raised its level
    level = logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.WARNING)
    try:
        io.write(_six_influence_asset(), tmp_path / "four.glb")
        assert any("more than 4 influences" in r.getMessage() and "--max-influences 8" in r.getMessage()
                   for r in records)
        records.clear()
        io.write(_six_influence_asset(), tmp_path / "eight.glb", max_influences=8)
        assert not [r for r in records if "influences" in r.getMessage()]
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)


def _quad_mesh() -> Mesh:
    points = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    uvs = points[:, :2].copy()
    return Mesh(name="Body", points=points, faces=np.array([[0, 1, 2], [0, 2, 3]]), uvs=uvs)


def test_usd_subdivision_scheme_and_extra_primvars_are_reported_when_dropped(tmp_path, caplog):
    """Blender's USD export of a Subdivision Surface modifier (export_subdivision='BEST_MATCH') authors the
    cage with subdivisionScheme catmullClark, and its color attributes and second UV map as primvars; the
    toolkit keeps none of these, and used to drop them silently."""
    from pxr import Sdf, Usd, UsdGeom

    path = tmp_path / "cage.usda"
    io.write(Asset(meshes=[_quad_mesh()]), path)
    caplog.clear()
    io.read(path)
    assert not [r for r in caplog.records if r.levelname == "WARNING"]   # the toolkit's own file: nothing dropped
    stage = Usd.Stage.Open(str(path))
    prims = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    mesh = UsdGeom.Mesh(prims[0])
    mesh.GetSubdivisionSchemeAttr().Set(UsdGeom.Tokens.catmullClark)
    api = UsdGeom.PrimvarsAPI(mesh)
    api.CreatePrimvar("Col", Sdf.ValueTypeNames.Color4fArray, UsdGeom.Tokens.vertex).Set([(1, 0, 0, 1)] * 4)
    api.CreatePrimvar("Second", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex).Set([(0, 0)] * 4)
    stage.Save()
    caplog.clear()
    asset = io.read(path)
    text = " ".join(r.getMessage() for r in caplog.records if r.levelname == "WARNING")
    assert "subdivisionScheme 'catmullClark'" in text and "primvars Col, Second are not kept" in text
    assert np.allclose(asset.meshes[0].uvs, _quad_mesh().uvs)   # st is still the UV set read
    out = tmp_path / "out.usda"
    io.write(asset, out)
    out_stage = Usd.Stage.Open(str(out))
    written = [p for p in out_stage.Traverse() if p.IsA(UsdGeom.Mesh)][0]
    assert UsdGeom.Mesh(written).GetSubdivisionSchemeAttr().Get() == UsdGeom.Tokens.none


def test_gltf_second_uv_set_and_vertex_colors_are_reported_when_dropped(tmp_path, caplog):
    """Blender's glTF export with vertex colors and two UV maps writes COLOR_0 and TEXCOORD_1, which the
    toolkit does not keep; the reader says so (it used to drop them silently)."""
    import pygltflib

    path = tmp_path / "quad.glb"
    io.write(Asset(meshes=[_quad_mesh()]), path)
    caplog.clear()
    io.read(path)
    assert not [r for r in caplog.records if r.levelname == "WARNING"]
    doc = pygltflib.GLTF2.load(str(path))
    attrs = doc.meshes[0].primitives[0].attributes
    attrs.TEXCOORD_1 = attrs.TEXCOORD_0
    attrs.COLOR_0 = attrs.POSITION   # a float VEC3 accessor: a valid COLOR_0
    doc.save(str(path))
    caplog.clear()
    asset = io.read(path)
    text = " ".join(r.getMessage() for r in caplog.records if r.levelname == "WARNING")
    assert "COLOR_0, TEXCOORD_1 not kept" in text
    assert any("COLOR_0, TEXCOORD_1 not kept" in line for line in asset.metadata["report"])
