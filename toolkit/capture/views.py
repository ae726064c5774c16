"""The views of a capture: where their keypoints come from, which camera each is, and their common frames.

A view is a video (the BlazePose detector, or ArUco / colored markers with a marker
configuration), a folder of OpenPose ``*_keypoints.json`` files, or a COCO-17 JSON file.
A view is named after its file (the video's stem, the folder's name without a trailing
``_json`` as Pose2Sim writes them) unless named explicitly, and matches the calibration's
camera of that name; when no view's name is a camera's and there are as many views as
cameras, they match in order.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UsageError
from ..model.camera import Camera
from .detect import VIDEO_EXTENSIONS, Detection


@dataclass
class View:
    """One view's keypoints and where they came from."""

    name: str
    path: Path
    keypoints: np.ndarray                  # (F, K, 3) pixel x, y, confidence
    layout: str
    fps: float | None = None               # None: keypoint files, which do not say
    size: tuple[int, int] | None = None    # frame width, height (videos)
    detection: Detection | None = None     # BlazePose's output, for videos run through the detector
    notes: list[str] = field(default_factory=list)


def view_name(path: Path) -> str:
    """The camera name a view's file implies: ``cam01.mp4`` -> ``cam01``, ``cam01_json/`` -> ``cam01``."""
    path = Path(path)
    if path.is_dir():
        name = path.name
        return name[:-5] if name.endswith("_json") and len(name) > 5 else name
    return path.stem


def parse_view_spec(spec: str) -> tuple[str | None, Path]:
    """``NAME=PATH`` or ``PATH``."""
    if "=" in spec and not Path(spec).exists():
        name, path = spec.split("=", 1)
        if name:
            return name, Path(path)
    return None, Path(spec)


def is_video(path: Path) -> bool:
    return Path(path).suffix.lower() in VIDEO_EXTENSIONS


def load_views(specs: list[tuple[str | None, Path]], *, layout: str = "body25", markers: dict | None = None,
               keypoint_fps: float | None = None, detect_fps: float | None = None,
               mirror_pass: bool = False, flip_test: bool = False, detector: str | None = None) -> list[View]:
    """Read or detect every view's keypoints (videos detected side by side on the machine's cores).

    ``detect_fps``: videos faster than this are detected every ``floor(fps / detect_fps)``-th frame.
    ``mirror_pass``: also detect each frame mirrored, for the 3D landmarks a single view is lifted from;
    ``flip_test``: the pixel keypoints too are the mean of both passes (see
    :func:`toolkit.capture.detect.detect_video`). ``detector``: which one (default ``blazepose-full``,
    see :mod:`toolkit.capture.detectors`).
    """
    from .detect import detect_videos, to_layout

    views: list[View | None] = [None] * len(specs)
    detect = [k for k, (_, p) in enumerate(specs) if is_video(p) and markers is None]
    if detect:
        if layout not in ("body25",):
            raise UsageError(f"the detector gives body25 keypoints; --keypoint-layout {layout} is for keypoint files")
        detections = detect_videos([specs[k][1] for k in detect], max_fps=detect_fps, mirror_pass=mirror_pass,
                                   flip_test=flip_test, detector=detector)
        for k, detection in zip(detect, detections):
            name, path = specs[k]
            views[k] = View(name or view_name(path), path, to_layout(detection.keypoints, "body25"), "body25",
                            fps=detection.fps, size=detection.size, detection=detection)
            if detection.stride > 1:
                views[k].notes.append(f"detected every {detection.stride}th frame of {detection.fps * detection.stride:g} "
                                      f"fps: {detection.fps:g} fps")
    for k, (name, path) in enumerate(specs):
        if views[k] is not None:
            continue
        if is_video(path):
            from .markers import read_marker_video

            keypoints, fps, video_layout = read_marker_video(path, markers)
            views[k] = View(name or view_name(path), path, keypoints, video_layout, fps=fps)
        else:
            from .keypoints import read_keypoints

            views[k] = View(name or view_name(path), path, read_keypoints(path, layout), layout, fps=keypoint_fps)
    return views  # type: ignore[return-value]


def match_cameras(names: list[str], cameras: dict[str, Camera], calibration: Path | str,
                  sources: list[Path] | None = None) -> tuple[list[str], list[str | None]]:
    """Each view's camera name: by name, else (no name matching at all, as many views as cameras) in order.

    Returns the camera names and, per view, a note when matched by order.

    Raises
    ------
    UsageError
        A view whose camera is not in the calibration, or two views of one camera.
    """
    available = ", ".join(cameras)
    notes: list[str | None] = [None] * len(names)
    if not any(n in cameras for n in names) and len(names) == len(cameras):
        notes = [f"matched to camera {c!r} by order (no camera is named {n!r})" for n, c in zip(names, cameras)]
        names = list(cameras)
    for k, name in enumerate(names):
        if name not in cameras:
            source = f" ({sources[k]})" if sources else ""
            raise UsageError(f"view {name!r}{source} has no camera of that name in the calibration "
                             f"(cameras: {available}); name the file after its camera or pass --view CAMERA=PATH",
                             path=calibration)
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise UsageError(f"two views are of camera {duplicates[0]!r}")
    return list(names), notes


def bind_cameras(views: list[View], cameras: dict[str, Camera], calibration: Path | str) -> list[Camera]:
    """Each view's camera (see :func:`match_cameras`); the views take their camera's name."""
    names, notes = match_cameras([v.name for v in views], cameras, calibration, [v.path for v in views])
    for view, name, note in zip(views, names, notes):
        view.name = name
        if note:
            view.notes.append(note)
    return [cameras[n] for n in names]


def fit_camera(camera: Camera, size: tuple[int, int] | None, where: str) -> tuple[Camera, str | None]:
    """``camera`` for frames of ``size`` (width, height), and a note when the sizes differ.

    Frames a few pixels smaller than the calibration's (a 1080-wide video of a 1088-wide
    sensor window) are its top-left part: the camera is kept as it is. Frames of the same
    aspect ratio but another size are the calibration's frames scaled: ``K`` is scaled.
    """
    if size is None or camera.model != "pinhole" or tuple(size) == tuple(camera.size):
        return camera, None
    (w, h), (cw, ch) = size, camera.size
    if abs(w - cw) <= 0.02 * cw and abs(h - ch) <= 0.02 * ch:
        return camera, (f"the video is {w}x{h}, the calibration {cw}x{ch}: pixel coordinates kept (the video taken "
                        f"as the calibration's frame less {cw - w} columns and {ch - h} rows)")
    sx, sy = w / cw, h / ch
    if abs(sx - sy) <= 0.01 * max(sx, sy):
        K = camera.K.copy()
        K[0] *= sx
        K[1] *= sy
        scaled = Camera(camera.name, camera.model, (int(w), int(h)), camera.R, camera.t, K=K, dist=camera.dist)
        return scaled, f"the video is {w}x{h}, the calibration {cw}x{ch}: the camera matrix scaled by {sx:.4g}"
    raise UsageError(f"the video is {w}x{h} pixels but its camera {camera.name!r} was calibrated for {cw}x{ch}",
                     path=where)


def common_span(views: list[View]) -> tuple[list[np.ndarray], str | None]:
    """The views' keypoints cut to their common frames (the shortest view's count), and a note when cut."""
    counts = [v.keypoints.shape[0] for v in views]
    count = min(counts)
    note = None
    if len(set(counts)) > 1:
        note = ("the views have " + ", ".join(f"{v.name}: {c}" for v, c in zip(views, counts)) +
                f" frames; the first {count} (their common span) are used")
    return [v.keypoints[:count] for v in views], note


def check_video_rates(paths: list[Path]) -> float | None:
    """The common frame rate of videos (None: no videos), read from their headers before any detection.

    Raises
    ------
    ReadError
        A video that cannot be opened.
    UsageError
        Frame rates that differ.
    """
    from .detect import open_video

    rates = {}
    for path in paths:
        capture, fps, _ = open_video(path)
        capture.release()
        rates[Path(path).name] = fps
    if len(set(round(r, 3) for r in rates.values())) > 1:
        listed = ", ".join(f"{n}: {r:g} fps" for n, r in rates.items())
        raise UsageError(f"the videos' frame rates differ ({listed}); they must be synchronized")
    return next(iter(rates.values()), None)


def check_rates(views: list[View]) -> float | None:
    """The views' common frame rate (None: none says one). Rates that differ are an error."""
    rates = {v.name: v.fps for v in views if v.fps is not None}
    if len(set(round(r, 3) for r in rates.values())) > 1:
        listed = ", ".join(f"{n}: {r:g} fps" for n, r in rates.items())
        raise UsageError(f"the views' frame rates differ ({listed}); they must be synchronized videos")
    return next(iter(rates.values()), None)
