"""Marker videos: ArUco markers at the joints, found by OpenCV, as keypoints.

A marker configuration (``schemas/markers.schema.json``) maps ArUco ids of a dictionary
(``DICT_4X4_50`` by default) to BODY_25 keypoint names; the default maps id k to the k-th
BODY_25 keypoint. A marker's centre (the mean of its corners) is the keypoint; a marker
not found in a frame has confidence 0 (the gap is filled later).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import ReadError
from ..model.keypoints import LAYOUTS


def read_marker_config(path: str | Path) -> dict:
    """A marker configuration: ``{"dictionary": ..., "markers": {ID: keypoint}}`` for ArUco, or
    ``{"blobs": {keypoint: [[h, s, v], [h, s, v]]}}`` for colored blobs (OpenCV HSV ranges, 0-179/255/255)."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ReadError(f"invalid marker configuration: {exc}", path=path) from exc
    names = LAYOUTS["body25"]
    if isinstance(doc, dict) and isinstance(doc.get("blobs"), dict):
        blobs = {}
        for name, bounds in doc["blobs"].items():
            if name not in names:
                raise ReadError(f"blob {name!r} is not a BODY_25 keypoint", path=path)
            try:
                low, high = (np.asarray(b, dtype=np.uint8) for b in bounds)
                assert low.shape == high.shape == (3,)
            except (TypeError, ValueError, AssertionError):
                raise ReadError(f"blob {name!r} needs [[h, s, v], [h, s, v]] bounds", path=path) from None
            blobs[name] = (low, high)
        return {"blobs": blobs}
    markers = doc.get("markers") if isinstance(doc, dict) else None
    if not isinstance(markers, dict) or not markers:
        raise ReadError('a marker configuration needs "markers": {ID: keypoint name} or "blobs"', path=path)
    for marker_id, name in markers.items():
        if name not in names:
            raise ReadError(f"marker {marker_id}: {name!r} is not a BODY_25 keypoint", path=path)
    return {"dictionary": doc.get("dictionary", "DICT_4X4_50"), "markers": {int(k): v for k, v in markers.items()}}


def default_marker_config() -> dict:
    return {"dictionary": "DICT_4X4_50", "markers": {k: n for k, n in enumerate(LAYOUTS["body25"])}}


def _dictionary(name: str):
    import cv2

    try:
        return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))
    except AttributeError:
        raise ReadError(f"unknown ArUco dictionary {name!r}") from None


def detect_blobs(image: np.ndarray, config: dict) -> np.ndarray:
    """Keypoints (25, 3) from colored blobs: the centroid of each color's largest region."""
    import cv2

    names = LAYOUTS["body25"]
    out = np.zeros((len(names), 3))
    hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
    for name, (low, high) in config["blobs"].items():
        mask = cv2.inRange(hsv, low, high)
        count, labels, stats, centroids = cv2.connectedComponentsWithStats(mask)
        if count > 1:
            biggest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
            if stats[biggest, cv2.CC_STAT_AREA] >= 4:
                out[names.index(name)] = (*centroids[biggest], 1.0)
    return out


def detect_markers(image: np.ndarray, config: dict, detector=None) -> np.ndarray:
    """Keypoints (25, 3) of one frame (BODY_25 order; confidence 1 where the marker was found)."""
    import cv2

    if "blobs" in config:
        return detect_blobs(image, config)
    if detector is None:
        detector = cv2.aruco.ArucoDetector(_dictionary(config["dictionary"]), cv2.aruco.DetectorParameters())
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    corners, ids, _ = detector.detectMarkers(gray)
    names = LAYOUTS["body25"]
    out = np.zeros((len(names), 3))
    if ids is not None:
        for c, marker_id in zip(corners, ids.reshape(-1)):
            name = config["markers"].get(int(marker_id))
            if name is not None:
                out[names.index(name)] = (*c.reshape(4, 2).mean(axis=0), 1.0)
    return out


def read_marker_video(path: str | Path, config: dict | None = None) -> tuple[np.ndarray, float, str]:
    """Keypoints (frames, 25, 3) of a marker video, its frame rate, and the layout ("body25")."""
    import cv2

    path = Path(path)
    if not path.is_file():
        raise ReadError("no such video", path=path)
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        raise ReadError("OpenCV cannot open this video", path=path)
    config = config or default_marker_config()
    detector = None if "blobs" in config else cv2.aruco.ArucoDetector(_dictionary(config["dictionary"]),
                                                                       cv2.aruco.DetectorParameters())
    fps = float(capture.get(cv2.CAP_PROP_FPS) or 0.0)
    frames = []
    while True:
        ok, image = capture.read()
        if not ok:
            break
        frames.append(detect_markers(image, config, detector))
    capture.release()
    if not frames:
        raise ReadError("the video has no frames OpenCV can decode", path=path)
    if fps <= 0:
        raise ReadError("the video does not say its frame rate", path=path)
    return np.stack(frames), fps, "body25"


def write_marker_video(path: str | Path, pixels: np.ndarray, visible: np.ndarray, size: tuple[int, int],
                       fps: float, *, marker_pixels: int = 22, config: dict | None = None) -> None:
    """Render ArUco markers at keypoint pixels (frames, 25, 2) on a white background, as an MP4."""
    import cv2

    config = config or default_marker_config()
    dictionary = _dictionary(config["dictionary"])
    by_name = {name: marker_id for marker_id, name in config["markers"].items()}
    names = LAYOUTS["body25"]
    tiles = {}
    for name, marker_id in by_name.items():
        tile = cv2.aruco.generateImageMarker(dictionary, marker_id, marker_pixels)
        tiles[name] = cv2.copyMakeBorder(tile, 3, 3, 3, 3, cv2.BORDER_CONSTANT, value=255)
    fourcc = cv2.VideoWriter_fourcc(*"mp4v")  # type: ignore[attr-defined]  # missing from cv2's stubs
    writer = cv2.VideoWriter(str(path), fourcc, fps, size)
    if not writer.isOpened():
        raise ReadError("OpenCV cannot write this video", path=path)
    half = (marker_pixels + 6) // 2
    for f in range(pixels.shape[0]):
        image = np.full((size[1], size[0]), 255, np.uint8)
        for k, name in enumerate(names):
            if name not in tiles or not visible[f, k]:
                continue
            x, y = np.round(pixels[f, k]).astype(int)
            y0, x0 = y - half, x - half
            if 0 <= y0 and 0 <= x0 and y0 + 2 * half <= size[1] and x0 + 2 * half <= size[0]:
                image[y0:y0 + 2 * half, x0:x0 + 2 * half] = tiles[name]
        writer.write(cv2.cvtColor(image, cv2.COLOR_GRAY2BGR))
    writer.release()


def write_keyframe_thumbnails(front: str | Path, side: str | Path, keyframes: np.ndarray, folder: str | Path,
                              *, height: int = 240) -> list[Path]:
    """The chosen keyframes of two videos, side by side (front | side), as PNGs for review."""
    import cv2

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    wanted = set(int(k) for k in keyframes)
    captures = [cv2.VideoCapture(str(front)), cv2.VideoCapture(str(side))]
    written = []
    index = 0
    while wanted:
        frames = [c.read() for c in captures]
        if not all(ok for ok, _ in frames):
            break
        if index in wanted:
            tiles = [cv2.resize(img, (int(img.shape[1] * height / img.shape[0]), height)) for _, img in frames]
            path = folder / f"keyframe_{index:06d}.png"
            cv2.imwrite(str(path), np.hstack(tiles))
            written.append(path)
            wanted.discard(index)
        index += 1
    for c in captures:
        c.release()
    return written
