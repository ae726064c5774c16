"""UsdGeom traits seen in the USD Working Group's test assets (usd-wg/assets ``test_assets``): attributes
authored with the wrong type, ... Each stage is a small layer written here, checked against what OpenUSD
itself computes for it."""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from toolkit import io

@pytest.fixture(autouse=True)
def _toolkit_log_reaches_caplog(monkeypatch):
    """The CLI (run by earlier tests in the session) stops the ``toolkit`` logger propagating to the root,
    and ``-q`` leaves it at ERROR: undo both for the test, so caplog sees the warnings."""
    logger = logging.getLogger("toolkit")
    monkeypatch.setattr(logger, "propagate", True)
    monkeypatch.setattr(logger, "level", logging.NOTSET)


CUBE_TOPOLOGY = '''
        int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
        int[] faceVertexIndices = [0, 1, 3, 2, 2, 3, 5, 4, 4, 5, 7, 6, 6, 7, 1, 0, 1, 7, 5, 3, 6, 0, 2, 4]
'''
CUBE_POINTS = ('[(-0.5, -0.5, 0.5), (0.5, -0.5, 0.5), (-0.5, 0.5, 0.5), (0.5, 0.5, 0.5), (-0.5, 0.5, -0.5), '
               '(0.5, 0.5, -0.5), (-0.5, -0.5, -0.5), (0.5, -0.5, -0.5)]')


def _layer(tmp_path: Path, body: str, *, name: str = "stage.usda", header: str = 'metersPerUnit = 1\n    upAxis = "Y"') -> Path:
    path = tmp_path / name
    path.write_text(f'#usda 1.0\n(\n    {header}\n)\n\ndef Xform "World"\n{{\n{body}\n}}\n')
    return path


def _mesh(name: str, extra: str, *, points: str = f"point3f[] points = {CUBE_POINTS}", x: float = 0) -> str:
    return f'''
    def Mesh "{name}"
    {{{CUBE_TOPOLOGY}        {points}
        {extra}
        double3 xformOp:translate = ({x}, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }}
'''


def _skinned_cube(path: Path, header: str = "", *, root_ops: str = "",
                  translations: str = "float3[] translations = [(0, 0, 0)]",
                  rotations: str = "quatf[] rotations = [(1, 0, 0, 0)]") -> Path:
    """A SkelRoot with the cube bound to a one-joint skeleton: ``header`` before the stage metadata,
    ``root_ops`` (xform ops) on the SkelRoot, the animation's ``translations`` and ``rotations``."""
    path.write_text(f'''#usda 1.0
(
    {header}metersPerUnit = 1
    upAxis = "Y"
)
def SkelRoot "Root"
{{
    {root_ops}
''' + _mesh("body", '''int[] primvars:skel:jointIndices = [0, 0, 0, 0, 0, 0, 0, 0] (interpolation = "vertex")
        float[] primvars:skel:jointWeights = [1, 1, 1, 1, 1, 1, 1, 1] (interpolation = "vertex")
        rel skel:skeleton = </Root/Skel>
    ''').replace('def Mesh "body"', 'def Mesh "body" (prepend apiSchemas = ["SkelBindingAPI"])') + f'''
    def Skeleton "Skel" (prepend apiSchemas = ["SkelBindingAPI"])
    {{
        uniform token[] joints = ["a"]
        uniform matrix4d[] bindTransforms = [((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1))]
        uniform matrix4d[] restTransforms = [((1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1))]
        rel skel:animationSource = <Anim>
        def SkelAnimation "Anim"
        {{
            uniform token[] joints = ["a"]
            {translations}
            {rotations}
            half3[] scales = [(1, 1, 1)]
        }}
    }}
}}
''')
    return path


def test_points_of_a_wrong_type_skip_that_mesh_with_a_warning(tmp_path, caplog):
    # pointsTypes.usda: int[], double[] and single point3f "points" used to fail the whole file with a
    # numpy error ("malformed usd file (ValueError: matmul ...)"); point3d[]/color3f[] arrays are 3-vectors.
    path = _layer(tmp_path, _mesh("good", "") + _mesh("ints", "", points="int[] points = [0, 1, 2, 3, 4, 5, 6, 7]", x=2)
                  + _mesh("one", "", points="point3f points = (-0.5, -0.5, -0.5)", x=4)
                  + _mesh("doubles", "", points=f"point3d[] points = {CUBE_POINTS}", x=6))
    with caplog.at_level(logging.WARNING):
        asset = io.read(path)
    assert [m.name for m in asset.meshes] == ["good", "doubles"]
    np.testing.assert_allclose(asset.meshes[1].points.min(axis=0), [5.5, -0.5, -0.5])
    text = caplog.text
    assert "/World/ints: points are int[], not an array of 3-vectors (point3f[]); the mesh is skipped" in text
    assert "/World/one: points are point3f, not an array of 3-vectors" in text


def test_normals_of_a_wrong_type_are_recomputed_with_a_warning(tmp_path, caplog):
    # normalsTypes.usda: "int normals = 7", "double[] normals = [...]" used to fail the whole file with
    # "malformed usd file (IndexError: tuple index out of range)".
    fv = "[" + ", ".join(["(0, 0, 1)"] * 4 + ["(0, 1, 0)"] * 4 + ["(0, 0, -1)"] * 4 + ["(0, -1, 0)"] * 4
                         + ["(1, 0, 0)"] * 4 + ["(-1, 0, 0)"] * 4) + "]"
    path = _layer(tmp_path, _mesh("int", "int normals = 7")
                  + _mesh("doubles", "double[] normals = [" + ", ".join(["0.1"] * 24) + "]", x=2)
                  + _mesh("colors", f'color3f[] normals = {fv} (interpolation = "faceVarying")', x=4))
    with caplog.at_level(logging.WARNING):
        asset = io.read(path)
    assert [m.name for m in asset.meshes] == ["int", "doubles", "colors"]
    assert [m.vertex_count for m in asset.meshes] == [8, 8, 24]  # the face-varying 3-vectors split corners
    assert "/World/int: normals are int, not an array of 3-vectors (normal3f[])" in caplog.text
    assert "/World/doubles: normals are double[], not an array of 3-vectors" in caplog.text
    assert "/World/colors" not in caplog.text


def test_cube_prims_are_read_as_meshes_and_other_gprims_are_named(tmp_path, caplog):
    # Every stage-configuration file of usd-wg/assets (metersPerUnit_*, upAxis_*, axis.usda) draws Cubes:
    # they used to be dropped without a word, so those files read as empty.
    from pxr import Gf, Usd, UsdGeom

    path = _layer(tmp_path, '''
    def Cube "box"
    {
        double size = 4
        float3 xformOp:scale = (1, 0.1, 0.1)
        double3 xformOp:translate = (1.1, 0, 3)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]
    }
    def Sphere "ball" {}
''', header='metersPerUnit = 0.01\n    upAxis = "Z"')
    with caplog.at_level(logging.WARNING):
        asset = io.read(path)
    (box,) = asset.meshes
    assert box.name == "box" and box.vertex_count == 24 and len(box.faces) == 12
    stage = Usd.Stage.Open(str(path))
    world = UsdGeom.XformCache().GetLocalToWorldTransform(stage.GetPrimAtPath("/World/box"))
    corners = np.array([world.Transform(Gf.Vec3d(x, y, z)) for x in (-2, 2) for y in (-2, 2) for z in (-2, 2)])
    expected = corners[:, [0, 2, 1]] * [0.01, 0.01, -0.01]  # meters, +Y up
    np.testing.assert_allclose(np.unique(np.round(box.points, 12), axis=0),
                               np.unique(np.round(expected, 12), axis=0), atol=1e-12)
    tri = box.points[box.faces]
    outward = np.einsum("ij,ij->i", np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]),
                        tri.mean(axis=1) - box.points.mean(axis=0))
    assert (outward > 0).all()
    assert "gprims other than Mesh and Cube are not read: /World/ball (Sphere)" in caplog.text


@pytest.mark.parametrize("axis", ["X", "invalid"])
def test_an_up_axis_other_than_y_or_z_is_reported(tmp_path, caplog, axis):
    # upAxis_X.usda / upAxis_invalid.usda: OpenUSD hands the token back as authored; it was read as Y silently.
    from toolkit.validation import validate_file

    path = _layer(tmp_path, _mesh("box", ""), header=f'metersPerUnit = 1\n    upAxis = "{axis}"')
    with caplog.at_level(logging.WARNING):
        asset = io.read(path)
    np.testing.assert_allclose(asset.meshes[0].points.max(axis=0), [0.5, 0.5, 0.5])  # read as Y-up, as said
    said = f"upAxis '{axis}' is neither 'Y' nor 'Z' (the only values UsdGeom allows); the stage is read as Y-up"
    assert said in caplog.text and said in asset.metadata["report"]
    assert [f.code for f in validate_file(path).findings if f.code == "USD_UP_AXIS"] == ["USD_UP_AXIS"]


def test_projective_and_singular_transforms_place_points_as_openusd_does(tmp_path, caplog):
    # weird_matrix_transform.usda: a matrix whose last column is not 0 0 0 1; GfMatrix4d.Transform divides by
    # w (renderers do too), the reader dropped that part: 0.15 m off on its 1 cm cube. A flattening scale
    # (0 along y) on a mesh with normals failed the whole file (numpy LinAlgError inverting it).
    from pxr import Gf, Usd, UsdGeom

    fv = "[" + ", ".join(["(0, 0, 1)"] * 24) + "]"
    weird = '''
    def Mesh "weird"
    {''' + CUBE_TOPOLOGY + f'''        point3f[] points = {CUBE_POINTS}
        matrix4d xformOp:transform = ((1, 2, 3, 0.04), (5, 6, 7, 0.08), (9, 10, 11, 0.12), (13, 14, 15, 1))
        uniform token[] xformOpOrder = ["xformOp:transform"]
    }}
'''
    flat = _mesh("flat", f'normal3f[] normals = {fv} (interpolation = "faceVarying")\n'
                         '        float3 xformOp:scale = (1, 0, 1)').replace(
        '["xformOp:translate"]', '["xformOp:translate", "xformOp:scale"]')
    path = _layer(tmp_path, weird + flat)
    with caplog.at_level(logging.WARNING):
        asset = io.read(path)
    stage = Usd.Stage.Open(str(path))
    for mesh in asset.meshes:
        prim = stage.GetPrimAtPath(f"/World/{mesh.name}")
        world = UsdGeom.XformCache().GetLocalToWorldTransform(prim)
        points = UsdGeom.Mesh(prim).GetPointsAttr().Get()
        expected = np.array([world.Transform(Gf.Vec3d(p)) for p in points])
        np.testing.assert_allclose(mesh.points, expected[mesh.source_vertex if mesh.source_vertex is not None
                                                         else slice(None)], atol=1e-9)
    assert "/World/weird: its world transform is projective" in caplog.text
    assert "/World/flat: normals cannot follow a singular world transform" in caplog.text


def test_an_animated_transform_without_a_skeleton_is_reported_as_not_kept(tmp_path, caplog):
    # animated_cube_translation.usda (all of usd-wg's frame-rate tests): a Mesh translated 0 -> 100 units
    # over 100 time codes, with no skeleton; the file read as a still cube and "clips: none" without a word.
    path = _layer(tmp_path, '''
    def Xform "mover"
    {
        double3 xformOp:translate.timeSamples = {0: (0, 0, 0), 100: (100, 0, 0)}
        uniform token[] xformOpOrder = ["xformOp:translate"]
''' + _mesh("cube", "") + "    }\n" + _mesh("still", "", x=3))
    with caplog.at_level(logging.WARNING):
        asset = io.read(path)
    assert [m.name for m in asset.meshes] == ["cube", "still"] and not asset.animations
    np.testing.assert_allclose(asset.meshes[0].points.min(axis=0), [-0.5, -0.5, -0.5])  # the earliest sample
    said = [r for r in asset.metadata["report"] if "animated" in r]
    assert said == ["/World/mover/cube: its transform (or a parent's) is animated; it is read where it is at the "
                    "earliest time code and that motion is not kept (only skeletons animate in the model)"]
    assert said[0] in caplog.text


def test_guide_purpose_and_invisible_geometry_is_left_out(tmp_path, caplog):
    # purpose.usda: a guide-purpose Cube, which no viewer draws by default, was converted as geometry like
    # the rest; so was an invisible mesh (visibility inherited from its parent here).
    path = _layer(tmp_path, '''
    def Cube "guide"
    {
        token purpose = "guide"
    }
    def Cube "render"
    {
        token purpose = "render"
    }
    def Xform "hidden"
    {
        token visibility = "invisible"
''' + _mesh("inside", "") + "    }\n" + _mesh("shown", "", x=3))
    with caplog.at_level(logging.WARNING):
        asset = io.read(path)
    assert [m.name for m in asset.meshes] == ["render", "shown"]
    said = "not read, as no viewer draws them: /World/guide (guide purpose), /World/hidden/inside (invisible)"
    assert said in asset.metadata["report"] and said in caplog.text


@pytest.mark.parametrize("rate", ["-1", "0"])
def test_a_time_code_rate_of_zero_or_below_reads_at_24(tmp_path, caplog, rate):
    # timeCodesPerSecond_-1.usda / _0.usda: OpenUSD keeps the authored rate; a skeleton animation on such a
    # stage failed ("times must increase strictly; sample 1 at -2.0 s follows -1.0 s"), 0 fell back silently.
    from toolkit.validation import validate_file

    path = _skinned_cube(tmp_path / "rate.usda", f"timeCodesPerSecond = {rate}\n    ",
                         translations="float3[] translations.timeSamples = {1: [(0, 0, 0)], 2: [(1, 0, 0)], "
                                      "3: [(2, 0, 0)]}")
    with caplog.at_level(logging.WARNING):
        asset = io.read(path)
    (clip,) = asset.animations
    np.testing.assert_allclose(clip.times, np.array([1, 2, 3]) / 24.0)
    said = (f"timeCodesPerSecond {rate} is not positive; time codes are read at 24 per second "
            f"(OpenUSD's fallback rate)")
    assert said in asset.metadata["report"] and said in caplog.text
    assert "USD_TIMECODES_RATE" in [f.code for f in validate_file(path).findings]


@pytest.mark.parametrize("ops, sheared", [
    ('float3 xformOp:scale = (0.1, 0.2, 0.3)\n    uniform token[] xformOpOrder = ["xformOp:scale"]', True),
    ('matrix4d xformOp:transform:shear = ((1, 0.5, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1))\n'
     '    uniform token[] xformOpOrder = ["xformOp:transform:shear"]', True),
    ('float3 xformOp:rotateXYZ = (110, 120, 130)\n    float3 xformOp:scale = (2, 2, 2)\n'
     '    uniform token[] xformOpOrder = ["xformOp:rotateXYZ", "xformOp:scale"]', False),
])
def test_a_skel_root_transform_joints_cannot_hold_is_reported(tmp_path, caplog, ops, sheared):
    # complex_transform.usda's ops (shear, non-uniform scale) on a SkelRoot whose root joint rotates: the
    # root joints were sheared and the shear dropped silently (0.06 m off BakeSkinning with the scale,
    # 0.3 m with the shear, on a 1 m figure). A similarity (rotation, uniform scale) is exact: no report.
    path = _skinned_cube(tmp_path / "sheared.usda", root_ops=ops,
                         rotations="quatf[] rotations.timeSamples = {1: [(1, 0, 0, 0)], "
                                   "2: [(0.9238795, 0, 0, 0.3826834)]}")
    with caplog.at_level(logging.WARNING):
        asset = io.read(path)
    said = [r for r in asset.metadata["report"] if "translation/rotation/scale joints cannot hold" in r]
    assert len(said) == int(sheared)
    if sheared:
        assert said[0].startswith("/Root/Skel: the transform above the skeleton (a shear, or a non-uniform scale")
        assert said[0] in caplog.text
