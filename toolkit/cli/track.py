"""``toolkit track``: two synchronized views (keypoints or marker videos) -> Euler tracks."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..conventions import DEFAULT_FPS, MAX_VIDEO_FPS, MIN_VIDEO_FPS
from ..errors import UsageError
from ..io import write_files_atomically

VIDEO_EXTENSIONS = (".mp4", ".avi", ".mov", ".mkv", ".webm")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("track", help="two orthogonal views (front, side) -> joint-angle tracks",
                       description="Triangulate the 2D joints of a front and a side view with a calibration, solve "
                                   "the canonical joints' Euler angles (from the canonical T-pose) at every frame, "
                                   "keep the keyframes, slerp them to --rate fps and write a track file for "
                                   "`toolkit convert --motion`.")
    p.add_argument("--front", type=Path, required=True,
                   help="front view: an OpenPose folder, a COCO-17 JSON file, or a marker video")
    p.add_argument("--side", type=Path, required=True, help="side view, the same kind")
    p.add_argument("--calibration", type=Path, required=True, help="schemas/calibration.schema.json")
    p.add_argument("-o", "--output", type=Path, required=True, help="tracks .csv or .json")
    p.add_argument("--keypoint-layout", choices=("body25", "coco18", "coco17"), default="body25")
    p.add_argument("--markers", type=Path, help="marker configuration for videos (schemas/markers.schema.json)")
    p.add_argument("--fps", type=float, help="frame rate of keypoint folders (videos carry their own; default 25)")
    p.add_argument("--rate", type=float, default=DEFAULT_FPS, help="output rate v, 24-30 (default 25)")
    p.add_argument("--keyframes", default="auto",
                   help="auto[:DEGREES] (default auto = 1 degree: the fewest frames that slerp back within "
                        "DEGREES of every solved rotation), all, or every:N")
    p.add_argument("--smooth", choices=("none", "savgol", "one-euro"), default="none",
                   help="filter the 3D joints over time before solving (Savitzky-Golay, or One-Euro)")
    p.add_argument("--keyframe-dir", type=Path, help="with videos: write the keyframes (front | side) as PNGs here")
    p.add_argument("--limits", type=Path,
                   help="joint limits to respect: a JSON {joint: {rx: [min, max], ...}} (degrees) or a Poser "
                        "figure (.cr2) whose channel limits apply")
    p.add_argument("--report", type=Path, help="write the quality report (JSON) here")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..capture.calibration import read_calibration
    from ..io.tracks import write_tracks
    from ..capture.pipeline import capture_tracks
    from ..capture.solve import read_limits

    if not MIN_VIDEO_FPS <= args.rate <= MAX_VIDEO_FPS:
        raise UsageError(f"--rate {args.rate:g} is outside {MIN_VIDEO_FPS:g}..{MAX_VIDEO_FPS:g}")
    cameras = read_calibration(args.calibration)
    layout = args.keypoint_layout
    video_inputs = args.front.suffix.lower() in VIDEO_EXTENSIONS or args.side.suffix.lower() in VIDEO_EXTENSIONS
    if video_inputs:
        from ..capture.markers import read_marker_video, read_marker_config

        config = read_marker_config(args.markers) if args.markers else None
        front, fps_front, layout = read_marker_video(args.front, config)
        side, fps_side, _ = read_marker_video(args.side, config)
        if abs(fps_front - fps_side) > 1e-3:
            raise UsageError(f"the views run at {fps_front:g} and {fps_side:g} fps; they must be synchronized")
        video_fps = fps_front
    else:
        from ..capture.keypoints import read_keypoints

        front = read_keypoints(args.front, layout)
        side = read_keypoints(args.side, layout)
        video_fps = args.fps or DEFAULT_FPS
    if front.shape[0] != side.shape[0]:
        raise UsageError(f"the front view has {front.shape[0]} frames and the side view {side.shape[0]}; "
                         f"they must be synchronized")
    limits = read_limits(args.limits) if args.limits else None
    result = capture_tracks(cameras, front, side, layout, video_fps=video_fps, fps=args.rate,
                            keyframe_mode=args.keyframes, smooth=args.smooth, limits=limits)
    write_tracks(result.tracks, args.output)
    if args.keyframe_dir and video_inputs:
        from ..capture.markers import write_keyframe_thumbnails

        write_keyframe_thumbnails(args.front, args.side, result.keyframes, args.keyframe_dir)
    if args.report:
        write_files_atomically({args.report: (json.dumps(result.report, indent=2) + "\n").encode()})
    rep = result.report["reprojection_px"]
    print(f"wrote {args.output}: {result.tracks.times.size} frames at {args.rate:g} fps from "
          f"{len(result.keyframes)} keyframes of {front.shape[0]}; reprojection median {rep['median']} px, "
          f"p95 {rep['p95']} px")
    if "warning" in result.report:
        print(f"warning: {result.report['warning']}")
    return 0
