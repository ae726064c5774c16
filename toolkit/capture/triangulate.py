"""3D keypoints from calibrated views: linear (DLT) triangulation and one-view completion."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ValidationError
from ..model.camera import Camera


@dataclass
class Triangulation:
    """3D keypoints and how well they agree with the two views."""

    points: np.ndarray        # (F, K, 3), NaN where not seen in both views
    error: np.ndarray         # (F, K) reprojection error in pixels (mean of the views), NaN where missing
    names: tuple[str, ...]


def triangulate(cameras: dict[str, Camera], front: np.ndarray, side: np.ndarray, names: tuple[str, ...],
                *, min_confidence: float = 0.05) -> Triangulation:
    """Linear (DLT) triangulation of keypoints seen in both views; works for pinhole and orthographic.

    Parameters
    ----------
    cameras : dict
        With ``front`` and ``side``.
    front, side : array_like, shape (F, K, 3)
        Pixel x, y and confidence per keypoint.
    """
    front = np.asarray(front, dtype=np.float64)
    side = np.asarray(side, dtype=np.float64)
    if front.shape != side.shape:
        raise ValidationError(f"the views have {front.shape[0]} and {side.shape[0]} frames (or different layouts); "
                              f"they must be synchronized")
    rows = np.concatenate([cameras["front"].equations(front[..., :2]), cameras["side"].equations(side[..., :2])],
                          axis=-2)                                                  # (F, K, 4, 4)
    _, _, vt = np.linalg.svd(rows)
    homogeneous = vt[..., -1, :]
    w = homogeneous[..., 3:4]
    with np.errstate(divide="ignore", invalid="ignore"):
        points = homogeneous[..., :3] / w
    seen = (front[..., 2] > min_confidence) & (side[..., 2] > min_confidence) & (np.abs(w[..., 0]) > 1e-12)
    points[~seen] = np.nan
    errors = []
    for cam, view in (("front", front), ("side", side)):
        reprojected = cameras[cam].project(np.nan_to_num(points))
        errors.append(np.linalg.norm(reprojected - view[..., :2], axis=-1))
    error = np.where(seen, (errors[0] + errors[1]) / 2, np.nan)
    return Triangulation(points=points, error=error, names=tuple(names))


#: Keypoint -> the keypoint it hangs from, for completing a joint seen in one view only (parents first).
KEYPOINT_PARENTS = {"LHip": "RHip", "RHip": "LHip", "LShoulder": "RShoulder", "RShoulder": "LShoulder",
                    "LElbow": "LShoulder", "RElbow": "RShoulder",
                    "LWrist": "LElbow", "RWrist": "RElbow", "LKnee": "LHip",
                    "RKnee": "RHip", "LAnkle": "LKnee", "RAnkle": "RKnee", "LBigToe": "LAnkle", "RBigToe": "RAnkle",
                    "LEar": "Nose", "REar": "Nose"}
_MIRROR = {n: ("R" + n[1:] if n[0] == "L" else "L" + n[1:]) for n in KEYPOINT_PARENTS}


def _ray(camera: Camera, pixel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Origin and unit direction of the world line that projects to ``pixel``."""
    if camera.model == "orthographic":
        local = np.array([(pixel[0] - camera.t[0]) / camera.scale, (pixel[1] - camera.t[1]) / camera.scale, 0.0])
        return camera.R.T @ local, camera.R.T @ np.array([0.0, 0.0, 1.0])
    import cv2

    undistorted = cv2.undistortPoints(pixel.reshape(1, 1, 2), camera.K,  # type: ignore[arg-type]  # None: no
                                      camera.dist).reshape(2)                # distortion, for cv2 too
    direction = camera.R.T @ np.array([undistorted[0], undistorted[1], 1.0])
    return -camera.R.T @ camera.t, direction / np.linalg.norm(direction)


def complete_one_view(tri: Triangulation, cameras: dict[str, Camera], front: np.ndarray, side: np.ndarray,
                      *, min_confidence: float = 0.05) -> tuple[np.ndarray, int]:
    """Joints seen in one view only, placed on that view's ray at their bone length from their parent.

    Bone lengths are the median over frames where both ends were triangulated (else the
    mirror side's). Of the two points at that distance, the one nearer the joint's position
    in the previous frame wins (at first, the one nearer the mirror joint's depth).
    Returns the completed points and how many joint-frames were completed.
    """
    names = tri.names
    points = tri.points.copy()
    index = {n: i for i, n in enumerate(names)}

    def position(name: str, f: int) -> np.ndarray:
        if name == "MidHip" and name not in index:
            return (points[f, index["LHip"]] + points[f, index["RHip"]]) / 2
        if name == "Neck" and name not in index:
            return (points[f, index["LShoulder"]] + points[f, index["RShoulder"]]) / 2
        return points[f, index[name]]

    lengths = {}
    for name, parent in KEYPOINT_PARENTS.items():
        if name in index and (parent in index or parent in ("MidHip", "Neck")):
            d = np.array([np.linalg.norm(position(name, f) - position(parent, f)) for f in range(points.shape[0])])
            d = d[np.isfinite(d)]
            if d.size:
                lengths[name] = float(np.median(d))
    completed = 0
    previous: dict[str, np.ndarray] = {}
    for f in range(points.shape[0]):
        for name, parent in KEYPOINT_PARENTS.items():
            if name not in index:
                continue
            k = index[name]
            if np.all(np.isfinite(points[f, k])):
                previous[name] = points[f, k]
                continue
            length = lengths.get(name, lengths.get(_MIRROR[name]))
            base = position(parent, f) if (parent in index or parent in ("MidHip", "Neck")) else None
            views = [(cameras[v], arr[f, k]) for v, arr in (("front", front), ("side", side))
                     if arr[f, k, 2] > min_confidence]
            if base is None or not np.all(np.isfinite(base)) or len(views) != 1:
                continue
            origin, direction = _ray(views[0][0], views[0][1][:2])
            if length is None:  # never seen whole (a far-side hip): as deep along the ray as its partner
                along = float((base - origin) @ direction)
                points[f, k] = previous[name] = origin + along * direction
                completed += 1
                continue
            # |origin + s d - base| = length
            w = origin - base
            b = float(w @ direction)
            disc = b * b - (float(w @ w) - length * length)
            s0 = -b
            if disc >= 0:
                candidates = [origin + (s0 - np.sqrt(disc)) * direction, origin + (s0 + np.sqrt(disc)) * direction]
            else:  # the ray passes farther than the bone length: take its nearest point
                candidates = [origin + s0 * direction]
            if name in previous:
                guide = previous[name]
            else:
                mirror = index.get(_MIRROR[name])
                guide = points[f, mirror] if mirror is not None and np.all(np.isfinite(points[f, mirror])) else base
            best = min(candidates, key=lambda c: float(np.linalg.norm(c - guide)))
            points[f, k] = best
            previous[name] = best
            completed += 1
    return points, completed
