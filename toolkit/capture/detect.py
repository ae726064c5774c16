"""Markerless 2D (and metric 3D) body keypoints from ordinary video: BlazePose, offline, on the CPU.

The detector is MediaPipe's BlazePose (``mediapipe==0.10.14``, whose wheel ships the
``pose_detection`` and ``pose_landmark_full`` .tflite models, Apache-2.0), an optional
dependency: ``pip install "toolkit[video]"`` then ``pip install --no-deps mediapipe==0.10.14``
(``make`` does both; docs/capture.md says why it is two steps).

One person per video, the largest when first found, then the same one. MediaPipe's BlazePose
graph runs its person detector when it follows nobody and keeps the first person of the list
(the best score, not the largest: a smaller second person can come first), then follows that
person from frame to frame (the region of interest of a frame comes from the landmarks of the
previous one). We run the same graph cut in two at that choice (:class:`_BlazePose`, the
solution's own subgraphs and options, so a one-person video gives the solution's keypoints to
the bit): the person detector with everyone it finds, and the landmark model on the region we
choose. The choice (:class:`_Follower`) is simple:

- nobody followed yet: the largest person found (BlazePose's circle around the body);
- following: the previous frame's landmarks place the region, as in MediaPipe's own tracking,
  so a second person who walks in, or is larger for a few frames, changes nothing;
- the followed person lost (the landmark model's presence below ``min_confidence``): at the next
  detection, the person within one body size of where they were last seen and of 0.5-2 times
  their size, the closest; when only other people are found, that frame has no person
  (``Detection.dropped`` counts such frames) and we keep waiting for them.

The person detector also looks once a second of video while following, only to count the
people in view (``Detection.people``, the most in one frame), said by ``toolkit detect`` and in
the track report. Like MediaPipe's, the detector is made for a person who fills much of the
frame: people far smaller than the largest (a bystander in the background) are not found at all.

Keypoints are pixels ``(x, y)`` of the video's frames and a confidence, BlazePose's
landmark visibility; the ``world`` landmarks are BlazePose's own metric 3D estimate
(meters, origin between the hips, axes of the camera: x right, y down, z away from it).
"""
from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from types import SimpleNamespace
from pathlib import Path

import numpy as np

from ..errors import MissingDependencyError, ReadError, UsageError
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
    dropped: int = 0           # frames in which the person detector found only people other than the one followed
    people: int = 1            # the most people the person detector found in one frame (looked once a second)
    stride: int = 1            # every stride-th frame of the video was detected (fps is the video's / stride)
    mirror_pass: bool = False  # world is the mean of each frame's and its horizontally mirrored copy's landmarks
    flip_test: bool = False    # keypoints (pixels, visibility) too are that mean (:func:`merge_flip_test`)
    detector: str = "blazepose-full"  # which BlazePose landmark model (toolkit.capture.detectors)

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
                 max_fps: float | None = None, max_side: int = 960, mirror_pass: bool = False,
                 flip_test: bool = False, detector: str | None = None) -> Detection:
    """BlazePose keypoints of the one person followed in every frame of a video (see the module's docstring).

    ``detector`` (a name of :data:`toolkit.capture.detectors.DETECTORS`: ``blazepose-full``, ``blazepose-heavy``)
    chooses the landmark model, else ``model_complexity`` does (1 full, 2 heavy).

    With ``mirror_pass``, each frame is also detected mirrored left to right (a second tracker),
    and the metric 3D landmarks are the mean of both (:func:`merge_mirror_pass`): the depth a
    single view lifts from is then less the detector's bias, at twice the detector's time. The
    pixel keypoints stay the first pass's.

    With ``flip_test`` (flip test-time augmentation; implies the mirrored pass), the pixel
    keypoints and their visibilities are the mean of both passes as well
    (:func:`merge_flip_test`): two looks at each frame average down the detector's noise and
    the part of its bias that is not mirror-symmetric, so the views of a calibrated rig agree
    better (docs/capture.md has the figures), at about twice the detector's time. Frames where
    either pass found nobody keep the first pass's keypoints and landmarks.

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
        MediaPipe, or the chosen detector's model, is not installed (the message says how to install it).
    """
    import cv2

    from .detectors import DETECTORS, require_model

    if detector is None:
        detector = next((n for n, d in DETECTORS.items() if d.model_complexity == model_complexity), None)
        if detector is None:
            raise UsageError(f"model_complexity {model_complexity} is none of the detectors': "
                             f"{', '.join(f'{d.model_complexity} ({n})' for n, d in DETECTORS.items())}")
    model_complexity = require_model(detector).model_complexity
    path = Path(path)
    capture, fps, size = open_video(path)
    stride = max(1, int(fps // max_fps)) if max_fps else 1
    check_every = max(1, round(fps / stride))           # count the people in view once a second of video
    pose = _BlazePose(model_complexity, min_confidence)
    started = time.perf_counter()
    keypoints, world = [], []
    mirrored_pose: _BlazePose | None = None
    mirrored_keypoints, mirrored_world = [], []
    follower, mirrored_follower = _Follower(), _Follower()
    beside = None
    try:
        if mirror_pass or flip_test:   # a thread of its own, beside the first pass (MediaPipe's graphs release the GIL)
            mirrored_pose = _BlazePose(model_complexity, min_confidence)
            beside = ThreadPoolExecutor(1, thread_name_prefix="toolkit-mirror-pass")
        index = -1
        processed = 0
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
            count = processed % check_every == 0
            processed += 1
            pending = None
            if mirrored_pose is not None and beside is not None:
                pending = beside.submit(_follow, mirrored_pose, mirrored_follower, np.ascontiguousarray(rgb[:, ::-1]),
                                        (w, h), count)
            found = _follow(pose, follower, rgb, (w, h), count)
            if pending is not None:
                _append_frame(pending.result(), (w, h), mirrored_keypoints, mirrored_world)
            _append_frame(found, (w, h), keypoints, world)
    finally:
        if beside is not None:
            beside.shutdown(wait=True)
        capture.release()
        pose.close()
        if mirrored_pose is not None:
            mirrored_pose.close()
    seconds = time.perf_counter() - started
    if not keypoints:
        raise ReadError("the video has no frames OpenCV can decode", path=path)
    keypoints, world = np.stack(keypoints), np.stack(world)
    if flip_test:
        keypoints, world = merge_flip_test(keypoints, world, np.stack(mirrored_keypoints), np.stack(mirrored_world),
                                           size[0])
    elif mirror_pass:
        world = merge_mirror_pass(keypoints, world, np.stack(mirrored_keypoints), np.stack(mirrored_world), size[0])
    detection = Detection(path=path, keypoints=keypoints, world=world, fps=fps / stride, size=size,
                          seconds=seconds, dropped=follower.dropped, stride=stride,
                          mirror_pass=mirror_pass or flip_test, flip_test=flip_test, people=follower.people,
                          detector=detector)
    if not detection.found.any():
        raise ReadError(f"no person found in any of its {len(keypoints)} frames", path=path)
    return detection


def merge_mirror_pass(keypoints: np.ndarray, world: np.ndarray, mirrored_keypoints: np.ndarray,
                      mirrored_world: np.ndarray, width: float) -> np.ndarray:
    """The metric landmarks (F, 33, 3) averaged with those of the horizontally mirrored frames.

    ``keypoints`` (F, 33, 3) and ``world`` (F, 33, 3) are BlazePose's on the frames as they are
    (pixels and visibility; meters, camera axes); ``mirrored_keypoints`` and ``mirrored_world``
    its output on the same frames mirrored left to right, in the mirrored frame's pixels
    (``width`` pixels wide). The mirrored pass is turned back (x to ``width - x`` and to ``-x``,
    left and right swapped) and, frame by frame, its labels are put the way round whose pixels
    lie nearer the first pass's (either pass may have mirrored the body by itself). Frames where
    either pass found no person keep the first pass's landmarks. The world part of
    :func:`merge_flip_test`, to the bit.
    """
    return merge_flip_test(keypoints, world, mirrored_keypoints, mirrored_world, width)[1]


def merge_flip_test(keypoints: np.ndarray, world: np.ndarray, mirrored_keypoints: np.ndarray,
                    mirrored_world: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    """Flip test-time augmentation: keypoints (F, 33, 3) and metric landmarks (F, 33, 3), each the mean of
    the first pass's and the mirrored pass's turned back.

    The arguments are :func:`merge_mirror_pass`'s, and the pass is turned back and its labels put
    the same way round as there (x to ``width - x`` pixels and to ``-x`` meters, left and right
    swapped, then frame by frame whichever labelling lies nearer the first pass's pixels). Pixels
    (x, y) and visibilities are averaged, as the metric landmarks are (the same values as
    :func:`merge_mirror_pass`'s). Frames where either pass found no person (every visibility 0,
    or a landmark not finite) keep the first pass's keypoints and landmarks. Nothing is changed
    in place.
    """
    from ..model.keypoints import mirror_order

    order = list(mirror_order("blazepose33"))
    keypoints = np.asarray(keypoints, dtype=np.float64)
    back = np.asarray(mirrored_keypoints, dtype=np.float64)[:, order].copy()
    back[..., 0] = width - back[..., 0]
    back_world = np.asarray(mirrored_world, dtype=np.float64)[:, order].copy()
    back_world[..., 0] *= -1
    kept = np.median(np.linalg.norm(back[..., :2] - keypoints[..., :2], axis=-1), axis=1)
    swapped = np.median(np.linalg.norm(back[:, order, :2] - keypoints[..., :2], axis=-1), axis=1)
    flip = swapped < kept
    back_world[flip] = back_world[flip][:, order]
    back[flip] = back[flip][:, order]
    both = np.any(keypoints[..., 2] > 0, axis=1) & np.any(back[..., 2] > 0, axis=1) \
        & np.all(np.isfinite(world), axis=(1, 2)) & np.all(np.isfinite(back_world), axis=(1, 2))
    out = np.array(world, dtype=np.float64, copy=True)
    out[both] = (out[both] + back_world[both]) / 2
    points = keypoints.copy()
    points[both] = (points[both] + back[both]) / 2
    return points, out


# MediaPipe's own BlazePose graph (mediapipe/modules/pose_landmark/pose_landmark_cpu), cut in two at the place where
# it keeps the first person of the detector's list: the person detector with every person it finds, and the landmark
# model on the region of interest the caller gives (from the detector, or from the previous frame's landmarks). The
# subgraphs and options are the solution's (smoothing off, as detect_video always ran it), so on a video with one
# person the keypoints are the ones `solutions.pose.Pose` gives, to the bit.
_PEOPLE_GRAPH = """
input_stream: "image"
output_stream: "rois"
node { calculator: "PoseDetectionCpu" input_stream: "IMAGE:image" output_stream: "DETECTIONS:detections" }
node { calculator: "ImagePropertiesCalculator" input_stream: "IMAGE_CPU:image" output_stream: "SIZE:image_size" }
node { calculator: "AlignmentPointsRectsCalculator" input_stream: "DETECTIONS:detections"
       input_stream: "IMAGE_SIZE:image_size" output_stream: "NORM_RECTS:raw_rois"
       options { [mediapipe.DetectionsToRectsCalculatorOptions.ext] { rotation_vector_start_keypoint_index: 0
                 rotation_vector_end_keypoint_index: 1 rotation_vector_target_angle_degrees: 90 } } }
node { calculator: "RectTransformationCalculator" input_stream: "NORM_RECTS:raw_rois"
       input_stream: "IMAGE_SIZE:image_size" output_stream: "rois"
       options { [mediapipe.RectTransformationCalculatorOptions.ext] { scale_x: 1.25 scale_y: 1.25
                 square_long: true } } }
"""
_LANDMARK_GRAPH = """
input_stream: "image"
input_stream: "roi"
input_side_packet: "model_complexity"
input_side_packet: "enable_segmentation"
input_side_packet: "smooth_landmarks"
output_stream: "landmarks"
output_stream: "world"
output_stream: "next_roi"
node { calculator: "PoseLandmarkByRoiCpu" input_side_packet: "MODEL_COMPLEXITY:model_complexity"
       input_side_packet: "ENABLE_SEGMENTATION:enable_segmentation" input_stream: "IMAGE:image"
       input_stream: "ROI:roi" output_stream: "LANDMARKS:raw_landmarks"
       output_stream: "AUXILIARY_LANDMARKS:raw_aux" output_stream: "WORLD_LANDMARKS:raw_world" }
node { calculator: "ImagePropertiesCalculator" input_stream: "IMAGE_CPU:image" output_stream: "SIZE:image_size" }
node { calculator: "PoseLandmarkFiltering" input_side_packet: "ENABLE:smooth_landmarks"
       input_stream: "IMAGE_SIZE:image_size" input_stream: "NORM_LANDMARKS:raw_landmarks"
       input_stream: "AUX_NORM_LANDMARKS:raw_aux" input_stream: "WORLD_LANDMARKS:raw_world"
       output_stream: "FILTERED_NORM_LANDMARKS:landmarks" output_stream: "FILTERED_AUX_NORM_LANDMARKS:aux"
       output_stream: "FILTERED_WORLD_LANDMARKS:world" }
node { calculator: "PoseLandmarksToRoi" input_stream: "LANDMARKS:aux" input_stream: "IMAGE_SIZE:image_size"
       output_stream: "ROI:next_roi" }
"""


class _BlazePose:
    """BlazePose's person detector (every person) and its landmark model (one region), two MediaPipe graphs."""

    def __init__(self, model_complexity: int, min_confidence: float):
        require_mediapipe()
        from google.protobuf import text_format
        from mediapipe.framework import calculator_pb2
        from mediapipe.python.solution_base import SolutionBase

        def graph(text: str) -> calculator_pb2.CalculatorGraphConfig:
            return text_format.Parse(text, calculator_pb2.CalculatorGraphConfig())

        self._people = SolutionBase(graph_config=graph(_PEOPLE_GRAPH), outputs=["rois"], calculator_params={
            "posedetectioncpu__TensorsToDetectionsCalculator.min_score_thresh": min_confidence})
        try:
            self._landmarks = SolutionBase(
                graph_config=graph(_LANDMARK_GRAPH), outputs=["landmarks", "world", "next_roi"],
                side_inputs={"model_complexity": model_complexity, "enable_segmentation": False,
                             "smooth_landmarks": False},
                calculator_params={"poselandmarkbyroicpu__tensorstoposelandmarksandsegmentation__"
                                   "ThresholdingCalculator.threshold": min_confidence})
        except BaseException:
            self._people.close()
            raise

    def people(self, rgb: np.ndarray) -> list:
        """The regions of interest (``NormalizedRect``: centre between the hips, a square side of 1.25 times
        the circle around the body, its tilt) of everyone the person detector finds, its best first."""
        return list(self._people.process(rgb).rois or [])

    def landmarks(self, rgb: np.ndarray, roi) -> tuple[np.ndarray, np.ndarray, object] | None:
        """(33, 3) landmarks (x, y as fractions of the frame, visibility), (33, 3) metric landmarks and the
        region of the next frame, or None when the model finds no person in ``roi`` (or ``roi`` is None).

        Every frame goes through the graph, with or without a region, as in MediaPipe's own graph: its
        smoothing of the landmarks that place the next region starts again after a frame without a person.
        """
        out = self._landmarks.process({"image": rgb} if roi is None else {"image": rgb, "roi": roi})
        if roi is None or out.landmarks is None or out.world is None:
            return None
        px = np.array([(p.x, p.y, p.visibility) for p in out.landmarks.landmark])
        metric = np.array([(p.x, p.y, p.z) for p in out.world.landmark])
        return px, metric, out.next_roi

    def close(self) -> None:
        self._people.close()
        self._landmarks.close()


def _region(roi, frame: tuple[int, int]) -> np.ndarray:
    """A region of interest as pixels: centre x, centre y and body size (the circle around the body, its diameter)."""
    w, h = frame
    return np.array([roi.x_center * w, roi.y_center * h, roi.width * w / 1.25])


def _follow(pose: "_BlazePose", follower: "_Follower", rgb: np.ndarray, frame: tuple[int, int],
            count: bool) -> tuple[np.ndarray, np.ndarray] | None:
    """One frame of the followed person: (33, 3) landmarks (x, y as fractions of the frame, visibility) and
    (33, 3) metric ones, or None. The person detector runs when nobody is followed, and when ``count``."""
    roi = follower.roi
    if roi is None or count:
        roi = follower.choose(pose.people(rgb), frame)
    found = pose.landmarks(rgb, roi)
    if found is None:
        follower.lost()
        return None
    px, metric, next_roi = found
    follower.followed(next_roi, frame)
    return px, metric


def _append_frame(found: tuple[np.ndarray, np.ndarray] | None, frame: tuple[int, int], keypoints: list, world: list
                  ) -> None:
    """A frame of :func:`_follow` appended: landmarks in pixels and metric ones, or zeros and NaN (no person)."""
    if found is None:
        keypoints.append(np.zeros((33, 3)))
        world.append(np.full((33, 3), np.nan))
    else:
        keypoints.append(found[0] * [frame[0], frame[1], 1.0])
        world.append(found[1])


class _Follower:
    """Which of the people found is the one followed (see the module's docstring); counts what it saw."""

    def __init__(self):
        self.roi = None           # the next frame's region, from the followed person's landmarks
        self.last = None          # (3,) the followed person's last region: centre x, y and body size, pixels
        self.people = 0           # the most people the person detector found in one frame
        self.dropped = 0          # frames in which only someone else was found

    def choose(self, rois: list, frame: tuple[int, int]):
        """The region to run the landmark model on this frame (None: nobody to follow here)."""
        self.people = max(self.people, len(rois))
        if self.roi is not None:              # following: the detector only counts
            return self.roi
        if not rois:
            return None
        regions = np.array([_region(r, frame) for r in rois])
        if self.last is None:                 # the first person found: the largest
            return rois[int(np.argmax(regions[:, 2]))]
        distance = np.linalg.norm(regions[:, :2] - self.last[:2], axis=1)
        ratio = regions[:, 2] / self.last[2]
        same = (distance <= self.last[2]) & (ratio >= 0.5) & (ratio <= 2.0)
        if not same.any():                    # only someone else: keep waiting for the followed person
            self.dropped += 1
            return None
        return rois[int(np.argmin(np.where(same, distance, np.inf)))]

    def followed(self, next_roi, frame: tuple[int, int]) -> None:
        self.roi = next_roi
        self.last = _region(next_roi, frame)

    def lost(self) -> None:
        self.roi = None


def detect_videos(paths: list[Path], *, workers: int | None = None, **options) -> list[Detection]:
    """:func:`detect_video` of several videos, run side by side on the machine's cores (threads: MediaPipe
    and OpenCV's decoder release the GIL)."""
    for p in paths:                       # every input error before any work
        open_video(p)[0].release()
    require_mediapipe()
    if options.get("detector") is not None:
        from .detectors import require_model

        require_model(options["detector"])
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
