"""``toolkit inspect``: look at a skinned asset (its weights, skeleton, motion), on screen or off."""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..inspector import CAMERAS, COLORS, Inspector, has_display
from .convert import add_import_options, read_figure


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("inspect", help="render a skinned asset: weights, skeleton, motion (pyvista)",
                       description="Pose the mesh with the toolkit's LBS and render it with pyvista. Without a "
                                   "display everything renders off screen; without an output option a PNG is "
                                   "written next to the current folder.")
    p.add_argument("input", type=Path)
    p.add_argument("--motion", type=Path, help="tracks, pose or BVH to put on the figure first")
    p.add_argument("--clip", metavar="NAME", help="the input's clip to show (name or 0-based index; default the first)")
    when = p.add_mutually_exclusive_group()
    when.add_argument("--time", type=float, help="seconds into the clip (default 0)")
    when.add_argument("--frames", metavar="START:STOP:STEP", help="frame numbers, as a Python slice")
    p.add_argument("--color", choices=COLORS, help="color the mesh by weights, influences, weight error or groups")
    p.add_argument("--joint", help="the joint of --color weights")
    p.add_argument("--skeleton", action="store_true", help="bones as tubes, joints as spheres")
    p.add_argument("--labels", action="store_true", help="joint names (with --skeleton)")
    p.add_argument("--feet", action="store_true", help="ankle trajectories, contact frames and the ground")
    p.add_argument("--camera", choices=tuple(CAMERAS), default="front")
    p.add_argument("--window-size", default="640x720", help="WIDTHxHEIGHT in pixels (default 640x720)")
    p.add_argument("--screenshot", type=Path, metavar="PNG")
    p.add_argument("--contact-sheet", type=Path, metavar="PNG", help="frames x (front, side) grid")
    p.add_argument("--movie", type=Path, metavar="MP4|GIF")
    p.add_argument("--turntable", action="store_true", help="with --movie: orbit the camera once")
    p.add_argument("--fps", type=float, help="with --motion: the bake rate (24-30)")
    p.add_argument("--compensation", choices=("none", "paper", "foot-lock"))
    add_import_options(p)
    p.set_defaults(run=run)


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise UsageError(f"--window-size must be WIDTHxHEIGHT, got {text!r}") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192):
        raise UsageError(f"--window-size {text} is out of range (16..8192)")
    return w, h


def _times(ins: Inspector, frames: str | None) -> np.ndarray | None:
    if frames is None or ins.clip is None:
        return None
    try:
        parts = [int(x) if x else None for x in frames.split(":")]
        selected = np.arange(ins.clip.frame_count)[slice(*parts)]
    except (ValueError, TypeError):
        raise UsageError(f"--frames must be START:STOP:STEP, got {frames!r}") from None
    if selected.size == 0:
        raise UsageError(f"--frames {frames} selects no frame of {ins.clip.frame_count}")
    return ins.clip.times[selected]


def run(args: argparse.Namespace) -> int:
    asset = read_figure(args, libraries=("pyvista",))   # VTK takes 0.5-0.9 s to load: beside the read
    if args.motion is not None:
        from ..pipeline import apply_motion

        asset, _ = apply_motion(asset, args.motion, fps=args.fps, compensation=args.compensation)
    ins = Inspector(asset, clip=asset.clip_index(args.clip, path=args.input) if args.clip is not None and
                    args.motion is None else 0)
    size = _size(args.window_size)
    options = dict(color=args.color, joint=args.joint, skeleton=args.skeleton, labels=args.labels, feet=args.feet)
    times = _times(ins, args.frames)
    time = args.time if args.time is not None else (float(times[0]) if times is not None else None)
    wrote = []
    if args.contact_sheet:
        wrote.append(ins.contact_sheet(args.contact_sheet, times=times, **options))
    if args.movie:
        wrote.append(ins.movie(args.movie, times=times, camera=args.camera, turntable=args.turntable,
                               window_size=size, **options))
    if args.screenshot or not wrote and not has_display():
        target = args.screenshot or Path(f"{args.input.stem}-inspect.png")
        wrote.append(ins.screenshot(target, time=time, camera=args.camera, window_size=size, **options))
    if wrote:
        for path in wrote:
            print(f"wrote {path}")
        return 0
    plotter, _, _ = ins.interactive(time, camera=args.camera, window_size=size, **options)
    plotter.show()
    return 0
