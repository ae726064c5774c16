"""``toolkit detect``: videos of a person -> OpenPose-style 2D keypoint JSON per frame (BlazePose)."""
from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import UsageError
from ..io import write_files_atomically


def add_parser(sub: argparse._SubParsersAction) -> None:
    from ..capture.detectors import DEFAULT_DETECTOR, DETECTORS

    p = sub.add_parser("detect", help="videos of a person -> OpenPose-style keypoint JSON per frame",
                       description="Find the one person of each video with BlazePose (offline, CPU) and write "
                                   "DIR/<stem>/<stem>_000000000000_keypoints.json per frame "
                                   "(people[0].pose_keypoints_2d: x, y, confidence per keypoint), which OpenPose "
                                   "and Pose2Sim tools and `toolkit track` read.")
    p.add_argument("videos", nargs="+", type=Path, metavar="VIDEO")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="DIR", help="folder to write into")
    p.add_argument("--layout", choices=("body25", "blazepose33"), default="body25",
                   help="keypoints as OpenPose BODY_25 (default) or BlazePose's own 33 landmarks")
    p.add_argument("--detector", choices=tuple(DETECTORS), default=DEFAULT_DETECTOR,
                   help="for videos: BlazePose's full landmark model (default, in the mediapipe wheel) or its heavy "
                        "one (a third of the speed, the views' keypoints agree better: docs/capture.md; install "
                        "its model with `python -m toolkit.capture.detectors install blazepose-heavy`)")
    p.add_argument("--detect-fps", type=float, default=0.0,
                   help="detect faster videos at every k-th frame, k = floor(fps / this) (default 0: every frame)")
    p.add_argument("--flip-test", action="store_true",
                   help="run the detector on every frame and on its mirror image and average the pixels (flip "
                        "test-time augmentation): about twice the detector's time, better agreement between views")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..capture.detect import detect_videos, openpose_files

    stems = [v.stem for v in args.videos]
    if len(set(stems)) != len(stems):
        raise UsageError("two videos have the same name; their keypoint folders would collide")
    if args.output.exists() and not args.output.is_dir():
        raise UsageError("the output must be a folder", path=args.output)
    if args.detect_fps < 0:
        raise UsageError(f"--detect-fps must be positive (or 0 for every frame), not {args.detect_fps:g}")
    detections = detect_videos(list(args.videos), max_fps=args.detect_fps or None, flip_test=args.flip_test,
                               detector=args.detector)
    files = {}
    for detection in detections:
        files.update(openpose_files(detection, args.output, args.layout))
    for folder in {p.parent for p in files}:
        folder.mkdir(parents=True, exist_ok=True)
    write_files_atomically(files)
    for detection in detections:
        frames = detection.keypoints.shape[0]
        people = ""
        if detection.people > 1:
            people = (f"; {detection.people} people in view: followed the largest, "
                      f"{detection.dropped} frames with only someone else")
        print(f"{detection.path.name}: a person in {int(detection.found.sum())} of {frames} frames "
              f"({frames / max(detection.seconds, 1e-9):.1f} frames/s{people}"
              f"{', flip test: each frame and its mirror image' if detection.flip_test else ''}) -> "
              f"{args.output / detection.path.stem}")
    return 0
