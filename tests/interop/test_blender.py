"""Blender (bpy 4.5, a real consumer) imports our .glb and .usd and deforms them like our LBS.

Needs the interop venv that ``make interop`` creates (``.interop-venv`` with ``bpy==4.5.*``);
skipped otherwise. Blender pins its own numpy, so it runs as a subprocess.
"""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from toolkit import io
from toolkit.ops.binds import binds_with_unused_at_rest, rigid_binds
from toolkit.ops.lbs import skin_asset
from toolkit.transforms import transform_points

REPO = Path(__file__).resolve().parents[2]
BPY_PYTHON = Path(os.environ.get("TOOLKIT_BPY_PYTHON", REPO / ".interop-venv" / "bin" / "python"))
SCRIPT = Path(__file__).resolve().parent / "blender_eval.py"
TOLERANCE = 1e-4  # meters

pytestmark = pytest.mark.skipif(not BPY_PYTHON.is_file(),
                                reason=f"Blender interop venv not found at {BPY_PYTHON}: run `make interop`")


def blender_points(path: Path, fps: float, times: list[float], tmp: Path) -> tuple[np.ndarray, np.ndarray]:
    out = tmp / (path.name + ".npz")
    result = subprocess.run([str(BPY_PYTHON), str(SCRIPT), str(path), str(out), str(fps), *map(str, times)],
                            capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    data = np.load(out)
    return data["rest"], data["posed"]


def compare(asset, path: Path, tmp: Path, frames: list[int]) -> float:
    """Max |Blender - our LBS| over ``frames``, Blender's vertices matched to ours at bind: the points in bind
    space, that of rigid binds when every bind shares a stretch (a quantized glTF's scale)."""
    clip = asset.animations[0]
    times = [float(clip.times[f]) for f in frames]
    rest, posed = blender_points(path, clip.fps, times, tmp)
    to_rigid = rigid_binds(binds_with_unused_at_rest(asset.skeleton, list(asset.skins)))[1]
    ours_rest = np.concatenate([transform_points(to_rigid @ s.geom_bind, m.points)
                                for m, s in zip(asset.meshes, asset.skins) if s is not None])
    ours = np.concatenate([p for p in skin_asset(asset) if p is not None], axis=1)[frames]
    # Blender may split or reorder vertices: match each of its vertices to ours in the rest pose.
    distance, match = cKDTree(ours_rest).query(rest)
    assert distance.max() < 1e-5
    return float(np.max(np.abs(posed - ours[:, match])))


@pytest.mark.parametrize("ext", [".glb", ".usdc", ".usda"])
def test_blender_deforms_the_figure_like_our_lbs(tmp_path, ext):
    asset = io.read(REPO / "fixtures" / "humanoid-wave.glb")
    path = tmp_path / ("figure" + ext)
    io.write(asset, path)
    error = compare(asset, path, tmp_path, [0, 25, 62, 100, 150, 200])
    print(f"Blender {ext}: max |difference| {error:.3g} m")
    assert error < TOLERANCE


@pytest.mark.parametrize("name", ["gltf/RiggedSimple.glb", "gltf/RiggedFigure.glb", "gltf/SimpleSkin.gltf",
                                  "usd/doxygen__skinnedArm.usda", "usd/testUsdSkelBakeSkinning__lbs.usda"])
def test_blender_deforms_real_assets_like_our_lbs(tmp_path, name):
    shared = REPO.parent / "shared" / "real-assets"
    if not (shared / name).is_file():
        pytest.skip(f"{shared / name} not found (the team's shared real assets)")
    asset = io.read(shared / name)
    for ext in (".glb", ".usdc"):
        path = tmp_path / ("asset" + ext)
        io.write(asset, path)
        frames = sorted({0, asset.animations[0].frame_count // 2, asset.animations[0].frame_count - 1})
        error = compare(asset, path, tmp_path, frames)
        print(f"Blender {name} -> {ext}: max |difference| {error:.3g} m")
        assert error < TOLERANCE


def test_blender_moves_a_mesh_parented_to_a_bone_like_we_do(figure, tmp_path):
    from rigs import add_prop_under_joint

    source = tmp_path / "prop.glb"
    add_prop_under_joint(figure, "lHand", source)
    asset = io.read(source)
    error = compare(asset, source, tmp_path, [0, 12, 25])  # Blender's own reading of the bone-parented mesh
    print(f"Blender, mesh parented to a bone: max |difference| {error:.3g} m")
    assert error < TOLERANCE
    for ext in (".glb", ".usdc"):
        path = tmp_path / ("prop-out" + ext)
        io.write(asset, path)
        assert compare(asset, path, tmp_path, [0, 12, 25]) < TOLERANCE


@pytest.mark.parametrize("ext", [".glb", ".usdc"])
def test_blender_applies_blend_shapes_like_we_do(figure, tmp_path, ext):
    """Shape keys (glTF morph targets, UsdSkel blend shapes) with animated and default weights."""
    from test_blendshapes import shaped_figure

    asset = shaped_figure(figure)
    path = tmp_path / ("shapes" + ext)
    io.write(asset, path)
    error = compare(asset, path, tmp_path, [0, 8, 17, 25])
    print(f"Blender, blend shapes {ext}: max |difference| {error:.3g} m")
    assert error < TOLERANCE


def test_blender_shows_a_static_usd_pose_as_usdskel_does(figure, tmp_path):
    """A SkelAnimation with default values only, converted to .glb: Blender's pose equals UsdSkel's."""
    from test_io_usd import _posed_stage, _usd_default_points

    stage = _posed_stage(figure, tmp_path)
    asset = io.read(stage)
    glb = tmp_path / "static.glb"
    io.write(asset, glb)
    expected, _ = _usd_default_points(stage)
    mesh = asset.meshes[0]
    rest, posed = blender_points(glb, asset.animations[0].fps, [0.0], tmp_path)
    distance, match = cKDTree(mesh.points).query(rest)
    assert distance.max() < 1e-5
    source = mesh.source_vertex if mesh.source_vertex is not None else np.arange(mesh.vertex_count)
    error = float(np.abs(posed[0] - expected[source][match]).max())
    print(f"Blender .glb vs UsdSkel, static pose: max |difference| {error:.3g} m")
    assert error < TOLERANCE


def test_blender_deforms_phf_with_its_angles_zones_like_our_lbs(tmp_path):
    """PHF-LoRes with its own angles zones (elbows, wrists, knees, fingers) and a motion bending them."""
    from toolkit.cli.convert import apply_motion

    phf = REPO.parent / "shared" / "real-assets" / "poser" / "PHF-LoRes.cr2"
    if not phf.is_file():
        pytest.skip(f"{phf} not found (the team's shared real assets)")
    figure = io.read(phf)
    assert "angles" in figure.skeleton.metadata["joint_zones"]
    asset, _ = apply_motion(figure, REPO / "fixtures" / "motions" / "rub-eyes.csv", fps=25, compensation="none")
    for ext in (".glb", ".usdc"):
        path = tmp_path / ("phf" + ext)
        io.write(asset, path)
        error = compare(asset, path, tmp_path, [0, 50, 100, 150])
        print(f"Blender PHF-LoRes {ext}: max |difference| {error:.3g} m")
        assert error < TOLERANCE


@pytest.mark.parametrize("ext", [".glb", ".usdc"])
def test_blender_deforms_two_figures_like_we_do(figure, tmp_path, ext):
    """Two skins over separate hierarchies (two characters in one file): both move in Blender as in ours."""
    from rigs import two_figure_asset

    asset = two_figure_asset(figure)
    path = tmp_path / ("two-out" + ext)
    io.write(asset, path)
    error = compare(asset, path, tmp_path, [0, 12, 25])
    print(f"Blender, two figures {ext}: max |difference| {error:.3g} m")
    assert error < TOLERANCE


@pytest.mark.parametrize("ext", [".glb", ".usdc", ".usda"])
@pytest.mark.parametrize("j2_scale", [(1.5, 1.0, 1.0), (1.5, 1.5, 1.5)], ids=["nonuniform", "uniform"])
def test_blender_scales_a_joint_below_a_node_between_joints_under_a_scaled_armature(tmp_path, j2_scale, ext):
    """A scaled, rotated Armature above the root, a plain node between two joints and a scale channel on
    the joint below it: Blender deformed our .glb 0.035 m (non-uniform) / 0.13 m (uniform) off, and our
    .usd 0.88 m, until the writers bound the unused joint at its rest (the source itself imports right)."""
    from armature_rig import write_armature_rig

    source = write_armature_rig(tmp_path / "rig.glb", j2_scale=j2_scale)
    asset = io.read(source)
    path = tmp_path / ("out" + ext)
    io.write(asset, path)
    frames = list(range(asset.animations[0].frame_count))
    error = compare(asset, path, tmp_path, frames)  # the rest pose first, then every frame
    print(f"Blender {ext}, scaled joint below a node between joints ({j2_scale}): max |difference| {error:.3g} m")
    assert error < TOLERANCE


@pytest.mark.parametrize("ext", [".glb", ".usdc", ".usda"])
def test_blender_deforms_a_quantized_gltf_like_we_do(tmp_path, ext):
    """KHR_mesh_quantization positions with the dequantization scale in the inverse bind matrices (as
    gltf-transform quantize writes skinned meshes): Blender deformed our .usd 0.9 m off (it drops the scale
    of bindTransforms) until the USD writer moved that shared scale into geomBindTransform."""
    from armature_rig import write_armature_rig

    asset = io.read(write_armature_rig(tmp_path / "rig.glb", quantized=True))
    path = tmp_path / ("out" + ext)
    io.write(asset, path)
    error = compare(asset, path, tmp_path, list(range(asset.animations[0].frame_count)))
    print(f"Blender {ext}, quantized positions: max |difference| {error:.3g} m")
    assert error < TOLERANCE
