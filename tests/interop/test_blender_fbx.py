"""FBX written by Blender's exporter, read by us (ufbx), against Blender's own FBX importer.

The files come from ``fixtures/fbx/make_fbx_fixtures.py`` (the bundled figure with its wave motion:
Y up in meters, Z up in centimeters, and with a shape key), made here in a temporary folder since
they are 1.7 MB each. Needs the interop venv (``make interop``); skipped otherwise.
"""
from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from scipy.spatial import cKDTree

from test_blender import BPY_PYTHON, REPO, blender_points, compare
from toolkit import io
from toolkit.canonical import match_joint_names
from toolkit.model import local_to_world
from toolkit.ops.lbs import skin_asset
from toolkit.transforms import compose_trs

SCRIPT = REPO / "fixtures" / "fbx" / "make_fbx_fixtures.py"
BONES = REPO / "tests" / "interop" / "blender_bones.py"
FRAMES = [0, 37, 88, 140, 200]  # five sample times of the 201-frame wave

pytestmark = pytest.mark.skipif(not BPY_PYTHON.is_file(),
                                reason=f"Blender interop venv not found at {BPY_PYTHON}: run `make interop`")


@pytest.fixture(scope="module")
def blender_fbx(tmp_path_factory):
    out = tmp_path_factory.mktemp("fbx")
    result = subprocess.run([str(BPY_PYTHON), str(SCRIPT), str(out)], capture_output=True, text=True,
                            timeout=600, check=False)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    return out


def _ours(asset, frames):
    rest = np.concatenate([m.points @ s.geom_bind[:3, :3].T + s.geom_bind[:3, 3]
                           for m, s in zip(asset.meshes, asset.skins) if s is not None])
    posed = np.concatenate([p for p in skin_asset(asset) if p is not None], axis=1)[frames]
    return rest, posed


@pytest.mark.parametrize("name", ["figure-wave.fbx", "figure-zup-cm.fbx", "figure-shapekey.fbx"])
def test_our_fbx_deformation_equals_blenders_fbx_import(blender_fbx, tmp_path, name):
    path = blender_fbx / name
    asset = io.read(path)
    clip = asset.animations[0]
    assert clip.frame_count == 201 and clip.fps == 25.0
    rest, posed = _ours(asset, FRAMES)
    size = float(np.linalg.norm(rest.max(axis=0) - rest.min(axis=0)))
    b_rest, b_posed = blender_points(path, clip.fps, [float(clip.times[f]) for f in FRAMES], tmp_path)
    # Match Blender's vertices to ours in the first sampled pose (Blender's rest mesh has no shape key applied).
    distance, match = cKDTree(posed[0]).query(b_posed[0])
    assert distance.max() < 1e-5 * size
    error = float(np.abs(b_posed - posed[:, match]).max())
    print(f"{name}: max |ours - Blender's FBX import| {error:.3g} m over {len(FRAMES)} times (size {size:.3g} m)")
    assert error < 1e-4 * size


@pytest.mark.parametrize("name", ["figure-wave.fbx", "figure-shapekey.fbx"])
def test_converted_glb_and_usdc_agree_with_blender_and_usdskel_and_validate(blender_fbx, tmp_path, name):
    from gltf_validator import assert_valid
    from usd_reference import baked_points, validation_errors

    source = blender_fbx / name
    asset = io.read(source)
    glb, usdc = tmp_path / "figure.glb", tmp_path / "figure.usdc"
    io.write(asset, glb)
    io.write(asset, usdc)
    report = assert_valid(glb)[0]
    assert report["issues"]["numErrors"] == 0 and report["issues"]["numWarnings"] == 0
    assert validation_errors(usdc) == []
    size = float(np.ptp(asset.meshes[0].points, axis=0).max())
    # Blender on our .glb deforms like our LBS (and so like Blender's own FBX import, tested above).
    error_glb = compare(asset, glb, tmp_path, FRAMES)
    clip = asset.animations[0]
    fbx_rest, fbx_posed = blender_points(source, clip.fps, [float(clip.times[f]) for f in FRAMES], tmp_path)
    baked = baked_points(usdc, [float(clip.times[f] * clip.fps) for f in FRAMES])
    usd_posed = np.concatenate([baked[k] for k in baked], axis=1)
    _, ours = _ours(asset, FRAMES)
    distance, match = cKDTree(ours[0]).query(fbx_posed[0])
    error_usd = float(np.abs(usd_posed - ours).max())
    error_usd_vs_blender = float(np.abs(usd_posed[:, match] - fbx_posed).max())
    print(f"{name}: Blender on our .glb {error_glb:.3g} m, UsdSkel on our .usdc {error_usd:.3g} m, UsdSkel vs Blender's FBX "
          f"import {error_usd_vs_blender:.3g} m")
    assert error_glb < 1e-4 * size and error_usd < 1e-4 * size and error_usd_vs_blender < 1e-4 * size


LIMBS = [("lShldr", "lForeArm"), ("lForeArm", "lHand"), ("rShldr", "rForeArm"), ("rForeArm", "rHand"),
         ("lThigh", "lShin"), ("lShin", "lFoot"), ("rThigh", "rShin"), ("rShin", "rFoot"),
         ("abdomen", "chest"), ("chest", "neck"), ("neck", "head"), ("lCollar", "lShldr"), ("rCollar", "rShldr")]


def test_fbx_motion_retargeted_onto_phf_keeps_limb_directions(blender_fbx, shared_assets, tmp_path, capsys):
    phf = shared_assets / "poser" / "PHF-LoRes.cr2"
    from toolkit.cli import main

    motion = blender_fbx / "mixamo-wave-full.fbx"
    out = tmp_path / "phf-wave.glb"
    assert main(["convert", str(phf), "--motion", str(motion), "-o", str(out), "--json"]) == 0
    capsys.readouterr()
    target = io.read(out)
    clip = target.animations[0]
    frames = list(range(0, clip.frame_count, 10))
    times = [float(clip.times[f]) for f in frames]
    world = local_to_world(target.skeleton.parents,
                           compose_trs(clip.translations[frames], clip.rotations[frames], clip.scales[frames]))
    heads_file = tmp_path / "bones.json"
    result = subprocess.run([str(BPY_PYTHON), str(BONES), str(motion), str(heads_file), str(clip.fps), *map(str, times)],
                            capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    heads = json.loads(heads_file.read_text())
    canonical = {c: s for s, c in match_joint_names(list(heads)).mapping.items()}
    angles = []
    for a, b in LIMBS:
        src = np.array(heads[canonical[b]]) - np.array(heads[canonical[a]])
        ours = world[:, target.skeleton.index(b), :3, 3] - world[:, target.skeleton.index(a), :3, 3]
        cos = np.sum(src * ours, axis=1) / (np.linalg.norm(src, axis=1) * np.linalg.norm(ours, axis=1))
        angles.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
    angles = np.concatenate(angles)
    print(f"PHF limb directions vs Blender's import of the FBX: median {np.median(angles):.3g} deg, "
          f"max {angles.max():.3g} deg over {len(frames)} frames x {len(LIMBS)} limbs")
    assert np.median(angles) <= 2.0
