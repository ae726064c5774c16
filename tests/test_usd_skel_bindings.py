"""UsdSkel bindings seen in OpenUSD's own test files: meshes bound for their blend shapes only, skeletons
without joints that drive blend shapes, blend shapes without ``offsets``. Each stage is a small layer
written here; the deformation is checked against ``UsdSkel.BakeSkinning`` at every time code."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from toolkit import io
from toolkit.cli import main
from toolkit.io.usd import time_codes
from toolkit.ops.lbs import skin_asset
from usd_reference import baked_points

#: A triangle 2 m up (its own transform) with a blend shape lifting its third point by 1 m along z.
FACE = '''
    def Mesh "Face" (prepend apiSchemas = ["SkelBindingAPI"])
    {
        double3 xformOp:translate = (0, 2, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
        uniform token[] skel:blendShapes = ["up"]
        rel skel:blendShapeTargets = [<up>]
        def BlendShape "up"
        {
            uniform vector3f[] offsets = [(0, 0, 1)]
            uniform int[] pointIndices = [2]
        }
    }
'''

#: A two-joint skeleton bending its second joint, and a triangle skinned to it.
BODY = '''
    def Mesh "Body" (prepend apiSchemas = ["SkelBindingAPI"])
    {
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0)]
        int[] primvars:skel:jointIndices = [0, 0, 1] (interpolation = "vertex")
        float[] primvars:skel:jointWeights = [1, 1, 1] (interpolation = "vertex")
        matrix4d primvars:skel:geomBindTransform = ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1))
    }
'''
JOINTS = '''
        uniform token[] joints = ["a", "a/b"]
        uniform matrix4d[] bindTransforms = [((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1)),
                                             ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (1, 0, 0, 1))]
        uniform matrix4d[] restTransforms = [((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1)),
                                             ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (1, 0, 0, 1))]
'''
JOINT_MOTION = '''
            uniform token[] joints = ["a", "a/b"]
            float3[] translations = [(0, 0, 0), (1, 0, 0)]
            half3[] scales = [(1, 1, 1), (1, 1, 1)]
            quatf[] rotations.timeSamples = {1: [(1, 0, 0, 0), (1, 0, 0, 0)],
                                             3: [(0.7071068, 0, 0, 0.7071068), (1, 0, 0, 0)]}
'''


def _stage(tmp_path: Path, meshes: str, joints: str = "", motion: str = "") -> Path:
    path = tmp_path / "stage.usda"
    path.write_text(f'''#usda 1.0
(
    startTimeCode = 1
    endTimeCode = 3
    metersPerUnit = 1
    upAxis = "Y"
)
def SkelRoot "Root" (prepend apiSchemas = ["SkelBindingAPI"])
{{
    rel skel:skeleton = <Skel>
{meshes}
    def Skeleton "Skel" (prepend apiSchemas = ["SkelBindingAPI"])
    {{
{joints}
        rel skel:animationSource = <Anim>
        def SkelAnimation "Anim"
        {{
            uniform token[] blendShapes = ["up"]
            float[] blendShapeWeights.timeSamples = {{1: [0], 2: [0.5], 3: [1]}}
{motion}
        }}
    }}
}}
''')
    return path


def _world_baked(path: Path, codes: list[float]) -> dict[str, np.ndarray]:
    """BakeSkinning's points of each mesh moved by the mesh's own transform: (F, P, 3), world space."""
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(path))
    out = {}
    for name, points in baked_points(path, codes).items():
        prim = next(p for p in stage.Traverse() if p.GetName() == name)
        world = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode.EarliestTime()))
        out[name] = points @ world[:3, :3] + world[3, :3]
    return out


def _assert_deforms_as_usdskel(path: Path) -> None:
    asset = io.read(path)
    clip = asset.animations[0]
    codes = [float(c) for c in time_codes(clip.times, clip.fps)]
    assert codes == [1.0, 2.0, 3.0]
    theirs = _world_baked(path, codes)
    ours = skin_asset(asset, 0)
    assert [m.name for m in asset.meshes] == list(theirs)
    for mesh, points in zip(asset.meshes, ours):
        np.testing.assert_allclose(points, theirs[mesh.name], atol=1e-6, err_msg=mesh.name)
    face = ours[[m.name for m in asset.meshes].index("Face")]
    np.testing.assert_allclose(face[:, 2], [[0, 3, 0], [0, 3, 0.5], [0, 3, 1]], atol=1e-6)  # the shape moves it


def test_mesh_bound_for_blend_shapes_only_keeps_its_place(tmp_path):
    """A mesh with skel:blendShapes and no jointIndices beside a skinned one: UsdSkel applies its blend
    shapes and leaves it at its own transform. It was refused with OpenUSD's 'Failed verification'."""
    path = _stage(tmp_path, FACE + BODY, JOINTS, JOINT_MOTION)
    _assert_deforms_as_usdskel(path)
    asset = io.read(path)
    assert any("/Root/Face: bound for its blend shapes only" in r for r in asset.metadata["report"])
    assert any(r.startswith("points bound to no joint (vertices without weights, meshes bound for their blend")
               for r in asset.metadata["report"])  # the note on the static joint names this case too
    again = tmp_path / "again.usdc"
    io.write(asset, again)
    clip = asset.animations[0]
    codes = [float(c) for c in time_codes(clip.times, clip.fps)]
    ours = baked_points(again, codes)  # our stage (its meshes at identity) deforms as the original
    for name, points in _world_baked(path, codes).items():
        mesh = next(m for m in asset.meshes if m.name == name)
        source = mesh.source_vertex if mesh.source_vertex is not None else np.arange(mesh.vertex_count)
        np.testing.assert_allclose(ours[name], points[:, source], atol=1e-5)


def test_skeleton_without_joints_drives_blend_shapes(tmp_path, capsys):
    """A Skeleton with no joints whose animation has blend-shape weights only (OpenUSD's blendshapes.usda
    and blendshapesWithNormals.usda): read with one static joint, the clip kept. The skeleton was skipped
    as a placeholder and its mesh dropped with it (an empty output)."""
    path = _stage(tmp_path, FACE)
    _assert_deforms_as_usdskel(path)
    asset = io.read(path)
    assert asset.skeleton.joint_count == 1 and asset.animations[0].blend_shape_names == ("up",)
    npz = tmp_path / "pts.npz"
    assert main(["bake-points", str(path), "-o", str(npz)]) == 0
    np.testing.assert_allclose(np.load(npz)["Face"], _world_baked(path, [1.0, 2.0, 3.0])["Face"], atol=1e-6)


def test_placeholder_skeleton_leaves_its_meshes_static(tmp_path):
    """A Skeleton without joints and without blend shapes (a placeholder) is not read, but the meshes it
    binds are: UsdSkel leaves them as they are. They were dropped with it."""
    path = tmp_path / "placeholder.usda"
    path.write_text('''#usda 1.0
(
    metersPerUnit = 1
    upAxis = "Y"
)
def SkelRoot "Root" (prepend apiSchemas = ["SkelBindingAPI"])
{
    rel skel:skeleton = <Skel>
    def Mesh "Box" (prepend apiSchemas = ["SkelBindingAPI"])
    {
        double3 xformOp:translate = (0, 2, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    }
    def Skeleton "Skel" {}
}
''')
    asset = io.read(path)
    assert [m.name for m in asset.meshes] == ["Box"] and asset.skins == (None,)
    np.testing.assert_allclose(asset.meshes[0].points, [[0, 2, 0], [1, 2, 0], [0, 3, 0]])


def test_blend_shape_without_offsets_keeps_its_normal_offsets(tmp_path):
    """A BlendShape with pointIndices and normalOffsets but no offsets (blendshapesWithNormals.usda): UsdSkel
    reads its points as not moving. It was skipped, its normal offsets and inbetweens lost."""
    path = _stage(tmp_path, FACE.replace("uniform vector3f[] offsets = [(0, 0, 1)]",
                                         "uniform vector3f[] normalOffsets = [(1, 0, 0)]"))
    asset = io.read(path)
    (shape,) = asset.meshes[0].blend_shapes
    np.testing.assert_array_equal(shape.offsets, np.zeros((1, 3)))
    np.testing.assert_allclose(shape.normal_offsets, [[1, 0, 0]])
    assert not any("skipped" in r for r in asset.metadata["report"])
    clip = asset.animations[0]
    theirs = _world_baked(path, [float(c) for c in time_codes(clip.times, clip.fps)])["Face"]
    np.testing.assert_allclose(skin_asset(asset, 0)[0], theirs, atol=1e-6)


def test_info_on_figures_that_share_joint_names(tmp_path, capsys):
    """Two SkelRoots with the same one-joint skeleton (usdSkelImaging's model.usda has eleven): the joint
    mapping shows the file's names where they are unique. ``toolkit info`` failed with 'duplicate joint
    name' (``convert`` worked), and so would a --motion taken from such a file."""
    from toolkit.ops.mapping import with_source_names

    figure = '''
def SkelRoot "{name}" (prepend apiSchemas = ["SkelBindingAPI"])
{{
    rel skel:skeleton = <Skel>
    def Mesh "Box" (prepend apiSchemas = ["SkelBindingAPI"])
    {{
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
        int[] primvars:skel:jointIndices = [0] (interpolation = "constant")
        float[] primvars:skel:jointWeights = [1] (interpolation = "constant")
    }}
    def Skeleton "Skel"
    {{
        uniform token[] joints = ["Root", "Root/Tip"]
        uniform matrix4d[] bindTransforms = [((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1)),
                                             ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 1, 0, 1))]
        uniform matrix4d[] restTransforms = [((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1)),
                                             ((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 1, 0, 1))]
    }}
}}
'''
    path = tmp_path / "two.usda"
    path.write_text("#usda 1.0\n(\n    metersPerUnit = 1\n    upAxis = \"Y\"\n)\n"
                    + figure.format(name="A") + figure.format(name="B"))
    asset = io.read(path)
    assert list(asset.skeleton.source_names) == ["Root", "Tip", "Root", "Tip"]
    assert with_source_names(asset.skeleton).names == asset.skeleton.names  # each file name is repeated
    assert main(["info", str(path)]) == 0
    assert "joints: 4" in capsys.readouterr().out


def test_a_syntax_error_is_reported_with_its_line_and_column(tmp_path, capsys):
    """OpenUSD's parse error holds 'file:line:column: ...'; the message used the last line of the
    exception's text instead, which for a parse error is a lone quote: "cannot open the file: '"."""
    bad = tmp_path / "bad.usda"
    bad.write_text('#usda 1.0\ndef Mesh "M"\n{\n'
                   '    int[] jointIndices = [0] (interpolation = "vertex" elementSize = 1)\n}\n')
    assert main(["info", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "OpenUSD cannot open the file: " in err and "bad.usda:4:" in err and "jointIndices" in err


def test_time_sampled_geometry_is_read_in_one_pose_and_said_so(tmp_path, caplog):
    """OpenUSD's blendshapes.usda keeps a 'GroundTruth' mesh whose points and topology are time samples
    only, and UsdSkel.BakeSkinning leaves point caches: such a mesh was dropped (no default value) or, with
    one, read still without a word. It is read at its earliest sample (or default), with a warning; a skinned
    mesh whose points are time samples only no longer fails with a TypeError."""
    path = tmp_path / "cache.usda"
    path.write_text('''#usda 1.0
(
    metersPerUnit = 1
    upAxis = "Y"
)
def Mesh "Cache"
{
    int[] faceVertexCounts.timeSamples = {1: [3]}
    int[] faceVertexIndices.timeSamples = {1: [0, 1, 2]}
    point3f[] points.timeSamples = {1: [(0, 0, 0), (1, 0, 0), (0, 1, 0)], 2: [(0, 0, 0), (1, 0, 0), (0, 2, 0)]}
}
''')
    with caplog.at_level("WARNING", logger="toolkit"):
        asset = io.read(path)
    assert [m.name for m in asset.meshes] == ["Cache"]
    np.testing.assert_allclose(asset.meshes[0].points, [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
    assert "'Cache' has time-sampled points (2 samples, a point cache)" in caplog.text
    skinned = _stage(tmp_path, BODY.replace("point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0)]",
                                            "point3f[] points.timeSamples = {1: [(0, 0, 0), (1, 0, 0), (1, 1, 0)]}"),
                     JOINTS, JOINT_MOTION)
    asset = io.read(skinned)
    np.testing.assert_allclose(asset.meshes[0].points, [[0, 0, 0], [1, 0, 0], [1, 1, 0]])
    np.testing.assert_allclose(skin_asset(asset, 0)[0][-1], [[0, 0, 0], [0, 1, 0], [-1, 1, 0]], atol=1e-6)


def test_inbetweens_below_zero_and_above_one_deform_as_usdskel(tmp_path):
    """OpenUSD's blendshapes.usda puts inbetweens at weight -0.499 and 1.5 and drives weights from -1 to 2.
    The knots were taken as (0, inbetweens..., 1) unsorted: at weight 0 the mesh moved, and below the
    lowest or above the highest knot it extrapolated the wrong segment (4 m off BakeSkinning here)."""
    path = tmp_path / "inbetweens.usda"
    path.write_text('''#usda 1.0
(
    startTimeCode = 1
    endTimeCode = 6
    metersPerUnit = 1
    upAxis = "Y"
)
def SkelRoot "Root" (prepend apiSchemas = ["SkelBindingAPI"])
{
    rel skel:skeleton = <Skel>
    def Mesh "Face" (prepend apiSchemas = ["SkelBindingAPI"])
    {
        int[] faceVertexCounts = [3, 3]
        int[] faceVertexIndices = [0, 1, 2, 1, 3, 2]
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (1, 1, 0)]
        uniform token[] skel:blendShapes = ["a"]
        rel skel:blendShapeTargets = [<a>]
        def BlendShape "a"
        {
            uniform vector3f[] offsets = [(0, 0, 1), (0, 0, 2)]
            uniform int[] pointIndices = [2, 3]
            uniform point3f[] inbetweens:neg = [(1, 0, 0), (0, 1, 0)] (weight = -0.5)
            uniform point3f[] inbetweens:big = [(0, 0, 3), (1, 1, 1)] (weight = 1.5)
            uniform point3f[] inbetweens:mid = [(0.5, 0, 0), (0, 0.25, 0)] (weight = 0.4)
        }
    }
    def Skeleton "Skel" (prepend apiSchemas = ["SkelBindingAPI"])
    {
        rel skel:animationSource = <Anim>
        def SkelAnimation "Anim"
        {
            uniform token[] blendShapes = ["a"]
            float[] blendShapeWeights.timeSamples = {1: [0], 2: [-1], 3: [-0.25], 4: [0.7], 5: [1.2], 6: [2.5]}
        }
    }
}
''')
    asset = io.read(path)
    theirs = _world_baked(path, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0])["Face"]
    ours = skin_asset(asset, 0)[0]
    np.testing.assert_allclose(ours, theirs, atol=1e-6)
    np.testing.assert_allclose(ours[0], asset.meshes[0].points)  # weight 0: the rest
    np.testing.assert_allclose(ours[5, 2], [0, 1, 7], atol=1e-6)  # 2.5: the segment 1..1.5 extended
    # glTF has no inbetweens: each is a morph target of its own, weighted by its knot's share; the .glb
    # deforms as BakeSkinning at every sample (it kept the full shape alone, 4 m off, with a warning).
    from gltf_validator import assert_valid

    glb = tmp_path / "inbetweens.glb"
    io.write(asset, glb)
    assert_valid(glb)
    back = io.read(glb)
    assert [b.name for b in back.meshes[0].blend_shapes] == ["a@-0.5", "a@0.4", "a@1.5", "a"]
    np.testing.assert_allclose(skin_asset(back, 0)[0], theirs, atol=1e-5)


def test_bake_points_npz_keeps_every_mesh_of_figures_that_share_names(tmp_path):
    """Two instances of one character (instanceable references, as UsdSkel's instancing docs set them up):
    the merged asset has two 'Body' meshes. The .npz kept only the last one under 'Body'; now the second
    is 'Body_', as the USD writer names its prim, and both move as UsdSkel moves the uninstanced stage."""
    character = '''
class SkelRoot "Proto" (prepend apiSchemas = ["SkelBindingAPI"])
{
    rel skel:skeleton = <Skel>
''' + BODY + '''
    def Skeleton "Skel" (prepend apiSchemas = ["SkelBindingAPI"])
    {
''' + JOINTS + '''
        rel skel:animationSource = <Anim>
        def SkelAnimation "Anim"
        {
''' + JOINT_MOTION + '''
        }
    }
}
def Xform "World"
{
    def "A" (instanceable = true
             references = </Proto>)
    {
        double3 xformOp:translate = (0, 0, 10)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def "B" (instanceable = true
             references = </Proto>)
    {
        double3 xformOp:translate = (0, 0, -10)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
}
'''
    header = '#usda 1.0\n(\n    startTimeCode = 1\n    endTimeCode = 3\n    metersPerUnit = 1\n    upAxis = "Y"\n)\n'
    path = tmp_path / "instanced.usda"
    path.write_text(header + character)
    flat = tmp_path / "flat.usda"  # BakeSkinning cannot bake instanced SkelRoots: the same stage without
    flat.write_text(header + character.replace("instanceable = true", "instanceable = false"))
    npz = tmp_path / "pts.npz"
    assert main(["bake-points", str(path), "-o", str(npz)]) == 0
    cache = np.load(npz)
    assert sorted(cache.files) == ["Body", "Body_", "times"]
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(flat))
    baked_all = baked_points(flat, [1.0, 3.0])  # the joint samples; keyed by name, the second by its path
    for key, prim, ref in (("Body", "/World/A/Body", "Body"), ("Body_", "/World/B/Body", "/World/B/Body")):
        baked = baked_all[ref]
        world = np.array(UsdGeom.Xformable(stage.GetPrimAtPath(prim)).ComputeLocalToWorldTransform(1.0))
        np.testing.assert_allclose(cache[key], baked @ world[:3, :3] + world[3, :3], atol=1e-6)


def test_unnormalized_weights_say_that_usdskel_differs(tmp_path):
    """UsdSkel skins with jointWeights as authored (BakeSkinning puts a point weighted 0.5 halfway to the
    origin); the toolkit normalizes them, as glTF needs. The report said only 'normalized', so a
    difference from BakeSkinning came without a reason."""
    path = _stage(tmp_path, BODY.replace("float[] primvars:skel:jointWeights = [1, 1, 1]",
                                         "float[] primvars:skel:jointWeights = [1, 0.5, 1]"), JOINTS, JOINT_MOTION)
    asset = io.read(path)
    assert any("/Root/Body: weights of 1 points do not sum to 1" in r and "BakeSkinning uses them as authored"
               in r for r in asset.metadata["report"])
    np.testing.assert_allclose(asset.skins[0].weights.sum(axis=1), 1.0)
    theirs = _world_baked(path, [1.0, 2.0, 3.0])["Body"]
    assert np.abs(skin_asset(asset, 0)[0] - theirs).max() > 0.4  # the difference the report warns of


def test_validate_does_not_warn_about_an_animation_of_blend_shape_weights_only(tmp_path, capsys):
    """A SkelAnimation with blendShapes and no joints has no transforms to author: OpenUSD's own
    blendshapesWithNormals.usda got USD_ANIM_INCOMPLETE ('lacks translations, rotations, scales'),
    so --warnings-as-errors failed it. An animation with joints and no transforms still gets it."""
    path = _stage(tmp_path, FACE)
    assert main(["validate", str(path), "--warnings-as-errors"]) == 0
    assert "USD_ANIM_INCOMPLETE" not in capsys.readouterr().out
    joints = _stage(tmp_path, FACE + BODY, JOINTS, '            uniform token[] joints = ["a", "a/b"]')
    assert main(["validate", str(joints)]) == 0
    assert "USD_ANIM_INCOMPLETE" in capsys.readouterr().out


def test_influences_that_do_not_fit_the_points_leave_the_mesh_unskinned(tmp_path):
    """usdSkelImaging's skinning.usda, animation.usda and boundMaterial.usda give 4 jointIndices for a box of
    8 points: UsdSkel warns and leaves the box as authored. The toolkit refused the whole file; it now reads
    the mesh as static geometry, as BakeSkinning shows it (still an error with --strict and in validate)."""
    import pytest

    from toolkit.errors import ReadError

    path = _stage(tmp_path, BODY.replace('int[] primvars:skel:jointIndices = [0, 0, 1]',
                                         'int[] primvars:skel:jointIndices = [0, 0]')
                  .replace('float[] primvars:skel:jointWeights = [1, 1, 1]',
                           'float[] primvars:skel:jointWeights = [1, 1]'),
                  JOINTS, JOINT_MOTION)
    asset = io.read(path)
    assert asset.skins == (None,)
    assert any("/Root/Body: jointIndices/jointWeights hold 2 influence rows for 3 points; not skinned" in r
               for r in asset.metadata["report"])
    theirs = baked_points(path, [1.0, 2.0, 3.0])["Body"]
    np.testing.assert_allclose(theirs, np.broadcast_to(asset.meshes[0].points, theirs.shape), atol=1e-6)
    with pytest.raises(ReadError, match="2 influence rows for 3 points"):
        io.read(path, strict=True)
    assert main(["validate", str(path)]) == 1
