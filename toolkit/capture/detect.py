"""Markerless 2D (and metric 3D) body keypoints from ordinary video: BlazePose, offline, on the CPU.

The detector is MediaPipe's BlazePose (``mediapipe==0.10.14``, whose wheel ships the
``pose_detection`` and ``pose_landmark_full`` .tflite models, Apache-2.0), an optional
dependency: ``pip install "toolkit[video]"`` then ``pip install --no-deps mediapipe==0.10.14``
(``make`` does both; docs/capture.md says why it is two steps).

One person per video: MediaPipe's tracker follows the person it found from frame to frame
(the region of interest of a frame comes from the landmarks of the previous one) and the
person detector runs again only when the track is lost; a re-detection whose box lies more
than one body height away from the last tracked box is taken for someone else and dropped
(its frame counts as "no person").

Keypoints are pixels ``(x, y)`` of the video's frames and a confidence, BlazePose's
landmark visibility; the ``world`` landmarks are BlazePose's own metric 3D estimate
(meters, origin between the hips, axes of the camera: x right, y down, z away from it).
"""
from __future__ import annotations

import os
import time
from contextlib import contextmanager
from dataclasses import dataclass
from types import SimpleNamespace
from pathlib import Path

import numpy as np

from ..errors import MissingDependencyError, ReadError
from ..model.keypoints import LAYOUTS

#: How to install the detector, said in one line when it is missing.
INSTALL_HINT = ('video input needs the BlazePose detector: pip install "toolkit[video]" && '
                'pip install --no-deps mediapipe==0.10.14  (or: make install-video)')

#: Video file name endings the toolkit reads as videos.
VIDEO_EXTENSIONS = (".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v")

#: BODY_25 keypoint -> the BlazePose landmarks it is made of (the mean of several; none: not detected).
BODY25_FROM_BLAZEPOSE: dict[str, tuple[str, ...]] = {
    "Nose": ("Nose",), "Neck": ("LShoulder", "RShoulder"), "RShoulder": ("RShoulder",), "RElbow": ("RElbow",),
    "RWrist": ("RWrist",), "LShoulder": ("LShoulder",), "LElbow": ("LElbow",), "LWrist": ("LWrist",),
    "MidHip": ("LHip", "RHip"), "RHip": ("RHip",), "RKnee": ("RKnee",), "RAnkle": ("RAnkle",), "LHip": ("LHip",),
    "LKnee": ("LKnee",), "LAnkle": ("LAnkle",), "REye": ("REye",), "LEye": ("LEye",), "REar": ("REar",),
    "LEar": ("LEar",), "LBigToe": ("LFootIndex",), "LSmallToe": (), "LHeel": ("LHeel",), "RBigToe": ("RFootIndex",),
    "RSmallToe": (), "RHeel": ("RHeel",),
}


@dataclass
class Detection:
    """What the detector found in one video."""

    path: Path
    keypoints: np.ndarray      # (F, 33, 3) BlazePose: pixel x, pixel y, visibility; 0 where no person
    world: np.ndarray          # (F, 33, 3) metric landmarks, meters, hip-centred, camera axes; NaN where no person
    fps: float
    size: tuple[int, int]      # frame width, height in pixels
    seconds: float             # time spent detecting (decoding included)
    dropped: int = 0           # re-detections taken for another person
    stride: int = 1            # every stride-th frame of the video was detected (fps is the video's / stride)
    mirror_pass: bool = False  # world is the mean of each frame's and its horizontally mirrored copy's landmarks

    @property
    def found(self) -> np.ndarray:
        """(F,) frames with a person."""
        return np.any(self.keypoints[..., 2] > 0, axis=1)


def require_mediapipe():
    """The ``mediapipe`` module, or a :class:`MissingDependencyError` that says how to install it."""
    os.environ.setdefault("GLOG_minloglevel", "2")           # MediaPipe's C++ logging: errors only
    os.environ.setdefault("TF_CPP_MIN_LOG_LEVEL", "2")
    import warnings

    warnings.filterwarnings("ignore", message="SymbolDatabase.GetPrototype", category=UserWarning)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pose = _import_pose()
    except ImportError as exc:
        raise MissingDependencyError(f"{INSTALL_HINT} [{exc}]") from None
    return SimpleNamespace(solutions=SimpleNamespace(pose=pose))


def _import_pose():
    """``mediapipe.python.solutions.pose`` without running ``mediapipe/__init__.py``.

    The package's ``__init__`` imports every solution, their drawing helpers (matplotlib's
    pyplot) and the Tasks API: about half a CPU second, a tenth of a two-video run, for
    nothing pose needs. Lazy stand-ins take the places of ``mediapipe`` and its ``solutions``
    package: they load the submodules asked for (``mediapipe.solutions.hands``,
    ``mediapipe.tasks``, ``mediapipe.__version__``) on first use, so other code importing
    mediapipe in the same process still finds everything.
    """
    import importlib
    import importlib.util
    import sys
    import types

    if sys.modules.get("mediapipe.python.solutions.pose") is not None:
        return sys.modules["mediapipe.python.solutions.pose"]
    if "mediapipe" in sys.modules:                # already imported (or marked absent: None raises ImportError)
        import mediapipe.python.solutions.pose as pose

        return pose
    spec = importlib.util.find_spec("mediapipe")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("No module named 'mediapipe'")
    root = list(spec.submodule_search_locations)[0]

    def stand_in(name: str, folder: str, lazy: dict[str, str]) -> types.ModuleType:
        module = types.ModuleType(name)
        module.__path__ = [folder]
        module.__spec__ = importlib.util.spec_from_loader(name, None, is_package=True)
        module.__spec__.submodule_search_locations = [folder]

        def __getattr__(attribute: str):
            if attribute == "__version__":
                from importlib.metadata import version

                return version("mediapipe")
            if attribute.startswith("__"):
                raise AttributeError(attribute)
            try:
                return importlib.import_module(lazy.get(attribute, f"{name}.{attribute}"))
            except ModuleNotFoundError:
                raise AttributeError(f"module {name!r} has no attribute {attribute!r}") from None

        module.__getattr__ = __getattr__
        return module

    sys.modules["mediapipe"] = stand_in("mediapipe", root, {"solutions": "mediapipe.python.solutions",
                                                            "tasks": "mediapipe.tasks.python"})
    try:
        python = importlib.import_module("mediapipe.python")
        sys.modules["mediapipe.python.solutions"] = solutions = stand_in(
            "mediapipe.python.solutions", os.path.join(root, "python", "solutions"), {})
        python.solutions = solutions  # type: ignore[attr-defined]  # a stand-in module, filled in lazily
        return importlib.import_module("mediapipe.python.solutions.pose")
    except BaseException:
        for name in ("mediapipe", "mediapipe.python.solutions"):
            sys.modules.pop(name, None)
        raise


def open_video(path: str | Path):
    """An opened ``cv2.VideoCapture`` with its frame rate, frame count and size, or a ReadError naming the file."""
    import cv2

    path = Path(path)
    if not path.is_file():
        raise ReadError("no such video", path=path)
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise ReadError("cannot open this video (OpenCV cannot decode it)", path=path)
    fps = float(capture.get(cv2.CAP_PROP_FPS) or 0.0)
    size = (int(capture.get(cv2.CAP_PROP_FRAME_WIDTH)), int(capture.get(cv2.CAP_PROP_FRAME_HEIGHT)))
    if fps <= 0 or not np.isfinite(fps):
        capture.release()
        raise ReadError("the video does not say its frame rate", path=path)
    return capture, fps, size


def detect_video(path: str | Path, *, model_complexity: int = 1, min_confidence: float = 0.5,
                 max_fps: float | None = None, max_side: int = 960, mirror_pass: bool = False) -> Detection:
    """BlazePose keypoints of the one person in every frame of a video.

    With ``mirror_pass``, each frame is also detected mirrored left to right (a second tracker),
    and the metric 3D landmarks are the mean of both (:func:`merge_mirror_pass`): the depth a
    single view lifts from is then less the detector's bias, at twice the detector's time. The
    pixel keypoints stay the first pass's.

    With ``max_fps``, a faster video is detected every ``floor(fps / max_fps)``-th frame
    (a 60 fps video at 30 fps for tracks at 24-30 fps); the detection's ``fps`` says the rate.
    Frames larger than ``max_side`` pixels are scaled down for the detector (the keypoints are
    in the video's own pixels): on the demo's 1088x1920 views this changes the reprojection
    errors by a few tenths of a pixel and saves a sixth of the time.

    Raises
    ------
    ReadError
        The video cannot be opened or decoded, or no person is found in any frame.
    MissingDependencyError
        MediaPipe is not installed (the message says how to install it).
    """
    import cv2

    path = Path(path)
    capture, fps, size = open_video(path)
    stride = max(1, int(fps // max_fps)) if max_fps else 1
    mediapipe = require_mediapipe()
    started = time.perf_counter()
    keypoints, world = [], []
    mirrored_keypoints, mirrored_world = [], []
    dropped = 0
    last_box = None
    options = dict(static_image_mode=False, model_complexity=model_complexity, smooth_landmarks=False,
                   min_detection_confidence=min_confidence, min_tracking_confidence=min_confidence)
    with mediapipe.solutions.pose.Pose(**options) as pose, \
            (mediapipe.solutions.pose.Pose(**options) if mirror_pass else _no_pose()) as mirrored_pose:
        tracking = False
        index = -1
        while True:
            index += 1
            if index % stride:
                if not capture.grab():
                    break
                continue
            ok, image = capture.read()
            if not ok:
                break
            h, w = image.shape[:2]
            if max(h, w) > max_side:   # BlazePose looks at 224-256 px crops: a smaller frame is as good, and cheaper
                f = max_side / max(h, w)
                image = cv2.resize(image, (round(w * f), round(h * f)), interpolation=cv2.INTER_AREA)
            rgb = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
            result = pose.process(rgb)
            if mirrored_pose is not None:
                mirrored = mirrored_pose.process(np.ascontiguousarray(rgb[:, ::-1]))
                found = mirrored.pose_landmarks is not None
                mirrored_keypoints.append(np.array([(p.x * w, p.y * h, p.visibility) for p in
                                                    mirrored.pose_landmarks.landmark]) if found else np.zeros((33, 3)))
                mirrored_world.append(np.array([(p.x, p.y, p.z) for p in mirrored.pose_world_landmarks.landmark])
                                      if found else np.full((33, 3), np.nan))
            if result.pose_landmarks is None:
                keypoints.append(np.zeros((33, 3)))
                world.append(np.full((33, 3), np.nan))
                tracking = False
                continue
            px = np.array([(p.x * w, p.y * h, p.visibility) for p in result.pose_landmarks.landmark])
            box = np.concatenate([px[:, :2].min(axis=0), px[:, :2].max(axis=0)])
            if not tracking and last_box is not None:
                height = max(last_box[3] - last_box[1], 1.0)
                jump = np.linalg.norm((box[:2] + box[2:]) / 2 - (last_box[:2] + last_box[2:]) / 2)
                if jump > height:  # someone else: keep following the first person
                    keypoints.append(np.zeros((33, 3)))
                    world.append(np.full((33, 3), np.nan))
                    dropped += 1
                    continue
            tracking, last_box = True, box
            keypoints.append(px)
            world.append(np.array([(p.x, p.y, p.z) for p in result.pose_world_landmarks.landmark]))
    capture.release()
    seconds = time.perf_counter() - started
    if not keypoints:
        raise ReadError("the video has no frames OpenCV can decode", path=path)
    keypoints, world = np.stack(keypoints), np.stack(world)
    if mirror_pass:
        world = merge_mirror_pass(keypoints, world, np.stack(mirrored_keypoints), np.stack(mirrored_world), size[0])
    detection = Detection(path=path, keypoints=keypoints, world=world, fps=fps / stride, size=size,
                          seconds=seconds, dropped=dropped, stride=stride, mirror_pass=mirror_pass)
    if not detection.found.any():
        raise ReadError(f"no person found in any of its {len(keypoints)} frames", path=path)
    return detection


@contextmanager
def _no_pose():
    """Stands in for the mirrored pass's tracker when there is none."""
    yield None


def merge_mirror_pass(keypoints: np.ndarray, world: np.ndarray, mirrored_keypoints: np.ndarray,
                      mirrored_world: np.ndarray, width: float) -> np.ndarray:
    """The metric landmarks (F, 33, 3) averaged with those of the horizontally mirrored frames.

    ``keypoints`` (F, 33, 3) and ``world`` (F, 33, 3) are BlazePose's on the frames as they are
    (pixels and visibility; meters, camera axes); ``mirrored_keypoints`` and ``mirrored_world``
    its output on the same frames mirrored left to right, in the mirrored frame's pixels
    (``width`` pixels wide). The mirrored pass is turned back (x to ``width - x`` and to ``-x``,
    left and right swapped) and, frame by frame, its labels are put the way round whose pixels
    lie nearer the first pass's (either pass may have mirrored the body by itself). Frames where
    either pass found no person keep the first pass's landmarks.
    """
    from ..model.keypoints import mirror_order

    order = list(mirror_order("blazepose33"))
    back = np.asarray(mirrored_keypoints, dtype=np.float64)[:, order].copy()
    back[..., 0] = width - back[..., 0]
    back_world = np.asarray(mirrored_world, dtype=np.float64)[:, order].copy()
    back_world[..., 0] *= -1
    kept = np.median(np.linalg.norm(back[..., :2] - keypoints[..., :2], axis=-1), axis=1)
    swapped = np.median(np.linalg.norm(back[:, order, :2] - keypoints[..., :2], axis=-1), axis=1)
    flip = swapped < kept
    back_world[flip] = back_world[flip][:, order]
    both = np.any(keypoints[..., 2] > 0, axis=1) & np.any(back[..., 2] > 0, axis=1) \
        & np.all(np.isfinite(world), axis=(1, 2)) & np.all(np.isfinite(back_world), axis=(1, 2))
    out = np.array(world, dtype=np.float64, copy=True)
    out[both] = (out[both] + back_world[both]) / 2
    return out


def detect_videos(paths: list[Path], *, workers: int | None = None, **options) -> list[Detection]:
    """:func:`detect_video` of several videos, run side by side on the machine's cores (threads: MediaPipe
    and OpenCV's decoder release the GIL)."""
    from concurrent.futures import ThreadPoolExecutor

    for p in paths:                       # every input error before any work
        open_video(p)[0].release()
    require_mediapipe()
    workers = workers or min(len(paths), os.cpu_count() or 1)
    with _quiet_native_stderr():
        if workers <= 1 or len(paths) == 1:
            return [detect_video(p, **options) for p in paths]
        with ThreadPoolExecutor(max_workers=workers) as pool:
            return list(pool.map(lambda p: detect_video(p, **options), paths))


@contextmanager
def _quiet_native_stderr():
    """MediaPipe's C++ side logs model-loading chatter straight to file descriptor 2: silence it meanwhile."""
    import sys

    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):   # pytest's capture, an IDE: nothing to silence
        yield
        return
    sys.stderr.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def to_layout(keypoints: np.ndarray, layout: str = "body25") -> np.ndarray:
    """BlazePose keypoints (..., 33, C) in another layout (``body25`` or ``blazepose33``), shape (..., K, C).

    A keypoint made of several landmarks is their mean, with the smallest confidence; one
    BlazePose does not have (BODY_25's small toes) has confidence 0.
    """
    keypoints = np.asarray(keypoints, dtype=np.float64)
    if layout == "blazepose33":
        return keypoints.copy()
    if layout != "body25":
        raise ValueError(f"the detector writes body25 or blazepose33, not {layout!r}")
    index = {n: i for i, n in enumerate(LAYOUTS["blazepose33"])}
    out = np.zeros(keypoints.shape[:-2] + (len(LAYOUTS["body25"]), keypoints.shape[-1]))
    for k, name in enumerate(LAYOUTS["body25"]):
        parts = [index[p] for p in BODY25_FROM_BLAZEPOSE[name]]
        if not parts:
            continue
        out[..., k, :] = keypoints[..., parts, :].mean(axis=-2)
        if keypoints.shape[-1] > 2:
            out[..., k, 2] = keypoints[..., parts, 2].min(axis=-1)
    return out


def world_to_layout(world: np.ndarray, layout: str = "body25") -> np.ndarray:
    """BlazePose metric landmarks (..., 33, 3) in ``layout`` (NaN for keypoints BlazePose lacks)."""
    out = to_layout(np.concatenate([world, np.ones(world.shape[:-1] + (1,))], axis=-1), layout)
    points = out[..., :3]
    points[out[..., 3] == 0] = np.nan
    return points


def openpose_files(detection: Detection, folder: str | Path, layout: str = "body25") -> dict[Path, bytes]:
    """OpenPose-style JSON per frame, ``folder/<stem>/<stem>_000000000000_keypoints.json``, as bytes by path."""
    import json

    stem = detection.path.stem
    target = Path(folder) / stem
    values = to_layout(detection.keypoints, layout)
    files = {}
    for f, frame in enumerate(values):
        people = []
        if np.any(frame[:, 2] > 0):
            people = [{"person_id": [-1], "pose_keypoints_2d": [round(float(v), 3) for v in frame.reshape(-1)],
                       "face_keypoints_2d": [], "hand_left_keypoints_2d": [], "hand_right_keypoints_2d": [],
                       "pose_keypoints_3d": [], "face_keypoints_3d": [], "hand_left_keypoints_3d": [],
                       "hand_right_keypoints_3d": []}]
        files[target / f"{stem}_{f:012d}_keypoints.json"] = json.dumps({"version": 1.3, "people": people}).encode()
    return files
