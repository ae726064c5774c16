"""``toolkit bake-points``: the skinned mesh as a point cache (USD time samples or .npz)."""
from __future__ import annotations

import argparse
import io as _io
import time
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..io import write_files_atomically
from ..ops.lbs import bake_points
from .convert import add_import_options, apply_motion, read_figure


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bake-points", help="write the skinned mesh as time-sampled points (.usd*, .npz)",
                       description="Skin every frame with the toolkit's LBS and write the points: a USD stage "
                                   "with time-sampled points and no skeleton, or an .npz of (frames, vertices, 3) "
                                   "float32 per mesh.")
    p.add_argument("input", type=Path)
    p.add_argument("-o", "--output", type=Path, required=True, help=".usd, .usda, .usdc, .usdz or .npz")
    p.add_argument("--frames", metavar="START:STOP[:STEP]", help="frame numbers of the clip, as a Python slice")
    p.add_argument("--clip", metavar="NAME", help="the input's clip to bake (name or 0-based index; default the first)")
    p.add_argument("--motion", type=Path, help="tracks, pose or BVH to put on the figure first")
    p.add_argument("--fps", type=float, help="with --motion: the bake rate (24-30)")
    add_import_options(p)
    p.set_defaults(run=run)


def _frames(text: str | None) -> slice | None:
    if text is None:
        return None
    try:
        parts = [int(x) if x else None for x in text.split(":")]
        if not 1 <= len(parts) <= 3:
            raise ValueError
        first = parts[0]
        if len(parts) == 1:
            if first is None:
                raise ValueError
            return slice(first, first + 1)
        return slice(*parts)
    except ValueError:
        raise UsageError(f"--frames must be START:STOP[:STEP], got {text!r}") from None


def run(args: argparse.Namespace) -> int:
    ext = args.output.suffix.lower()
    if ext not in (".usd", ".usda", ".usdc", ".usdz", ".npz"):
        raise UsageError(f"point caches are .usd, .usda, .usdc, .usdz or .npz, not {ext!r}", path=args.output)
    start = time.perf_counter()
    asset = read_figure(args)
    if args.motion is not None:
        asset, _ = apply_motion(asset, args.motion, fps=args.fps, compensation="foot-lock")
    clip = asset.clip_index(args.clip, path=args.input) if args.clip is not None and args.motion is None else 0
    times, points = bake_points(asset, clip=clip, frames=_frames(args.frames))
    fps = asset.animations[clip].fps
    if ext == ".npz":
        buffer = _io.BytesIO()
        arrays = {"times": times}
        for mesh, posed in zip(asset.meshes, points):
            if posed is not None:
                arrays[mesh.name] = np.ascontiguousarray(posed, dtype=np.float32)
        np.savez(buffer, **arrays)  # type: ignore[arg-type]  # numpy's stub types **kwds as allow_pickle
        write_files_atomically({args.output: buffer.getvalue()})
    else:
        from ..io.usd import write_point_cache

        write_point_cache(asset, args.output, times, points, fps)
    print(f"wrote {args.output}: {times.size} frames of {sum(p.shape[1] for p in points if p is not None)} points "
          f"in {time.perf_counter() - start:.2f} s")
    return 0
