"""Scenes authored in Blender (bpy 4.5) and exported by Blender's own glTF and USD exporters: the toolkit
reads them, and converts them, so that they deform as Blender deforms the scene it exported.

One Blender process authors every case (blender_author.py): an armature object rotated, scaled and moved
(and one scaled 0.01 over bones in centimeters, as FBX rigs come into Blender);
two meshes on one armature and a mesh parented to a bone; 6 influences per vertex with unweighted vertices;
constant (step) keys. Each exported file is read (its deformation against Blender's own at 8 frames) and
converted to .glb (Khronos-validated) and .usdc (OpenUSD's validators, UsdSkel.BakeSkinning against our
LBS), and each output is compared with Blender too. Skipped without the interop venv (TOOLKIT_BPY_PYTHON).
"""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from toolkit import io
from toolkit.ops.lbs import skin_asset

REPO = Path(__file__).resolve().parents[2]
BPY_PYTHON = Path(os.environ.get("TOOLKIT_BPY_PYTHON", REPO / ".interop-venv" / "bin" / "python"))
SCRIPT = Path(__file__).resolve().parent / "blender_author.py"
TOLERANCE = 1e-4  # meters
CASES = ["arm_transform", "arm_transform_cm", "multi_mesh", "influences", "step"]

pytestmark = pytest.mark.skipif(not BPY_PYTHON.is_file(),
                                reason=f"Blender interop venv not found at {BPY_PYTHON}: run `make interop`")


@pytest.fixture(scope="module")
def authored(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("blender-authored")
    result = subprocess.run([str(BPY_PYTHON), str(SCRIPT), str(out), *CASES, "draco_shapes"],
                            capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    return out


def _posed(asset, clip: int | None) -> np.ndarray:
    return np.concatenate([p for p in skin_asset(asset, clip) if p is not None], axis=1)


def blender_difference(asset, truth, match_tolerance: float = 1e-5) -> float:
    """Max |ours - Blender| over the truth's frames; vertices matched in the rest pose (Blender's exporters
    split vertices along UV seams and normals). With a ``match_tolerance`` above 1e-5 (quantized Draco
    positions, shape keys that Blender's rest positions leave out) they are matched at frame 0 instead."""
    if match_tolerance <= 1e-5:
        distance, match = cKDTree(_posed(asset, None)[0]).query(truth["rest"])
    else:
        distance, match = cKDTree(_posed(asset, 0)[0]).query(truth["posed__"][0])
    assert distance.max() < match_tolerance
    clip = asset.animations[0]
    ours = _posed(asset, 0)
    worst, compared = 0.0, 0
    for k, frame in enumerate(truth["frames"]):
        t = frame / 24.0
        if t <= clip.times[0] + 1e-6:  # before the first sample both formats hold it
            i = 0
        elif t >= clip.times[-1] - 1e-6:
            i = clip.frame_count - 1
        else:
            # A sparse clip (Blender's USD writes a constant key as two samples) has no sample between
            # keys: both formats interpolate the same samples linearly there, so those frames are skipped.
            (hits,) = np.nonzero(np.abs(clip.times - t) < 1e-6)
            if hits.size == 0:
                continue
            i = int(hits[0])
        worst = max(worst, float(np.abs(ours[i][match] - truth["posed__"][k]).max()))
        compared += 1
    assert compared >= 5
    return worst


@pytest.mark.parametrize("ext", [".glb", ".usdc"])
@pytest.mark.parametrize("case", CASES)
def test_blender_exports_deform_as_blender_deforms_them(authored, tmp_path, case, ext):
    from pxr import Usd, UsdGeom

    from gltf_validator import assert_valid
    from toolkit.io.usd import bake_points, time_codes
    from toolkit.pipeline import convert
    from usd_reference import validation_errors

    truth = np.load(authored / case / "truth.npz")
    source = authored / case / ("src" + ext)
    asset = io.read(source)
    error = blender_difference(asset, truth)
    print(f"{case}{ext} read: max |toolkit - Blender| {error:.3g} m")
    assert error < TOLERANCE
    glb, usdc = tmp_path / "out.glb", tmp_path / "out.usdc"
    convert(source, [glb, usdc], max_influences=8)
    assert_valid(glb)
    assert validation_errors(usdc) == []
    for out in (glb, usdc):
        converted = io.read(out)
        error = blender_difference(converted, truth)
        print(f"{case}{ext} -> {out.suffix}: max |toolkit - Blender| {error:.3g} m")
        assert error < TOLERANCE
    converted = io.read(usdc)
    clip = converted.animations[0]
    codes = time_codes(clip.times, clip.fps).tolist()
    baked = bake_points(usdc, codes)
    stage = Usd.Stage.Open(str(usdc))
    for mesh, points in zip(converted.meshes, skin_asset(converted)):
        prim = next(p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh) and p.GetName() == mesh.name)
        for t, local, ours in zip(codes, baked[mesh.name], points):  # BakeSkinning writes the mesh's own space
            m = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(Usd.TimeCode(t))).T
            assert np.abs(local @ m[:3, :3].T + m[:3, 3] - ours).max() < 1e-5


@pytest.mark.parametrize("ext", [".glb", ".usdc"])
def test_blender_imports_our_conversion_of_a_centimeter_rig_as_it_exported_it(authored, tmp_path, ext):
    """Blender's .glb of a rig in centimeters below an armature scaled 0.01, converted by the toolkit:
    Blender's USD importer put our .usdc 3 m off (it drops the scale of the binds, where the 0.01 was)
    until the writer put that scale on the SkelRoot."""
    truth = np.load(authored / "arm_transform_cm" / "truth.npz")
    out = tmp_path / ("out" + ext)
    io.write(io.read(authored / "arm_transform_cm" / "src.glb"), out)
    npz = tmp_path / "blender.npz"
    times = [f / 24.0 for f in truth["frames"]]
    result = subprocess.run([str(BPY_PYTHON), str(Path(__file__).resolve().parent / "blender_eval.py"), str(out),
                             str(npz), "24", *map(str, times)], capture_output=True, text=True, timeout=600,
                            check=False)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    blender = np.load(npz)
    # Matched at frame 0, the rest pose of the clip (Blender's glTF importer shows this rig's REST position
    # in its armature's centimeters).
    distance, match = cKDTree(blender["posed"][0]).query(truth["posed__"][0])
    error = float(np.abs(blender["posed"][:, match] - truth["posed__"]).max())
    print(f"Blender imports our {ext} of the centimeter rig: max |difference| {error:.3g} m")
    assert distance.max() < 1e-4 and error < TOLERANCE


def test_blenders_draco_export_of_a_skinned_mesh_with_a_shape_key_reads_and_validates(authored, tmp_path,
                                                                                      capsys):
    """Blender's Draco export: the mesh with a morph target (sequential encoding) used to be refused, and its
    12-bit weights (sums 1.00012) made `validate` report SKIN_WEIGHT_SUM on Blender's own file."""
    pytest.importorskip("DracoPy", reason='the Draco decoder is an extra: pip install "toolkit[draco]"')
    from gltf_validator import assert_valid
    from toolkit.cli import main
    from toolkit.pipeline import convert

    truth = np.load(authored / "draco_shapes" / "truth.npz")
    source = authored / "draco_shapes" / "src.glb"
    assert main(["validate", str(source)]) == 0, capsys.readouterr().out
    asset = io.read(source)
    assert asset.meshes[0].blend_shapes
    # 14-bit positions over the 3 m column: half a step is 9e-5 m per coordinate, plus Blender's 4e-5
    draco_tolerance = 3e-4
    error = blender_difference(asset, truth, draco_tolerance)
    print(f"draco_shapes.glb read: max |toolkit - Blender| {error:.3g} m")
    assert error < draco_tolerance
    glb, usdc = tmp_path / "out.glb", tmp_path / "out.usdc"
    convert(source, [glb, usdc])
    assert_valid(glb)
    for out in (glb, usdc):
        error = blender_difference(io.read(out), truth, draco_tolerance)
        print(f"draco_shapes.glb -> {out.suffix}: max |toolkit - Blender| {error:.3g} m")
        assert error < draco_tolerance
