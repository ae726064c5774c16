"""Blender's own BVH importer judges the retarget: PHF's limbs point where the MocapBank BVH's do."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from toolkit import io
from toolkit.cli import main
from toolkit.ops.fk import forward_kinematics

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from test_blender import BPY_PYTHON  # noqa: E402
from test_mapping import BONES, mocapbank_bvh  # noqa: E402

SCRIPT = HERE / "blender_bvh_eval.py"
pytestmark = pytest.mark.skipif(not BPY_PYTHON.is_file(),
                                reason=f"Blender interop venv not found at {BPY_PYTHON}: run `make interop`")


@pytest.mark.parametrize("pose", ["A", "T"])
def test_phf_limbs_follow_a_mocapbank_bvh_as_blender_reads_it(shared_assets, tmp_path, capsys, pose):
    bvh = tmp_path / "mocapbank.bvh"
    expected = mocapbank_bvh(bvh, pose)
    out = tmp_path / "phf.glb"
    assert main(["convert", str(shared_assets / "poser" / "PHF-LoRes.cr2"), "--motion", str(bvh), "--fps", "25",
                 "-o", str(out), "--json"]) == 0
    drift = json.loads(capsys.readouterr().out)["drift"]
    assert drift["mapping"]["warnings"] == [] and drift["retarget"]["matched"] == 19
    figure = io.read(out)
    clip = figure.animations[0]
    frames = list(range(clip.frame_count))
    npz = tmp_path / "heads.npz"
    result = subprocess.run([str(BPY_PYTHON), str(SCRIPT), str(bvh), str(npz), *map(str, frames)],
                            capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    data = np.load(npz)
    index = {str(n): i for i, n in enumerate(data["names"])}
    to_source = {label: name for name, label in expected.items()}
    pairs = [(a, b) for a, b in BONES if a in to_source and b in to_source]
    src = np.stack([data["heads"][:, index[to_source[b]]] - data["heads"][:, index[to_source[a]]] for a, b in pairs], 1)
    world = forward_kinematics(figure.skeleton, clip)
    skel = figure.skeleton
    tgt = np.stack([world[:, skel.index(b), :3, 3] - world[:, skel.index(a), :3, 3] for a, b in pairs], 1)
    cos = np.sum(src * tgt, -1) / np.linalg.norm(src, axis=-1) / np.linalg.norm(tgt, axis=-1)
    errors = np.degrees(np.arccos(np.clip(cos, -1, 1)))
    print(f"MocapBank {pose}-pose BVH on PHF vs Blender: median {np.median(errors):.3f} deg, "
          f"p95 {np.percentile(errors, 95):.3f} deg, max {errors.max():.3f} deg over {errors.size} bone-frames")
    assert np.median(errors) < 2.0 and np.percentile(errors, 95) < 10.0
    # Not a still pose: the limbs swing by tens of degrees, and one frame off would be seen.
    swing = np.degrees(np.arccos(np.clip(np.sum(src[0] * src[1:], -1) / np.linalg.norm(src[0], axis=-1)
                                         / np.linalg.norm(src[1:], axis=-1), -1, 1)))
    assert swing.max() > 30
    shifted = np.sum(src[1:] * tgt[:-1], -1) / np.linalg.norm(src[1:], axis=-1) / np.linalg.norm(tgt[:-1], axis=-1)
    assert np.percentile(np.degrees(np.arccos(np.clip(shifted, -1, 1))), 95) > 2.0
