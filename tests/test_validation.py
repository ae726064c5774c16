"""toolkit validate: a corpus of broken files checked against the Khronos validator and OpenUSD's."""
import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from conftest import FIXTURES
from gltf_validator import validate as khronos
from toolkit import io
from toolkit.cli import main
from toolkit.creation import humanoid, wave_motion
from toolkit.io import gltf
from toolkit.model import Asset
from toolkit.validation import validate_file
from usd_reference import validation_errors

#: Khronos codes that concern skins and animation.
SKIN_ANIM_CODES = ("WEIGHTS", "JOINTS", "IBM", "ROTATION", "ANIMATION", "SKIN", "NON_FINITE", "NAN")


@pytest.fixture(scope="module")
def small():
    body = humanoid(rings=6, sides=8, small_rings=4, small_sides=6)
    return Asset(skeleton=body.skeleton, meshes=body.meshes, skins=body.skins,
                 animations=(wave_motion(seconds=0.4),))


def _accessor_array(doc, blob: bytearray, index: int) -> np.ndarray:
    acc = doc.accessors[index]
    view = doc.bufferViews[acc.bufferView]
    dtype = gltf._COMPONENT[acc.componentType]
    width = gltf._WIDTH[acc.type]
    return np.frombuffer(blob, dtype=dtype, count=acc.count * width,
                         offset=view.byteOffset + (acc.byteOffset or 0)).reshape(acc.count, width)


def _broken_gltf(asset, defect: str, path: Path) -> Path:
    doc, blob = gltf.to_document(asset)
    blob = bytearray(blob)
    attrs = doc.meshes[0].primitives[0].attributes
    weights = _accessor_array(doc, blob, attrs.WEIGHTS_0)
    joints = _accessor_array(doc, blob, attrs.JOINTS_0)
    two = int(np.nonzero(weights[:, 1] > 0.2)[0][0])
    if defect == "weights-sum":
        weights[two, 0] *= 1.5
    elif defect == "weight-negative":
        weights[two, 1] = -weights[two, 1]
        weights[two, 0] = 1 - weights[two, 1]
    elif defect == "weight-nan":
        weights[two, 0] = np.nan
    elif defect == "joint-out-of-range":
        joints[two, 1] = 200
    elif defect == "joint-duplicate":
        joints[two, 1] = joints[two, 0]
    elif defect == "rotation-not-unit":
        sampler = next(s for c, s in zip(doc.animations[0].channels, doc.animations[0].samplers)
                       if c.target.path == "rotation")
        _accessor_array(doc, blob, sampler.output)[1] *= 1.2
    elif defect == "times-not-increasing":
        times = _accessor_array(doc, blob, doc.animations[0].samplers[0].input)
        times[2] = times[1]
    elif defect == "ibm-not-affine":
        _accessor_array(doc, blob, doc.skins[0].inverseBindMatrices)[3, 3] = 0.5
    elif defect == "animation-stride":   # Fox's layout: the data is as packed, the stride only declared
        sampler = next(s for c, s in zip(doc.animations[0].channels, doc.animations[0].samplers)
                       if c.target.path == "rotation")
        doc.bufferViews[doc.accessors[sampler.output].bufferView].byteStride = 16
    elif defect == "ibm-stride":
        doc.bufferViews[doc.accessors[doc.skins[0].inverseBindMatrices].bufferView].byteStride = 64
    elif defect == "mesh-node-transform":
        node = next(n for n in doc.nodes if n.mesh is not None)
        node.translation = [0.0, 1.0, 0.0]
    else:
        raise AssertionError(defect)
    path.write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), bytes(blob)))
    return path


GLTF_DEFECTS = ["weights-sum", "weight-negative", "weight-nan", "joint-out-of-range", "joint-duplicate",
                "rotation-not-unit", "times-not-increasing", "ibm-not-affine", "animation-stride", "ibm-stride",
                "mesh-node-transform"]


def test_gltf_corpus_every_khronos_skin_error_is_ours_too(small, tmp_path):
    paths = [_broken_gltf(small, d, tmp_path / f"{d}.glb") for d in GLTF_DEFECTS]
    reports = khronos(*paths)
    for defect, path, report in zip(GLTF_DEFECTS, paths, reports):
        theirs = [m["code"] for m in report["issues"]["messages"]
                  if m["severity"] == 0 and any(k in m["code"] for k in SKIN_ANIM_CODES)]
        ours = validate_file(path)
        our_errors = [f.code for f in ours.findings if f.severity == "error"]
        if theirs:
            assert ours.error is None and our_errors, (defect, theirs, [str(f) for f in ours.findings])
        if defect.endswith("-stride"):
            assert theirs and our_errors == ["GLTF_ACCESSOR_STRIDE"], (defect, theirs, our_errors)
            io.read(path)   # the data itself is fine: it still reads
        assert ours.error is None, (defect, ours.error)
    # And ours is not only as strict: defects Khronos has as warnings are warnings here too.
    node = validate_file(tmp_path / "mesh-node-transform.glb")
    assert [f.code for f in node.findings if f.severity == "warning"] == ["GLTF_SKINNED_MESH_TRANSFORM"]


def test_clean_files_validate_clean(small, tmp_path):
    for ext in (".glb", ".usda"):
        io.write(small, tmp_path / f"ok{ext}")
        result = validate_file(tmp_path / f"ok{ext}")
        assert result.error is None and result.errors == 0, [str(f) for f in result.findings]


def _broken_usd(asset, defect: str, path: Path) -> Path:
    from pxr import Usd, UsdSkel, Vt

    io.write(asset, path)
    stage = Usd.Stage.Open(str(path))
    mesh = next(p for p in stage.Traverse() if p.HasAPI(UsdSkel.BindingAPI) and p.GetTypeName() == "Mesh")
    binding = UsdSkel.BindingAPI(mesh)
    if defect == "weights-sum":
        w = np.array(binding.GetJointWeightsPrimvar().Get())
        w[0] = 0.3
        binding.GetJointWeightsPrimvar().Set(Vt.FloatArray.FromNumpy(w.astype(np.float32)))
    elif defect == "index-out-of-range":
        idx = np.array(binding.GetJointIndicesPrimvar().Get())
        idx[0] = 999
        binding.GetJointIndicesPrimvar().Set(Vt.IntArray.FromNumpy(idx.astype(np.int32)))
    elif defect == "binding-api-missing":
        mesh.RemoveAPI(UsdSkel.BindingAPI)
    elif defect == "element-size":
        binding.GetJointWeightsPrimvar().SetElementSize(binding.GetJointWeightsPrimvar().GetElementSize() + 1)
    elif defect == "samples-differ":
        anim = next(p for p in stage.Traverse() if p.IsA(UsdSkel.Animation))
        attr = UsdSkel.Animation(anim).GetScalesAttr()
        attr.ClearAtTime(attr.GetTimeSamples()[-1])
    elif defect == "fps-differs":
        stage.SetFramesPerSecond(30)
    stage.GetRootLayer().Save()
    return path


USD_DEFECTS = ["weights-sum", "index-out-of-range", "binding-api-missing", "element-size", "samples-differ",
               "fps-differs"]


def test_usd_corpus_is_caught_and_openusd_coverage_is_recorded(small, tmp_path):
    caught_by_openusd = {}
    for defect in USD_DEFECTS:
        path = _broken_usd(small, defect, tmp_path / f"{defect}.usda")
        ours = validate_file(path)
        problems = [f for f in ours.findings if f.severity in ("error", "warning")]
        assert ours.error is not None or problems, defect
        caught_by_openusd[defect] = bool(validation_errors(path))
    # What docs/validation.md says OpenUSD's validators do and do not catch (usd-core 26.11).
    assert caught_by_openusd == {"weights-sum": False, "index-out-of-range": False, "binding-api-missing": True,
                                 "element-size": False, "samples-differ": False, "fps-differs": False}


def test_rigged_figure_errors_and_fix(shared_assets, tmp_path, capsys):
    source = shared_assets / "gltf" / "RiggedFigure.glb"
    assert main(["validate", str(source)]) == 1
    assert "SKIN_WEIGHT_SUM" in capsys.readouterr().out
    fixed = tmp_path / "fixed.glb"
    assert main(["validate", str(source), "--fix", str(fixed)]) == 0
    out = capsys.readouterr().out
    assert "normalized the weights of" in out and fixed.is_file()
    assert validate_file(fixed).errors == 0
    report = khronos(fixed)[0]
    assert report["issues"]["numErrors"] == 0
    assert source.read_bytes()[:4] == b"glTF"  # untouched


def test_report_formats_and_exit_codes(shared_assets, tmp_path, capsys):
    good = FIXTURES / "poser"
    bad = shared_assets / "gltf" / "RiggedFigure.glb"
    assert main(["validate", str(good), "--jobs", "1"]) == 0
    assert main(["validate", str(FIXTURES / "motions" / "wave.csv"), "--warnings-as-errors"]) == 1
    capsys.readouterr()
    report = tmp_path / "r.json"
    assert main(["validate", str(bad), str(good), "--format", "json", "-o", str(report)]) == 1
    doc = json.loads(report.read_text())
    assert doc["summary"]["errors"] >= 1 and doc["files"][0]["findings"][0]["code"]
    schema = json.loads((Path(__file__).parents[1] / "schemas" / "validation-report.schema.json").read_text())
    assert set(schema["required"]) <= set(doc)
    assert main(["validate", str(bad), "--format", "junit", "-o", str(tmp_path / "r.xml")]) == 1
    tree = ET.parse(tmp_path / "r.xml")
    assert tree.getroot().tag == "testsuites" and tree.findall(".//failure")
    assert main(["validate", str(bad), "--format", "github"]) == 1
    assert "::error file=" in capsys.readouterr().out
    assert main(["validate", str(bad), "--rules", "GLTF_"]) == 0  # only glTF-structure rules: a warning
    unreadable = tmp_path / "broken.glb"
    unreadable.write_bytes(b"glTF\x02\x00\x00\x00")
    assert main(["validate", str(unreadable)]) == 2
    assert "cannot be read" in capsys.readouterr().out


def test_spatial_checks_find_a_hand_vertex_on_the_foot(small):
    from toolkit.model import Skin
    from toolkit.ops.validate import validate_asset

    skel, mesh, skin = small.skeleton, small.meshes[0], small.skins[0]
    groups = np.array(mesh.group_names)[mesh.vertex_groups()]
    v = int(np.nonzero(groups == "lHand")[0][0])
    idx, w = skin.joint_indices.copy(), skin.weights.copy()
    idx[v] = [skel.index("rFoot"), 0, 0]
    w[v] = [1.0, 0, 0]
    broken = Asset(skeleton=skel, meshes=(mesh,), skins=(Skin(joint_indices=idx, weights=w),))
    codes = {f.code: f for f in validate_asset(broken).findings}
    assert v in codes["SKIN_FAR_JOINT"].indices and "rFoot" in codes["SKIN_FAR_JOINT"].message
    assert "SKIN_ASYMMETRIC" in codes and v in codes["SKIN_ASYMMETRIC"].indices
    assert "SKIN_FAR_JOINT" not in {f.code for f in validate_asset(small).findings}


def _cubic_rotations(asset, path: Path, *, bad_value: bool) -> Path:
    """The asset's first rotation sampler as CUBICSPLINE: (in-tangent, value, out-tangent) per key, the
    tangents far from unit length as they legitimately are (a third of the value)."""
    import pygltflib

    doc, blob = gltf.to_document(asset)
    blob = bytearray(blob)
    anim = doc.animations[0]
    channel = next(ch for ch in anim.channels if ch.target.path == "rotation")
    sampler = anim.samplers[channel.sampler]
    values = _accessor_array(doc, blob, sampler.output).astype(np.float32)
    if bad_value:
        values = values.copy()
        values[1] *= 0.5
    tangents = values / 3.0
    out = np.stack([tangents, values, tangents], axis=1).reshape(-1, 4)
    blob += b"\0" * (-len(blob) % 4)
    doc.bufferViews.append(pygltflib.BufferView(buffer=0, byteOffset=len(blob), byteLength=out.nbytes))
    blob += out.tobytes()
    doc.buffers[0].byteLength = len(blob)
    doc.accessors.append(pygltflib.Accessor(bufferView=len(doc.bufferViews) - 1, componentType=pygltflib.FLOAT,
                                            count=out.shape[0], type="VEC4"))
    anim.samplers.append(pygltflib.AnimationSampler(input=sampler.input, output=len(doc.accessors) - 1,
                                                    interpolation="CUBICSPLINE"))
    channel.sampler = len(anim.samplers) - 1
    path.write_bytes(gltf.glb_bytes(gltf._json_bytes(doc), bytes(blob)))
    return path


def test_cubicspline_tangents_are_not_taken_for_rotations(small, tmp_path):
    """The unit-quaternion check read every element of a CUBICSPLINE output, tangents included, so
    spline-animated files the Khronos validator passes got ANIM_QUAT_NOT_UNIT errors. Only the values
    are checked now, and a non-unit value is still an error."""
    good = _cubic_rotations(small, tmp_path / "cubic.glb", bad_value=False)
    assert khronos(good)[0]["issues"]["numErrors"] == 0
    result = validate_file(good)
    assert result.error is None and "ANIM_QUAT_NOT_UNIT" not in [f.code for f in result.findings]
    bad = validate_file(_cubic_rotations(small, tmp_path / "bad.glb", bad_value=True))
    assert "ANIM_QUAT_NOT_UNIT" in [f.code for f in bad.findings if f.severity == "error"]


def test_a_leaf_joint_reaches_as_far_as_the_vertices_it_carries():
    """A head joint with no child above a short neck (CesiumMan's: 0.05 m) carries a crown 0.34 m away:
    a leaf's bone counts as long as its vertices' median reach, not only its parent's, so that is no
    SKIN_FAR_JOINT; a vertex far from both is still one."""
    from toolkit.model import Mesh, Skeleton, Skin
    from toolkit.ops.validate import validate_asset

    heights = [0.0, 1.0, 1.5, 1.55]   # hip, chest, neck, head (a leaf)
    rest = np.tile(np.eye(4), (4, 1, 1))
    rest[:, 1, 3] = np.diff(heights, prepend=0.0)
    skeleton = Skeleton(names=("hip", "chest", "neck", "head"), parents=np.array([-1, 0, 1, 2]), rest_local=rest)
    rng = np.random.default_rng(7)
    ball = rng.normal(size=(400, 3))
    ball = 0.17 * ball / np.linalg.norm(ball, axis=1, keepdims=True) + [0.0, 1.72, 0.0]   # crown at 1.89 m
    body = np.column_stack([0.1 * rng.normal(size=200), rng.uniform(0.0, 1.4, 200), 0.1 * rng.normal(size=200)])
    points = np.vstack([ball, body])
    joints = np.zeros((600, 1), dtype=np.int64)
    joints[:400] = 3
    joints[400:, 0] = np.where(body[:, 1] > 0.5, 1, 0)
    mesh = Mesh(name="figure", points=points, faces=np.array([[0, 1, 2]]))

    def far(joint_indices: np.ndarray) -> set[int]:
        asset = Asset(skeleton=skeleton, meshes=(mesh,), skins=(Skin(joint_indices=joint_indices,
                                                                       weights=np.ones((600, 1))),))
        found = {f.code: f for f in validate_asset(asset).findings}
        return set(found["SKIN_FAR_JOINT"].indices) if "SKIN_FAR_JOINT" in found else set()

    assert np.linalg.norm(ball - [0.0, 1.55, 0.0], axis=1).max() > 3 * 0.05 + 0.15   # beyond the parent's rule
    assert far(joints) == set()
    wrong = joints.copy()
    low = 400 + int(np.argmin(body[:, 1]))   # a vertex near the floor, put on the head
    wrong[low] = 3
    assert far(wrong) == {low}
