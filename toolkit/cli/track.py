"""``toolkit track``: synchronized calibrated views (videos or keypoints) -> Euler tracks."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..conventions import DEFAULT_FPS, MAX_VIDEO_FPS, MIN_VIDEO_FPS
from ..errors import UsageError
from ..io import write_files_atomically


#: ``--detect-fps`` of two or more views: a 60 fps video is detected at 30 fps (tracks are 24-30 fps). One view is
#: detected at every frame: on the Pose2Sim demo's 60 fps cam02 the lift's flexion is 9.7 degrees from the four
#: views' with every frame, 11.6 with every other one (docs/capture.md).
MULTI_VIEW_DETECT_FPS = 30.0


def add_parser(sub: argparse._SubParsersAction) -> None:
    from ..capture.detectors import ACCURATE_DETECTOR, AUTO, DEFAULT_DETECTOR, DETECTORS

    p = sub.add_parser("track", help="calibrated views (videos or keypoints of a person) -> joint-angle tracks",
                       description="Detect (videos) or read (keypoint files) the 2D joints of two or more "
                                   "synchronized calibrated views, triangulate them, solve the canonical joints' "
                                   "Euler angles (from the canonical T-pose) at every frame, keep the keyframes, "
                                   "slerp them to --rate fps and write a track file for `toolkit convert --motion`. One video alone is lifted from the detector's own "
                                   "3D landmarks (detected on each frame and its mirror image, averaged; with a calibration: on the pixels' rays, depths fitted to constant "
                                   "limb lengths; a single view cannot resolve depth, see the report's limitation).")
    p.add_argument("--front", type=Path, help="front view: a video, an OpenPose folder or a COCO-17 JSON file")
    p.add_argument("--side", type=Path, help="side view, the same kind")
    p.add_argument("--view", action="append", default=[], metavar="[CAMERA=]FILE_OR_DIR",
                   help="a view (repeat for each camera); named after its file (cam01.mp4, cam01_json/) to match "
                        "its calibration camera, else in order")
    p.add_argument("--calibration", type=Path,
                   help="the cameras: the toolkit's JSON (schemas/calibration.schema.json), a Pose2Sim/AniPose "
                        ".toml or a Qualisys .qca.txt")
    p.add_argument("-o", "--output", type=Path, required=True, help="tracks .csv or .json")
    p.add_argument("--points", type=Path, help="also write the triangulated keypoints as an OpenSim .trc file")
    p.add_argument("--constant-limbs", action="store_true",
                   help="write --points with each upper arm, forearm, thigh and shin at its median length over the "
                        "clip (directions kept; the report lists the frames more than 10%% off)")
    p.add_argument("--triangulation", choices=("optimize", "dlt"), default="optimize",
                   help="two or more views: optimize (default) solves the whole clip at once, the confidence-"
                        "weighted robust reprojection error with each limb's length constant and the motion smooth "
                        "as soft priors; dlt triangulates each joint and frame on its own. The report gives the "
                        "DLT's figures either way (limb_lengths_dlt, reprojection_px_dlt)")
    p.add_argument("--keypoint-layout", choices=("body25", "coco18", "coco17"), default="body25")
    p.add_argument("--markers", type=Path,
                   help="videos show markers, not a plain person: a marker configuration "
                        "(schemas/markers.schema.json), or 'aruco' for the default ArUco markers")
    p.add_argument("--fps", type=float, help="frame rate of keypoint folders (videos carry their own; default 25)")
    p.add_argument("--detector", choices=(AUTO, *DETECTORS), default=AUTO,
                   help=f"for videos: BlazePose's full landmark model ({DEFAULT_DETECTOR}, in the mediapipe wheel) or "
                        f"its heavy one ({ACCURATE_DETECTOR}: a third of the speed, the views' keypoints agree "
                        f"better, docs/capture.md; install its model with `python -m toolkit.capture.detectors "
                        f"install {ACCURATE_DETECTOR}`). Default {AUTO}: {ACCURATE_DETECTOR} with "
                        f"--refine-calibration when its model is installed, else {DEFAULT_DETECTOR}")
    p.add_argument("--detect-fps", type=float, default=None,
                   help="detect faster videos at every k-th frame, k = floor(fps / this) (0: every frame; default "
                        f"{MULTI_VIEW_DETECT_FPS:g} for two or more views, every frame for one view, whose lift "
                        "checks left and right and fits the limb lengths over time)")
    p.add_argument("--rate", type=float, default=DEFAULT_FPS, help="output rate v, 24-30 (default 25)")
    p.add_argument("--keyframes", default="auto",
                   help="auto[:DEGREES] (default auto = 1 degree: the fewest frames whose slerp keeps each "
                        "joint's rotation, as the bones are seen, within DEGREES of the per-frame solve that "
                        "'all' keeps at 95%% of the frames; with jittery keypoints that is most frames, see "
                        "--smooth and the report's keypoint_jitter_mm and hint), all, or every:N")
    p.add_argument("--smooth", choices=("none", "savgol", "one-euro"), default="none",
                   help="filter the 3D joints over time before solving (Savitzky-Golay, or One-Euro); "
                        "never implied: worth it when the report's keypoint_jitter_mm is above 3")
    p.add_argument("--refine-calibration", action="store_true",
                   help="refine the camera rotations from the subject's own keypoints over the clip (with "
                        "--detector auto, on BlazePose heavy's keypoints when its model is installed)")
    p.add_argument("--flip-test", action="store_true",
                   help="videos: run the detector on every frame and on its mirror image and average the "
                        "pixels (flip test-time augmentation): about twice the detector's time, better agreement "
                        "between the views")
    p.add_argument("--write-calibration", type=Path, metavar="OUT",
                   help="write the views' cameras (refined, with --refine-calibration) as .json or .toml")
    p.add_argument("--no-mirror-fix", action="store_true",
                   help="do not swap back views whose left and right the detector mirrored")
    p.add_argument("--keyframe-dir", type=Path, help="with videos: write the keyframes (views side by side) as PNGs")
    p.add_argument("--limits", type=Path,
                   help="joint limits to respect: a JSON {joint: {rx: [min, max], ...}} (degrees) or a Poser "
                        "figure (.cr2) whose channel limits apply")
    p.add_argument("--report", type=Path, help="write the quality report (JSON) here")
    p.set_defaults(run=run)


def _tracks_bytes(tracks, path: Path) -> bytes:
    from ..io.tracks import TRACK_EXTENSIONS, csv_text, json_text

    if path.suffix.lower() not in TRACK_EXTENSIONS:
        raise UsageError(f"unknown track format {path.suffix!r}; expected {', '.join(TRACK_EXTENSIONS)}", path=path)
    if tracks is None:
        return b""
    return (json_text(tracks) if path.suffix.lower() == ".json" else csv_text(tracks)).encode("utf-8")


def _specs(args: argparse.Namespace) -> list[tuple[str | None, Path]]:
    from ..capture.views import parse_view_spec

    specs: list[tuple[str | None, Path]] = []
    if args.front or args.side:
        if not (args.front and args.side):
            raise UsageError("--front and --side go together (or give each camera with --view)")
        specs += [("front", args.front), ("side", args.side)]
    specs += [parse_view_spec(v) for v in args.view]
    if not specs:
        raise UsageError("no views: give --front and --side, or --view for each camera")
    return specs


def run(args: argparse.Namespace) -> int:
    from ..capture.calibration import read_calibration, write_calibration
    from ..capture.detectors import DETECTORS, resolve_detector
    from ..capture.pipeline import capture_views
    from ..capture.solve import read_limits
    from ..capture.views import (bind_cameras, check_rates, check_video_rates, common_span, fit_camera, is_video,
                                 load_views, match_cameras, view_name)
    if not MIN_VIDEO_FPS <= args.rate <= MAX_VIDEO_FPS:
        raise UsageError(f"--rate {args.rate:g} is outside {MIN_VIDEO_FPS:g}..{MAX_VIDEO_FPS:g}")
    specs = _specs(args)
    _tracks_bytes(None, args.output)   # a wrong output name before any work
    cameras = read_calibration(args.calibration) if args.calibration else None
    if cameras is None and len(specs) > 1:
        raise UsageError("two or more views need --calibration (their cameras)")
    if cameras is not None and [n for n, _ in specs[:2]] == ["front", "side"] and not {"front", "side"} <= set(cameras):
        specs[:2] = [(None, specs[0][1]), (None, specs[1][1])]      # --front/--side named after their files then
    markers = None
    if args.markers:
        from ..capture.markers import default_marker_config, read_marker_config

        markers = default_marker_config() if str(args.markers) == "aruco" else read_marker_config(args.markers)
    limits = read_limits(args.limits) if args.limits else None
    # Every input error before the detector's work: videos that cannot be opened, rates that differ, views
    # without a camera.
    check_video_rates([p for _, p in specs if is_video(p)])
    if cameras is not None and len(specs) > 1:
        match_cameras([n or view_name(p) for n, p in specs], cameras, args.calibration, [p for _, p in specs])
    detect_fps = args.detect_fps if args.detect_fps is not None else (
        MULTI_VIEW_DETECT_FPS if len(specs) > 1 else 0.0)
    if detect_fps < 0:
        raise UsageError(f"--detect-fps must be positive (or 0 for every frame), not {detect_fps:g}")
    detector, detector_note = resolve_detector(args.detector, refine_calibration=args.refine_calibration)
    views = load_views(specs, layout=args.keypoint_layout, markers=markers, keypoint_fps=args.fps,
                        detect_fps=detect_fps or None, mirror_pass=len(specs) == 1,
                        flip_test=args.flip_test, detector=detector)
    video_fps = check_rates(views) or DEFAULT_FPS      # the keypoints' rate (a detected video's may be decimated)
    if len(views) == 1:
        return _run_one_view(args, views[0], cameras, video_fps, limits)
    view_cameras = bind_cameras(views, cameras, args.calibration)
    notes = []
    for k, view in enumerate(views):
        view_cameras[k], note = fit_camera(view_cameras[k], view.size, str(view.path))
        if note:
            view.notes.append(note)
    keypoints, span_note = common_span(views)
    if span_note:
        notes.append(span_note)
    if not any(view.detection is not None for view in views):
        detector_note = None                          # keypoint files: no detector ran
    if detector_note:
        notes.append(detector_note)
    layout = views[0].layout
    refined = None
    if args.refine_calibration:
        from ..capture.refine import refine_rotations

        view_cameras, refined = refine_rotations(view_cameras, keypoints, layout,
                                                 fix_mirrors=not args.no_mirror_fix)
    result = capture_views(view_cameras, keypoints, layout, video_fps=video_fps, fps=args.rate,
                           keyframe_mode=args.keyframes, smooth=args.smooth, limits=limits,
                           fix_mirrors=not args.no_mirror_fix, triangulation=args.triangulation)
    report = result.report
    for k, view in enumerate(views):
        entry = report["per_view"][k]
        entry.update(name=view.name, source=str(view.path), frames=int(view.keypoints.shape[0]))
        if view.size:
            entry["size"] = list(view.size)
        if view.detection is not None:
            entry.update(detector=DETECTORS[view.detection.detector].label,
                         frames_with_person=int(view.detection.found.sum()),
                         detector_fps=round(view.keypoints.shape[0] / max(view.detection.seconds, 1e-9), 1),
                         people_in_view=view.detection.people,
                         other_person_dropped=view.detection.dropped, flip_test=view.detection.flip_test)
        if view.notes:
            entry["notes"] = view.notes
        if refined is not None:
            entry["rotation_refined_deg"] = refined["rotation_deg"][k]
    report["video_fps"] = video_fps
    if refined is not None:
        report["refine_calibration"] = {k: v for k, v in refined.items() if k != "rotation_deg"}
    if notes:
        report["notes"] = notes
    files = _tracks_and_points(args, result, report,
                               f"as triangulated ({'optimized' if args.triangulation == 'optimize' else 'DLT'})")
    if args.write_calibration:
        files[args.write_calibration] = write_calibration(args.write_calibration,
                                                          {v.name: c for v, c in zip(views, view_cameras)})
    if args.report:
        files[args.report] = (json.dumps(report, indent=2) + "\n").encode()
    write_files_atomically(files)
    if args.keyframe_dir and all(v.size for v in views):
        from ..capture.markers import write_keyframe_thumbnails

        stride = views[0].detection.stride if views[0].detection is not None else 1   # keypoint -> video frame
        write_keyframe_thumbnails(views[0].path, views[1].path, result.keyframes * stride, args.keyframe_dir)
    rep = report["reprojection_px"]
    print(f"wrote {args.output}: {result.tracks.times.size} frames at {args.rate:g} fps from "
          f"{len(result.keyframes)} keyframes of {keypoints[0].shape[0]} ({len(views)} views at {video_fps:g} fps); "
          f"reprojection median {rep['median']} px, p95 {rep['p95']} px")
    if "warning" in report:
        print(f"warning: {report['warning']}")
    if "hint" in report:
        print(f"hint: {report['hint']}")
    if detector_note:
        print(f"note: {detector_note}")
    return 0


def _tracks_and_points(args, result, report: dict, measured: str) -> dict:
    """The tracks file and, with ``--points``, the TRC (limbs at their median lengths with
    ``--constant-limbs``), as ``{path: bytes}``; ``report`` gains ``limb_lengths`` and ``points_limbs``
    (``measured``: how the points were made, when they are written as they are)."""
    from ..capture.bones import constant_limb_lengths

    held, report["limb_lengths"] = constant_limb_lengths(result.points, result.names)
    report["points_limbs"] = "constant (median lengths)" if args.constant_limbs else measured
    files = {args.output: _tracks_bytes(result.tracks, args.output)}
    if args.points:
        from ..io.trc import MarkerTrajectories, trc_bytes

        points = held if args.constant_limbs else result.points
        files[args.points] = trc_bytes(MarkerTrajectories(result.names, points, result.points_fps),
                                       args.points.name)
    return files


def _run_one_view(args, view, cameras, video_fps, limits) -> int:
    """One video: BlazePose's own metric 3D landmarks lifted into tracks."""
    from ..capture.lift import lift_one_view

    if view.detection is None:
        raise UsageError("one view alone must be a video of a person (its detector gives the 3D landmarks); "
                         "keypoint files need two or more calibrated views")
    camera = None
    if cameras is not None:
        camera = cameras.get(view.name) or (next(iter(cameras.values())) if len(cameras) == 1 else None)
        if camera is None:
            raise UsageError(f"view {view.name!r} has no camera of that name in the calibration (cameras: "
                             f"{', '.join(cameras)})", path=args.calibration)
    result = lift_one_view(view.detection, camera, video_fps=video_fps, fps=args.rate, keyframe_mode=args.keyframes,
                           smooth=args.smooth, limits=limits)
    files = _tracks_and_points(args, result, result.report, "as lifted")
    if args.report:
        files[args.report] = (json.dumps(result.report, indent=2) + "\n").encode()
    write_files_atomically(files)
    print(f"wrote {args.output}: {result.tracks.times.size} frames at {args.rate:g} fps lifted from one view "
          f"({view.name}, {video_fps:g} fps); {result.report['limitation']}")
    return 0
