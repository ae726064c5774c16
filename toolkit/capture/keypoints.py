"""2D keypoints written by other detectors: OpenPose JSON folders (BODY_25, COCO-18) and COCO-17 JSON.

Keypoints are returned as an array (frames, K, 3) of pixel x, pixel y and confidence in
the layout's order, with confidence 0 where a joint (or the whole person) is missing.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import ReadError
from ..model.keypoints import LAYOUTS
from ..safety import load_json


def _people(doc: dict, path: Path, count: int) -> np.ndarray | None:
    people = doc.get("people") if isinstance(doc, dict) else None
    if not isinstance(people, list):
        raise ReadError("not an OpenPose keypoint file (no 'people' list)", path=path)
    if not people:
        return None
    values = people[0].get("pose_keypoints_2d") if isinstance(people[0], dict) else None
    try:
        array = np.asarray(values, dtype=np.float64).reshape(-1, 3)
    except (TypeError, ValueError):
        raise ReadError("pose_keypoints_2d must be x, y, confidence triples", path=path) from None
    if array.shape[0] != count:
        raise ReadError(f"{array.shape[0]} keypoints; the layout has {count} (check --keypoint-layout)", path=path)
    return array


def read_openpose(folder: str | Path, layout: str = "body25") -> np.ndarray:
    """Keypoints of every ``*_keypoints.json`` in ``folder`` (sorted by name), shape (frames, K, 3)."""
    folder = Path(folder)
    if layout not in ("body25", "coco18"):
        raise ReadError(f"OpenPose folders are body25 or coco18, not {layout!r}", path=folder)
    if not folder.is_dir():
        raise ReadError("no such folder of OpenPose keypoint files", path=folder)
    files = sorted(folder.glob("*_keypoints.json"))
    if not files:
        raise ReadError("no *_keypoints.json files", path=folder)
    count = len(LAYOUTS[layout])
    frames = np.zeros((len(files), count, 3))
    seen = 0
    for k, path in enumerate(files):
        doc = load_json(path, what="keypoint JSON")
        person = _people(doc, path, count)
        if person is not None:
            frames[k] = person
            seen += 1
    if seen == 0:
        raise ReadError(f"none of the {len(files)} keypoint files has a person in it", path=folder)
    return frames


def read_coco17(path: str | Path) -> np.ndarray:
    """Keypoints of an AlphaPose-style COCO-17 results file (one person per ``image_id``), (frames, 17, 3)."""
    path = Path(path)
    doc = load_json(path, what="keypoint JSON")
    if not isinstance(doc, list) or not doc:
        raise ReadError("a COCO-17 file is a non-empty list of {image_id, keypoints}", path=path)
    by_image: dict = {}
    for k, item in enumerate(doc):
        if not isinstance(item, dict) or "image_id" not in item or "keypoints" not in item:
            raise ReadError("each entry needs image_id and keypoints", path=path, where=f"entry {k}")
        score = item.get("score", 1.0)
        if not isinstance(score, (int, float)) or isinstance(score, bool):
            raise ReadError("score must be a number", path=path, where=f"entry {k}")
        score = float(score)
        if not isinstance(item["image_id"], (int, str)):
            raise ReadError("image_id must be a number or a string", path=path, where=f"entry {k}")
        if item["image_id"] not in by_image or score > by_image[item["image_id"]][0]:
            by_image[item["image_id"]] = (score, item["keypoints"])
    frames = []
    for image_id in sorted(by_image, key=lambda i: (str(type(i)), i)):
        try:
            frames.append(np.asarray(by_image[image_id][1], dtype=np.float64).reshape(17, 3))
        except (TypeError, ValueError):
            raise ReadError(f"keypoints of image {image_id!r} are not 17 x, y, score triples", path=path) from None
    return np.stack(frames)


def read_keypoints(source: str | Path, layout: str = "body25") -> np.ndarray:
    """A folder of OpenPose files or a COCO-17 JSON file (``layout="coco17"``).

    A keypoint with a NaN or infinite coordinate or confidence counts as missing (confidence 0);
    a source without any keypoint left is a ReadError.
    """
    source = Path(source)
    if layout == "coco17" or source.is_file():
        frames = read_coco17(source)
    else:
        frames = read_openpose(source, layout)
    bad = ~np.all(np.isfinite(frames), axis=-1)
    if np.any(bad):
        frames = frames.copy()
        frames[bad] = 0.0
    if not np.any(frames[..., 2] > 0):
        raise ReadError(f"no usable keypoint in {frames.shape[0]} frames (every one is missing, has confidence 0 "
                        f"or NaN values)", path=source)
    return frames


def write_openpose(folder: str | Path, keypoints: np.ndarray, *, prefix: str = "frame") -> None:
    """Write (frames, K, 3) keypoints as an OpenPose folder (one ``*_keypoints.json`` per frame)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for k, frame in enumerate(np.asarray(keypoints)):
        people = [] if not np.any(frame[:, 2] > 0) else [{"pose_keypoints_2d": [round(float(v), 4) for v in
                                                                                 frame.reshape(-1)]}]
        (folder / f"{prefix}_{k:06d}_keypoints.json").write_text(json.dumps({"version": 1.3, "people": people}))
