"""Camera calibration files (``schemas/calibration.schema.json``) and the projection they define.

World = the toolkit's conventions (meters, +Y up, the subject facing +Z). ``R``, ``t``
map world to camera as in OpenCV (``x_cam = R X + t``; camera x right, y down, z forward).

- ``pinhole``: pixels = ``K (x_cam / z_cam)`` with OpenCV distortion ``dist``;
- ``orthographic``: pixels = ``scale * (R X)[:2] + t[:2]`` (``t`` holds the pixel of the
  world origin; the paper's idealized orthogonal setup).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import ReadError
from ..model.camera import Camera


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


def calibration_document(cameras: dict[str, Camera]) -> dict:
    """The JSON document of ``cameras`` (inverse of :func:`read_calibration`)."""
    views = {}
    for name, cam in cameras.items():
        view = {"model": cam.model, "size": list(cam.size), "R": cam.R.tolist(), "t": cam.t.tolist()}
        if cam.model == "pinhole":
            assert cam.K is not None and cam.dist is not None, "a pinhole camera has K and dist"
            view.update(K=cam.K.tolist(), dist=cam.dist.tolist())
        else:
            view["scale"] = cam.scale
        views[name] = view
    return {"world": "toolkit", "views": views}
