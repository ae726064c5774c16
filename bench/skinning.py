"""Skinning throughput: the toolkit's LBS against ``UsdSkel.BakeSkinning`` on the same data.

``python bench/skinning.py [--vertices 10000 50000 250000] [--frames 250]``

A generated asset: the procedural humanoid's skeleton (56 joints) and motion, a mesh of
N vertices scattered over the body with 4 influences each. Both sides skin every frame:
BakeSkinning over the whole time range (it writes time-sampled points into an in-memory
layer), the toolkit through ``toolkit.ops.lbs.skin_asset``. Prints a table and a JSON line.
"""
from __future__ import annotations

import argparse
import json
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def make_asset(vertices: int, frames: int):
    from toolkit.creation import humanoid, wave_motion
    from toolkit.model import Asset, Mesh, Skin

    body = humanoid()
    rng = np.random.default_rng(0)
    base = body.meshes[0]
    pick = rng.integers(0, base.vertex_count, vertices)
    points = base.points[pick] + rng.normal(scale=0.002, size=(vertices, 3))
    joints = body.skeleton.joint_count
    idx = np.argsort(rng.random((vertices, joints)), axis=1)[:, :4]
    idx[:, 0] = body.skins[0].joint_indices[pick, 0]
    idx[:, 1:] = np.where(idx[:, 1:] == idx[:, :1], (idx[:, 1:] + 1) % joints, idx[:, 1:])
    w = rng.random((vertices, 4)) ** 2
    w[:, 0] += 2.0
    w /= w.sum(axis=1, keepdims=True)
    faces = np.stack([np.arange(0, vertices - 2, 3), np.arange(1, vertices - 1, 3), np.arange(2, vertices, 3)], 1)
    mesh = Mesh(name="cloud", points=points, faces=faces)
    skin = Skin(joint_indices=idx, weights=-np.sort(-w, axis=1))
    from toolkit.ops.resample import sample_animation

    clip = sample_animation(wave_motion(seconds=frames / 25.0), np.arange(frames) / 25.0)
    return Asset(skeleton=body.skeleton, meshes=(mesh,), skins=(skin,), animations=(clip,))


def time_toolkit(asset, repeat: int = 3) -> float:
    from toolkit.ops.lbs import skin_asset

    skin_asset(asset, dtype=np.float32)  # warm up
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        skin_asset(asset, dtype=np.float32)
        best = min(best, time.perf_counter() - start)
    return best


def time_usd(path: Path, repeat: int = 3) -> float:
    from pxr import Gf, Usd, UsdSkel

    best = np.inf
    for _ in range(repeat):
        stage = Usd.Stage.Open(str(path))
        stage.SetEditTarget(stage.GetSessionLayer())
        root = UsdSkel.Root(stage.GetDefaultPrim())
        interval = Gf.Interval(stage.GetStartTimeCode(), stage.GetEndTimeCode())
        start = time.perf_counter()
        assert UsdSkel.BakeSkinning(root, interval)
        best = min(best, time.perf_counter() - start)
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--vertices", type=int, nargs="+", default=[10_000, 50_000, 250_000])
    parser.add_argument("--frames", type=int, default=250)
    args = parser.parse_args()
    from toolkit import io

    rows = []
    folder = Path(tempfile.mkdtemp(prefix="toolkit-skinning-"))
    print(f"{'vertices':>9s} {'frames':>6s} {'toolkit s':>10s} {'Mvf/s':>7s} {'BakeSkinning s':>15s} {'Mvf/s':>7s} "
          f"{'ratio':>6s}")
    for n in args.vertices:
        asset = make_asset(n, args.frames)
        frames = asset.animations[0].frame_count
        path = folder / f"cloud{n}.usdc"
        io.write(asset, path)
        ours = time_toolkit(asset)
        theirs = time_usd(path)
        work = n * frames / 1e6
        rows.append({"vertices": n, "frames": frames, "toolkit_s": round(ours, 4), "usd_bake_s": round(theirs, 4),
                     "toolkit_mvf_per_s": round(work / ours, 2), "usd_mvf_per_s": round(work / theirs, 2),
                     "ratio": round(theirs / ours, 2)})
        r = rows[-1]
        print(f"{n:9d} {frames:6d} {ours:10.3f} {r['toolkit_mvf_per_s']:7.1f} {theirs:15.3f} "
              f"{r['usd_mvf_per_s']:7.1f} {r['ratio']:6.2f}")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"benchmark": "skinning", "rows": rows, "peak_rss_mb": round(peak, 1)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
