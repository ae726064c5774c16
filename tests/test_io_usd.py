import numpy as np
import pytest

from assets_compare import assert_same_asset
from toolkit import io
from toolkit.errors import ReadError, ToolkitError
from toolkit.io import usd
from toolkit.ops.lbs import skin_asset
from usd_reference import baked_points, skeleton_topology_ok, validation_errors


@pytest.mark.parametrize("ext", [".usda", ".usdc", ".usd", ".usdz"])
def test_written_stages_pass_openusd_validators(figure, tmp_path, ext):
    path = tmp_path / ("fig" + ext)
    io.write(figure, path)
    assert validation_errors(path) == []
    assert skeleton_topology_ok(path) == (True, "")


def test_stage_layout_and_metadata(figure, tmp_path):
    from pxr import Usd, UsdGeom, UsdSkel

    path = tmp_path / "fig.usda"
    io.write(figure, path)
    stage = Usd.Stage.Open(str(path))
    root = stage.GetDefaultPrim()
    assert root.IsA(UsdSkel.Root)
    assert UsdGeom.GetStageUpAxis(stage) == "Y" and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == stage.GetFramesPerSecond() == 25.0
    assert stage.GetStartTimeCode() == 0 and stage.GetEndTimeCode() == 25
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(root.GetPath().AppendChild("Skel")))
    joints = list(skel.GetJointsAttr().Get())
    assert joints[:3] == ["BODY", "BODY/hip", "BODY/hip/abdomen"] and len(joints) == 56
    anim_target = UsdSkel.BindingAPI(skel.GetPrim()).GetAnimationSourceRel().GetTargets()[0]
    anim = UsdSkel.Animation(stage.GetPrimAtPath(anim_target))
    samples = [a.GetTimeSamples() for a in (anim.GetTranslationsAttr(), anim.GetRotationsAttr(),
                                            anim.GetScalesAttr())]
    assert samples[0] == samples[1] == samples[2] and len(samples[0]) == 26
    mesh = stage.GetPrimAtPath(root.GetPath().AppendChild("body"))
    binding = UsdSkel.BindingAPI(mesh)
    assert mesh.HasAPI(UsdSkel.BindingAPI)
    from toolkit.ops.weights import compact_influences
    assert binding.GetJointIndicesPrimvar().GetElementSize() == compact_influences(figure.skins[0]).influences
    assert binding.GetJointIndicesPrimvar().GetInterpolation() == "vertex"
    assert binding.GetGeomBindTransformAttr().HasAuthoredValue()
    assert UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st").HasAuthoredValue()


@pytest.mark.parametrize("ext", [".usda", ".usdc", ".usdz"])
def test_roundtrip_usd(figure, tmp_path, ext):
    path = tmp_path / ("rt" + ext)
    io.write(figure, path)
    back = io.read(path)
    assert_same_asset(figure, back)


def test_gltf_usd_gltf_roundtrip(figure, tmp_path):
    io.write(figure, tmp_path / "a.glb")
    io.write(io.read(tmp_path / "a.glb"), tmp_path / "b.usdc")
    io.write(io.read(tmp_path / "b.usdc"), tmp_path / "c.glb")
    assert_same_asset(figure, io.read(tmp_path / "c.glb"))


def test_usd_and_gltf_deform_identically(figure, tmp_path):
    """UsdSkel.BakeSkinning on our USD == our LBS on our glTF, at every frame."""
    io.write(figure, tmp_path / "fig.usdc")
    io.write(figure, tmp_path / "fig.glb")
    clip = figure.animations[0]
    from toolkit.io.usd import time_codes

    codes = time_codes(clip.times, clip.fps).tolist()
    usd_points = baked_points(tmp_path / "fig.usdc", codes)["body"]
    ours = skin_asset(io.read(tmp_path / "fig.glb"))[0]
    assert usd_points.shape == ours.shape
    assert np.max(np.abs(usd_points - ours)) < 1e-5


def test_pixar_lbs_golden_through_glb(shared_assets, tmp_path):
    """Pixar's lbs.usda -> .glb -> our LBS reproduces Pixar's baked points at every frame."""
    from pxr import Usd, UsdGeom

    source = shared_assets / "usd" / "testUsdSkelBakeSkinning__lbs.usda"
    io.write(io.read(source), tmp_path / "lbs.glb")
    asset = io.read(tmp_path / "lbs.glb")
    baseline = Usd.Stage.Open(str(shared_assets / "usd" / "testUsdSkelBakeSkinning_baseline__lbs.baked.usda"))
    original = io.read(source)
    clip = asset.animations[0]
    posed = skin_asset(asset)
    tcps = baseline.GetTimeCodesPerSecond()
    meters = UsdGeom.GetStageMetersPerUnit(baseline)  # unset: USD's fallback, centimeters
    checked = 0
    for mesh, points, src_mesh in zip(asset.meshes, posed, original.meshes):
        expected_attr = UsdGeom.Mesh(baseline.GetPrimAtPath(f"/Root/{mesh.name}")).GetPointsAttr()
        src = src_mesh.source_vertex if src_mesh.source_vertex is not None else np.arange(mesh.vertex_count)
        for f, t in enumerate(clip.times):
            expected = np.array(expected_attr.Get(round(float(t * tcps), 4))) * meters
            assert np.max(np.abs(points[f] - expected[src])) < 1e-5, (mesh.name, t)
            checked += 1
    assert checked == 3 * 30


@pytest.mark.parametrize("name", ["testUsdSkelBakeSkinning__lbs.usda", "doxygen__skinnedArm.usda"])
def test_pixar_files_convert_both_ways(shared_assets, tmp_path, name):
    from gltf_validator import assert_valid

    asset = io.read(shared_assets / "usd" / name)
    io.write(asset, tmp_path / "x.usda")
    io.write(asset, tmp_path / "x.glb")
    assert validation_errors(tmp_path / "x.usda") == []
    assert_valid(tmp_path / "x.glb")
    clip = asset.animations[0]
    from toolkit.io.usd import time_codes

    baked = baked_points(tmp_path / "x.usda", time_codes(clip.times, clip.fps).tolist())
    ours = skin_asset(io.read(tmp_path / "x.glb"))
    for mesh, points in zip(asset.meshes, ours):
        assert np.max(np.abs(baked[mesh.name] - points)) < 1e-5


def test_z_up_centimeter_stage_is_converted(figure, tmp_path):
    """A Z-up stage in centimeters deforms into the same meters/Y-up positions."""
    from pxr import Usd, UsdGeom

    path = tmp_path / "zup.usda"
    io.write(figure, path)
    stage = Usd.Stage.Open(str(path))
    # Re-express the stage: Y-up meters -> Z-up centimeters, by a root transform and metadata.
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 0.01)
    root = UsdGeom.Xformable(stage.GetDefaultPrim())
    from pxr import Gf
    to_zup_cm = Gf.Matrix4d(1, 0, 0, 0, 0, 0, 1, 0, 0, -1, 0, 0, 0, 0, 0, 1) * Gf.Matrix4d(100.0)
    to_zup_cm.SetRow(3, Gf.Vec4d(0, 0, 0, 1))
    root.AddTransformOp().Set(to_zup_cm)
    stage.GetRootLayer().Save()
    back = io.read(path)
    for a, b in zip(skin_asset(figure), skin_asset(back)):
        assert np.max(np.abs(a - b)) < 1e-5


def test_missing_and_broken_usd_files(tmp_path):
    with pytest.raises(ReadError, match="no such file"):
        io.read(tmp_path / "none.usda")
    bad = tmp_path / "bad.usda"
    bad.write_text("#usda 1.0\ndef Xform \"A\" {\n")
    with pytest.raises(ReadError, match="bad.usda: OpenUSD cannot open the file"):
        io.read(bad)


def test_time_codes_snap_to_whole_frames(figure, tmp_path):
    from pxr import Usd, UsdSkel
    from toolkit.io.usd import time_codes

    assert 4.4 * 25 != 110 and time_codes(np.array([4.4]), 25.0)[0] == 110.0
    assert time_codes(np.array([0.0417]), 24.0)[0] == 0.0417 * 24  # not near a whole frame: kept
    path = tmp_path / "codes.usda"
    io.write(figure, path)
    stage = Usd.Stage.Open(str(path))
    anim = next(p for p in stage.Traverse() if p.IsA(UsdSkel.Animation))
    codes = UsdSkel.Animation(anim).GetRotationsAttr().GetTimeSamples()
    assert codes == [float(c) for c in range(26)]


def test_blend_shapes_of_a_foreign_stage_are_read(figure, tmp_path):
    from pxr import Usd, UsdGeom, UsdSkel, Vt

    path = tmp_path / "shapes.usda"
    io.write(figure, path)
    stage = Usd.Stage.Open(str(path))
    mesh = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    shape = UsdSkel.BlendShape.Define(stage, mesh.GetPath().AppendChild("smile"))
    shape.CreateOffsetsAttr(Vt.Vec3fArray([(0.0, 0.01, 0.0)]))
    shape.CreatePointIndicesAttr(Vt.IntArray([0]))
    binding = UsdSkel.BindingAPI(mesh)
    binding.CreateBlendShapesAttr(["smile"])
    binding.CreateBlendShapeTargetsRel().AddTarget(shape.GetPath())
    stage.Save()
    shapes = io.read(path).meshes[0].blend_shapes
    assert [s.name for s in shapes] == ["smile"]
    np.testing.assert_allclose(shapes[0].offsets[:, 1], 0.01, atol=1e-7)  # point 0, wherever it was split


def test_every_skeleton_of_a_stage_is_read_or_one_is_picked(figure, tmp_path):
    from dataclasses import replace

    from pxr import Sdf, Usd

    from toolkit.cli import main
    from toolkit.creation import wave_motion

    path = tmp_path / "two.usda"
    io.write(figure, path)
    other = tmp_path / "other.usda"
    slower = wave_motion(seconds=2.0, name="other")  # the other character waves at half speed
    slower = replace(slower, times=slower.times[:26], rotations=slower.rotations[:26],
                     translations=slower.translations[:26], scales=slower.scales[:26],
                     blend_shape_weights=slower.blend_shape_weights[:26])
    io.write(replace(figure, animations=(slower,)), other)
    stage = Usd.Stage.Open(str(path))
    theirs = Usd.Stage.Open(str(other))
    root = stage.GetDefaultPrim().GetPath()
    Sdf.CopySpec(theirs.GetRootLayer(), theirs.GetDefaultPrim().GetPath(), stage.GetRootLayer(),
                 Sdf.Path("/Second"))
    stage.Save()
    assert usd.figures(path) == [f"{root}/Skel", "/Second/Skel"]
    asset = io.read(path)  # every figure, one root hierarchy each
    assert asset.skeleton.joint_count == 2 * figure.skeleton.joint_count
    assert len(asset.skeleton.roots()) == 2 and len(asset.meshes) == 2 * len(figure.meshes)
    assert any("2 figures (skeletons) read into one asset" in r for r in asset.metadata["report"])
    ours = skin_asset(asset, 0)
    clip = asset.animations[0]
    baked = baked_points(path, [float(c) for c in usd.time_codes(clip.times, clip.fps)])
    np.testing.assert_allclose(np.concatenate(list(baked.values()), axis=1), np.concatenate(ours, axis=1),
                               atol=1e-5)  # UsdSkel poses both characters as we do
    again = tmp_path / "again.usda"
    io.write(asset, again)
    assert io.read(again).skeleton.joint_count == 2 * figure.skeleton.joint_count
    one = io.read(path, figure=0)
    assert one.skeleton.joint_count == figure.skeleton.joint_count
    assert any("1 other skeletons are not read" in r and "/Second/Skel" in r for r in one.metadata["report"])
    second = io.read(path, figure="/Second/Skel")
    assert second.animations[0].name == "other" and second.animations[0].frame_count == 26
    assert io.read(path, figure=1).animations[0].name == "other"
    with pytest.raises(ToolkitError, match="/Second/Skel"):
        io.read(path, figure="nobody")
    assert main(["convert", str(path), "--figure", "1", "-o", str(tmp_path / "second.glb")]) == 0
    assert io.read(tmp_path / "second.glb").animations[0].name == "other"


def test_non_finite_normals_become_up_without_numpy_warnings(figure, tmp_path):
    import warnings

    from pxr import Gf, Usd, UsdGeom

    path = tmp_path / "normals.usda"
    io.write(figure, path)
    stage = Usd.Stage.Open(str(path))
    mesh = UsdGeom.Mesh(next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)))
    normals = list(mesh.GetNormalsAttr().Get())
    normals[0], normals[1] = Gf.Vec3f(float("nan"), 0, 0), Gf.Vec3f(float("inf"), float("inf"), 0)
    mesh.GetNormalsAttr().Set(normals)
    stage.Save()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        asset = io.read(path)
    read = asset.meshes[0].normals
    assert np.all(np.isfinite(read))
    assert np.allclose(np.linalg.norm(read, axis=1), 1.0)


def _posed_stage(figure, tmp_path, *, drop_rest: bool = False):
    """The figure written as USD, then its animation replaced by default values only (a static pose)."""
    from pxr import Gf, Usd, UsdSkel, Vt

    path = tmp_path / "static.usda"
    io.write(figure, path)
    stage = Usd.Stage.Open(str(path))
    anim_prim = next(p for p in stage.Traverse() if p.IsA(UsdSkel.Animation))
    anim = UsdSkel.Animation(anim_prim)
    skel = UsdSkel.Skeleton(next(p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)))
    rest = skel.GetRestTransformsAttr().Get()
    joints = list(skel.GetJointsAttr().Get())
    translations = [Gf.Vec3f(m.ExtractTranslation()) for m in rest]
    rotations = [Gf.Quatf(m.ExtractRotationQuat()) for m in rest]
    elbow = next(i for i, j in enumerate(joints) if j.endswith("/lForeArm"))
    rotations[elbow] = Gf.Quatf(Gf.Rotation(Gf.Vec3d(0, 0, 1), 80).GetQuat()) * rotations[elbow]
    anim_prim.RemoveProperty("translations")
    anim_prim.RemoveProperty("rotations")
    anim_prim.RemoveProperty("scales")
    anim.CreateJointsAttr(Vt.TokenArray(joints))
    anim.CreateTranslationsAttr(Vt.Vec3fArray(translations))
    anim.CreateRotationsAttr(Vt.QuatfArray(rotations))
    anim.CreateScalesAttr(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * len(joints)))
    if drop_rest:
        skel.GetPrim().RemoveProperty("restTransforms")
    stage.Save()
    return path


def _usd_default_points(path) -> np.ndarray:
    """Skinned points of the first mesh at the default time, computed by UsdSkel's skinning queries."""
    from pxr import Usd, UsdGeom, UsdSkel

    stage = Usd.Stage.Open(str(path))
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(next(p for p in stage.Traverse() if p.IsA(UsdSkel.Root)))
    cache.Populate(root, Usd.PrimDefaultPredicate)
    binding = cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)[0]
    skel_query = cache.GetSkelQuery(binding.GetSkeleton())
    target = binding.GetSkinningTargets()[0]
    xforms = skel_query.ComputeSkinningTransforms(Usd.TimeCode.Default())
    points = UsdGeom.Mesh(target.GetPrim()).GetPointsAttr().Get()
    assert target.ComputeSkinnedPoints(xforms, points, Usd.TimeCode.Default())
    return np.array(points, dtype=np.float64), target.GetPrim().GetPath()


@pytest.mark.parametrize("drop_rest", [False, True])
def test_static_pose_animation_is_kept_as_one_frame_clip(figure, tmp_path, drop_rest):
    """A SkelAnimation with default values only (as Maya writes a posed skeleton) is not dropped."""
    path = _posed_stage(figure, tmp_path, drop_rest=drop_rest)
    asset = io.read(path)
    assert len(asset.animations) == 1 and asset.animations[0].times.tolist() == [0.0]
    assert any("default values only" in r for r in asset.metadata["report"])
    expected, mesh_path = _usd_default_points(path)
    ours = skin_asset(asset, 0)[0][0]
    mesh = asset.meshes[0]
    size = float(np.ptp(mesh.points, axis=0).max())
    source = mesh.source_vertex if mesh.source_vertex is not None else np.arange(len(mesh.points))
    assert np.abs(ours - expected[source]).max() < 1e-5 * size
    assert np.abs(ours - mesh.points).max() > 0.05 * size  # the pose really bends the arm
    # and it survives glTF: the .glb deforms the same
    glb = tmp_path / "static.glb"
    io.write(asset, glb)
    again = io.read(glb)
    np.testing.assert_allclose(skin_asset(again, 0)[0][0], ours, atol=1e-5 * size)


def test_dual_quaternion_skinning_deforms_as_usdskel_bakes_it(figure, tmp_path):
    """A stage that asks for dualQuaternion: read as such, skinned by our DQS like BakeSkinning, written back."""
    from pxr import Usd, UsdGeom, UsdSkel

    from toolkit.io.usd import time_codes

    path = tmp_path / "dq.usda"
    io.write(figure, path)
    stage = Usd.Stage.Open(str(path))
    mesh = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    UsdSkel.BindingAPI(mesh).CreateSkinningMethodAttr("dualQuaternion")
    stage.Save()
    asset = io.read(path)
    assert asset.skins[0].method == "dual_quaternion"
    clip = asset.animations[0]
    codes = [float(c) for c in time_codes(clip.times, clip.fps)]
    theirs = next(iter(baked_points(path, codes).values()))
    ours = skin_asset(asset, 0)[0]
    mesh = asset.meshes[0]
    source = mesh.source_vertex if mesh.source_vertex is not None else np.arange(mesh.vertex_count)
    assert np.abs(ours - theirs[:, source]).max() < 1e-5
    lbs = skin_asset(figure, 0)[0]
    assert np.abs(lbs - ours).max() > 1e-4  # the methods really differ on this motion
    again = tmp_path / "dq-again.usdc"
    io.write(asset, again)
    assert io.read(again).skins[0].method == "dual_quaternion"
    np.testing.assert_allclose(next(iter(baked_points(again, codes).values())), theirs, atol=1e-5)


def test_every_clip_survives_usd_and_gltf_round_trips(figure, tmp_path):
    from dataclasses import replace

    from toolkit.creation import wave_motion

    second = wave_motion(seconds=0.5, name="short")
    asset = replace(figure, animations=(figure.animations[0], second))
    usd_path, glb_path, usd_again = tmp_path / "clips.usda", tmp_path / "clips.glb", tmp_path / "again.usdc"
    io.write(asset, usd_path)
    back = io.read(usd_path)
    assert [c.name for c in back.animations] == [c.name for c in asset.animations]
    io.write(back, glb_path)
    io.write(io.read(glb_path), usd_again)
    final = io.read(usd_again)
    assert [c.name for c in final.animations] == [c.name for c in asset.animations]
    for ours, theirs in zip(final.animations, asset.animations):
        np.testing.assert_allclose(ours.times, theirs.times, atol=1e-6)
        np.testing.assert_allclose(np.abs(np.sum(ours.rotations * theirs.rotations, axis=-1)), 1.0, atol=1e-6)
        np.testing.assert_allclose(ours.translations, theirs.translations, atol=1e-6)


@pytest.mark.parametrize("where", ["/Placeholder", "/AAA_First"])
def test_a_skeleton_without_joints_is_skipped_not_fatal(figure, tmp_path, where):
    """A stage holding, besides the figure, a Skeleton prim with no joints (as OpenUSD's own
    jointInfluences.usda and populate.usda test files do) used to be refused whole ("a skeleton needs at
    least one joint") when that empty skeleton came first. It is skipped, with a note, and the figure read."""
    from pxr import Usd, UsdSkel

    path = tmp_path / "figure.usda"
    io.write(figure, path)
    stage = Usd.Stage.Open(str(path))
    UsdSkel.Skeleton.Define(stage, where)
    stage.GetRootLayer().Save()
    asset = io.read(path)
    assert asset.skeleton.joint_count == figure.skeleton.joint_count
    assert any("have no joints and are not read" in r and where in r for r in asset.metadata["report"])
    io.write(figure, tmp_path / "plain.usda")
    np.testing.assert_allclose(np.concatenate(skin_asset(asset), axis=1),
                               np.concatenate(skin_asset(io.read(tmp_path / "plain.usda")), axis=1))


def test_a_stage_whose_only_skeleton_is_empty_reads_as_no_rig(tmp_path):
    from pxr import Usd, UsdSkel

    path = tmp_path / "empty.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdSkel.Root.Define(stage, "/Root")
    UsdSkel.Skeleton.Define(stage, "/Root/Skel")
    stage.GetRootLayer().Save()
    asset = io.read(path)
    assert asset.skeleton is None and not asset.meshes


def test_a_held_joint_with_a_scale_half_precision_cannot_hold_keeps_its_rest_exactly(tmp_path):
    """A joint below the root that holds a scale such as 0.3 through the clip (a nested rig scaled under a
    head joint; a prop joint) was written into every SkelAnimation sample, whose scales are half precision:
    0.3 became 0.2998, and UsdSkel deformed 6e-4 relative off our LBS (2 cm on a nested Fox). Such a joint is
    left out of the SkelAnimation now, so UsdSkel takes its double-precision restTransform."""
    from toolkit.model import Animation, Asset, Mesh, Skeleton, Skin
    from toolkit.transforms import compose_trs

    rest_t = np.array([[0, 0, 0], [0, 1, 0], [0, 1, 0]], float)
    rest_r = np.array([[0, 0, 0, 1]] * 3, float)
    rest_s = np.array([[1, 1, 1], [0.3, 0.3, 0.3], [1, 1, 1]], float)
    rest = compose_trs(rest_t, rest_r, rest_s)
    world = rest.copy()
    for j in (1, 2):
        world[j] = world[j - 1] @ rest[j]
    skeleton = Skeleton(names=("root", "nest", "arm"), parents=np.array([-1, 0, 1]), rest_local=rest,
                        bind_world=world)
    points = np.array([[1.0, 1.5, 0.0], [2.0, 1.4, 0.5], [0.5, 1.2, -1.0]])
    mesh = Mesh(name="cube", points=points, faces=np.array([[0, 1, 2]]))
    skin = Skin(joint_indices=np.array([[2], [2], [1]]), weights=np.ones((3, 1)))
    frames = 3
    angle = np.linspace(0, np.pi / 2, frames)
    rotations = np.broadcast_to(rest_r, (frames, 3, 4)).copy()
    rotations[:, 2] = np.stack([np.zeros(frames), np.zeros(frames), np.sin(angle / 2), np.cos(angle / 2)], axis=1)
    clip = Animation(name="turn", fps=24.0, times=np.arange(frames) / 24.0, rotations=rotations,
                     translations=np.broadcast_to(rest_t, (frames, 3, 3)).copy(),
                     scales=np.broadcast_to(rest_s, (frames, 3, 3)).copy())
    asset = Asset(skeleton=skeleton, meshes=(mesh,), skins=(skin,), animations=(clip,))
    path = tmp_path / "nested.usda"
    io.write(asset, path)
    assert validation_errors(path) == []
    baked = next(iter(baked_points(path, [float(c) for c in usd.time_codes(clip.times, clip.fps)]).values()))
    ours = skin_asset(asset)[0]
    assert np.abs(baked - ours).max() < 1e-6
    back = io.read(path)
    np.testing.assert_allclose(skin_asset(back)[0], ours, atol=1e-6)


def test_two_assets_written_into_one_folder_keep_their_own_textures(figure, tmp_path):
    """Textures of a .usda/.usdc go to textures/<name> beside it; a second asset whose material has the same
    name (a batch of characters each with a material "skin") wrote its image over the first one's, so the
    first file silently showed the second's texture. The second now takes another file name; writing the
    first again keeps its own file."""
    import cv2
    from dataclasses import replace

    from toolkit.model import Asset, Material

    paths = []
    for k, color in enumerate([(60, 120, 200), (10, 200, 30)]):
        image = tmp_path / f"src{k}" / "skin.png"
        image.parent.mkdir()
        assert cv2.imwrite(str(image), np.full((8, 8, 3), color, np.uint8))
        mesh = replace(figure.meshes[0], materials=(Material(name="skin", base_color_texture=str(image)),))
        out = tmp_path / f"character{k}.usda"
        io.write(Asset(skeleton=figure.skeleton, meshes=(mesh,), skins=figure.skins), out)
        paths.append((out, image.read_bytes()))
    io.write(io.read(paths[0][0]), tmp_path / "again.usda")   # the same texture again: reused, not renamed
    assert sorted(p.name for p in (tmp_path / "textures").iterdir()) == ["skin.png", "skin_.png"]
    for out, png in paths + [(tmp_path / "again.usda", paths[0][1])]:
        assert io.read(out).meshes[0].materials[0].image_bytes(tmp_path)[0] == png, out.name
        assert validation_errors(out) == []
