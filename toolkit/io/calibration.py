"""Camera calibration files (``schemas/calibration.schema.json``) and the projection they define.

World = the toolkit's conventions (meters, +Y up, the subject facing +Z). ``R``, ``t``
map world to camera as in OpenCV (``x_cam = R X + t``; camera x right, y down, z forward).

- ``pinhole``: pixels = ``K (x_cam / z_cam)`` with OpenCV distortion ``dist``;
- ``orthographic``: pixels = ``scale * (R X)[:2] + t[:2]`` (``t`` holds the pixel of the
  world origin; the paper's idealized orthogonal setup).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ReadError


@dataclass(frozen=True)
class Camera:
    """One view's camera."""

    name: str
    model: str                 # "pinhole" or "orthographic"
    size: tuple[int, int]      # width, height in pixels
    R: np.ndarray              # (3, 3) world -> camera
    t: np.ndarray              # (3,)
    K: np.ndarray | None = None
    dist: np.ndarray | None = None
    scale: float | None = None

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixels (..., 2) of world points (..., 3)."""
        p = np.asarray(points, dtype=np.float64)
        cam = p @ self.R.T
        if self.model == "orthographic":
            return self.scale * cam[..., :2] + self.t[:2]
        cam = cam + self.t
        if self.dist is not None and np.any(self.dist):
            import cv2

            flat = cam.reshape(-1, 3)
            pixels, _ = cv2.projectPoints(flat, np.zeros(3), np.zeros(3), self.K, self.dist)
            return pixels.reshape(p.shape[:-1] + (2,))
        uvw = cam @ self.K.T
        return uvw[..., :2] / uvw[..., 2:3]

    def equations(self, pixels: np.ndarray) -> np.ndarray:
        """Two linear equations ``A @ [X, 1] = 0`` per pixel, shape (..., 2, 4), for triangulation."""
        uv = np.asarray(pixels, dtype=np.float64)
        if self.model == "orthographic":
            rows = np.zeros(uv.shape[:-1] + (2, 4))
            rows[..., 0, :3] = self.scale * self.R[0]
            rows[..., 1, :3] = self.scale * self.R[1]
            rows[..., 0, 3] = self.t[0] - uv[..., 0]
            rows[..., 1, 3] = self.t[1] - uv[..., 1]
            return rows
        if self.dist is not None and np.any(self.dist):
            import cv2

            flat = uv.reshape(-1, 1, 2)
            uv = cv2.undistortPoints(flat, self.K, self.dist, P=self.K).reshape(uv.shape)
        P = self.K @ np.hstack([self.R, self.t[:, None]])
        rows = np.empty(uv.shape[:-1] + (2, 4))
        rows[..., 0, :] = uv[..., 0, None] * P[2] - P[0]
        rows[..., 1, :] = uv[..., 1, None] * P[2] - P[1]
        return rows


def _matrix(value, shape: tuple[int, ...], path: Path, where: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ReadError(f"must be numbers of shape {shape}", path=path, where=where) from None
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise ReadError(f"must be finite numbers of shape {shape}, got {array.shape}", path=path, where=where)
    return array


def read_calibration(path: str | Path) -> dict[str, Camera]:
    """The cameras of a calibration file, by view name (``front``, ``side``, ...)."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ReadError(f"cannot read: {exc.strerror}", path=path) from exc
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ReadError(f"invalid JSON: {exc}", path=path) from exc
    if not isinstance(doc, dict) or doc.get("world", "toolkit") != "toolkit" or not isinstance(doc.get("views"), dict):
        raise ReadError('a calibration needs {"world": "toolkit", "views": {NAME: camera}}', path=path)
    cameras = {}
    for name, view in doc["views"].items():
        where = f"views.{name}"
        if not isinstance(view, dict):
            raise ReadError("a view must be an object", path=path, where=where)
        model = view.get("model")
        if model not in ("pinhole", "orthographic"):
            raise ReadError(f"model must be 'pinhole' or 'orthographic', got {model!r}", path=path, where=where)
        size = _matrix(view.get("size"), (2,), path, f"{where}.size")
        R = _matrix(view.get("R"), (3, 3), path, f"{where}.R")
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-4) or np.linalg.det(R) < 0:
            raise ReadError("R must be a rotation matrix (orthonormal, determinant +1)", path=path, where=f"{where}.R")
        t = _matrix(view.get("t"), (3,), path, f"{where}.t")
        if model == "pinhole":
            K = _matrix(view.get("K"), (3, 3), path, f"{where}.K")
            dist = np.asarray(view.get("dist", [0, 0, 0, 0, 0]), dtype=np.float64).reshape(-1)
            cameras[name] = Camera(name, model, (int(size[0]), int(size[1])), R, t, K=K, dist=dist)
        else:
            scale = view.get("scale")
            if not isinstance(scale, (int, float)) or scale <= 0:
                raise ReadError("an orthographic view needs a positive 'scale' (pixels per meter)", path=path,
                                where=f"{where}.scale")
            cameras[name] = Camera(name, model, (int(size[0]), int(size[1])), R, t, scale=float(scale))
    for needed in ("front", "side"):
        if needed not in cameras:
            raise ReadError(f"the calibration has no {needed!r} view", path=path, where="views")
    return cameras


#: Standard world-to-camera rotations of the paper's two views (OpenCV camera axes).
FRONT_R = np.array([[1.0, 0, 0], [0, -1, 0], [0, 0, -1]])   # at +Z looking back along -Z
SIDE_R = np.array([[0.0, 0, -1], [0, -1, 0], [-1, 0, 0]])   # at +X looking along -X


def calibration_document(cameras: dict[str, Camera]) -> dict:
    """The JSON document of ``cameras`` (inverse of :func:`read_calibration`)."""
    views = {}
    for name, cam in cameras.items():
        view = {"model": cam.model, "size": list(cam.size), "R": cam.R.tolist(), "t": cam.t.tolist()}
        if cam.model == "pinhole":
            view.update(K=cam.K.tolist(), dist=cam.dist.tolist())
        else:
            view["scale"] = cam.scale
        views[name] = view
    return {"world": "toolkit", "views": views}
