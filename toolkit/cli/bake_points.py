"""``toolkit bake-points``: the skinned mesh as a point cache (USD time samples or .npz)."""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..errors import UsageError
from ..ops.lbs import bake_skinning, pose_point_chunks
from .convert import add_import_options, read_figure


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
    p.add_argument("--chunk-frames", type=int, metavar="N",
                   help="frames skinned and written at a time, the bound on memory (default: 64 MiB of points)")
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


def _unique_keys(names: list[str]) -> list[str]:
    """``.npz`` member names for meshes, in order: a repeated name gets ``_`` appended until it is new, as
    the USD writer names its prims (``Body``, ``Body_``). Several figures of one file (instanced characters)
    share mesh names, and the archive kept only the last of them: the others' points were lost."""
    used: set[str] = {"times"}
    out = []
    for name in names:
        while name in used:
            name += "_"
        used.add(name)
        out.append(name)
    return out


def run(args: argparse.Namespace) -> int:
    ext = args.output.suffix.lower()
    if ext not in (".usd", ".usda", ".usdc", ".usdz", ".npz"):
        raise UsageError(f"point caches are .usd, .usda, .usdc, .usdz or .npz, not {ext!r}", path=args.output)
    if args.chunk_frames is not None and args.chunk_frames < 1:
        raise UsageError(f"--chunk-frames must be at least 1, got {args.chunk_frames}")
    start = time.perf_counter()
    asset = read_figure(args, [args.output])
    if args.motion is not None:
        from ..pipeline import apply_motion

        asset, _ = apply_motion(asset, args.motion, fps=args.fps, compensation=None)
    index = asset.clip_index(args.clip, path=args.input) if args.clip is not None and args.motion is None else 0
    clip, skinning = bake_skinning(asset, clip=index, frames=_frames(args.frames))
    times = clip.times
    fps = asset.animations[index].fps

    def chunks(mesh, skin, bounds=False, out=None):
        return pose_point_chunks(mesh, skin, skinning, clip, chunk_frames=args.chunk_frames, bounds=bounds, out=out)

    skinned = [(mesh, skin) for mesh, skin in zip(asset.meshes, asset.skins) if skin is not None]
    if ext == ".npz":
        from ..io.point_cache import write_npz_chunks

        write_npz_chunks(args.output, times, [(key, m.vertex_count, chunks(m, s))
                                              for key, (m, s) in zip(_unique_keys([m.name for m, _ in skinned]),
                                                                     skinned)])
    else:
        from ..io.usd import PointSamples, write_point_cache_chunks

        # The skinning writes each frame straight into the VtArray that becomes its time sample.
        samples = PointSamples.create()
        write_point_cache_chunks(asset, args.output, times,
                                 [None if s is None else
                                  chunks(m, s, bounds=True, out=samples and samples.out(m.vertex_count))
                                  for m, s in zip(asset.meshes, asset.skins)],
                                 fps, samples=samples)
    print(f"wrote {args.output}: {times.size} frames of {sum(m.vertex_count for m, _ in skinned)} points "
          f"in {time.perf_counter() - start:.2f} s")
    return 0
