"""Skinning throughput: the toolkit's LBS against ``UsdSkel.BakeSkinning`` on the same data.

``python bench/skinning.py [--assets cloud figure] [--vertices 10000 50000 250000] [--frames 250] [--pairs 7]``

Two generated assets on the procedural humanoid's skeleton (56 joints) and motion:
``cloud``, a mesh of N vertices scattered over the body with 4 influences each whose
secondary joints are random (the worst case for the kernel: a block of neighbouring
vertices names nearly every joint); ``figure``, the issue's asset, the humanoid itself at
49,962 vertices (its own weights, at most 3 influences, neighbouring vertices sharing
joints as on a real character; ``bench/assets.figure_asset``). Both sides skin every frame:
BakeSkinning over the whole time range (it writes time-sampled points into an in-memory
layer), the toolkit through ``toolkit.ops.lbs.skin_asset``. The two are interleaved
(A B A B ...) so that both see the same machine load; the ratio is the median of the
per-pair ratios, with its spread (min..max). Prints a table and a JSON line.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

# As toolkit.cli sets them, before numpy is imported (docs/performance.md, "Huge pages"): on this VM numpy's
# transparent huge pages made the first touch of a 250k-vertex output 3x slower (4.0-4.7 s against 1.3-1.5 s).
os.environ.setdefault("NUMPY_MADVISE_HUGEPAGE", "0")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from assets import cloud_asset, figure_asset  # noqa: E402 - bench/assets.py: the same assets as bench/whole.py


def points_only(asset):
    """The asset without vertex normals: BakeSkinning (no parameters from Python) skins normals too when
    there are any, the toolkit's kernel only points, so both get the same work."""
    import dataclasses

    return dataclasses.replace(asset, meshes=tuple(dataclasses.replace(m, normals=None) for m in asset.meshes))


def time_toolkit(asset) -> float:
    from toolkit.ops.lbs import skin_asset

    start = time.perf_counter()
    skin_asset(asset, dtype=np.float32)
    return time.perf_counter() - start


def time_usd(path: Path) -> float:
    from pxr import Gf, Usd, UsdSkel

    stage = Usd.Stage.Open(str(path))
    stage.SetEditTarget(stage.GetSessionLayer())
    root = UsdSkel.Root(stage.GetDefaultPrim())
    interval = Gf.Interval(stage.GetStartTimeCode(), stage.GetEndTimeCode())
    start = time.perf_counter()
    assert UsdSkel.BakeSkinning(root, interval)
    return time.perf_counter() - start


def interleaved(asset, path: Path, pairs: int) -> dict:
    """``pairs`` runs of each, alternating; medians, and the median and spread of the per-pair ratios."""
    time_toolkit(asset)     # warm up both
    time_usd(path)
    ours, theirs = [], []
    for _ in range(pairs):
        ours.append(time_toolkit(asset))
        theirs.append(time_usd(path))
    ratios = sorted(b / a for a, b in zip(ours, theirs))
    return {"toolkit_s": float(np.median(ours)), "usd_bake_s": float(np.median(theirs)),
            "ratio": float(np.median(ratios)), "ratio_min": ratios[0], "ratio_max": ratios[-1]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--assets", nargs="+", choices=("cloud", "figure"), default=["cloud", "figure"],
                        help="cloud: random secondary joints at each --vertices; figure: the 50k humanoid")
    parser.add_argument("--vertices", type=int, nargs="+", default=[10_000, 50_000, 250_000])
    parser.add_argument("--frames", type=int, default=250)
    parser.add_argument("--pairs", type=int, default=7, help="interleaved pairs per size (default 7)")
    args = parser.parse_args()
    from toolkit import io

    rows = []
    folder = Path(tempfile.mkdtemp(prefix="toolkit-skinning-"))
    print(f"{'asset':>6s} {'vertices':>9s} {'frames':>6s} {'toolkit s':>10s} {'Mvf/s':>7s} {'BakeSkinning s':>15s} {'Mvf/s':>7s} "
          f"{'ratio':>6s} {'spread':>12s}")
    cases = [("cloud", n) for n in args.vertices] * ("cloud" in args.assets) + [("figure", 0)] * ("figure" in args.assets)
    for kind, n in cases:
        asset = cloud_asset(n, args.frames) if kind == "cloud" else points_only(figure_asset(args.frames))
        n = asset.meshes[0].vertex_count
        frames = asset.animations[0].frame_count
        path = folder / f"{kind}{n}.usdc"
        io.write(asset, path)
        r = interleaved(asset, path, args.pairs)
        work = n * frames / 1e6
        rows.append({"asset": kind, "vertices": n, "frames": frames, "pairs": args.pairs, "toolkit_s": round(r["toolkit_s"], 4),
                     "usd_bake_s": round(r["usd_bake_s"], 4), "toolkit_mvf_per_s": round(work / r["toolkit_s"], 2),
                     "usd_mvf_per_s": round(work / r["usd_bake_s"], 2), "ratio": round(r["ratio"], 2),
                     "ratio_min": round(r["ratio_min"], 2), "ratio_max": round(r["ratio_max"], 2)})
        r = rows[-1]
        print(f"{kind:>6s} {n:9d} {frames:6d} {r['toolkit_s']:10.3f} {r['toolkit_mvf_per_s']:7.1f} {r['usd_bake_s']:15.3f} "
              f"{r['usd_mvf_per_s']:7.1f} {r['ratio']:6.2f} {r['ratio_min']:5.2f}..{r['ratio_max']:<5.2f}", flush=True)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"benchmark": "skinning", "rows": rows, "peak_rss_mb": round(peak, 1)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
