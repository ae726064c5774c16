"""Camera calibration files and the projection they define: the toolkit's JSON, Pose2Sim / AniPose TOML, Qualisys.

World = the toolkit's conventions (meters, +Y up). ``R``, ``t`` map world to camera as in
OpenCV (``x_cam = R X + t``; camera x right, y down, z forward).

- ``pinhole``: pixels = ``K (x_cam / z_cam)`` with OpenCV distortion ``dist``;
- ``orthographic``: pixels = ``scale * (R X)[:2] + t[:2]`` (``t`` holds the pixel of the
  world origin; the paper's idealized orthogonal setup).

Readers of other tools' files convert at this border: a Z-up world (Pose2Sim, Qualisys)
becomes Y-up by ``(x, y, z) -> (x, z, -y)``, millimeters become meters.
"""
from __future__ import annotations

import json
import math
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ..errors import ReadError, UsageError
from ..model.camera import Camera

#: Z-up world coordinates -> the toolkit's Y-up: (x, y, z) -> (x, z, -y).
Z_UP_TO_Y_UP = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])

#: The kinds :func:`read_calibration` understands, for error messages.
KINDS = "the toolkit's JSON, a Pose2Sim/AniPose .toml or a Qualisys .qca.txt"


def _matrix(value, shape: tuple[int, ...], path: Path, where: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ReadError(f"must be numbers of shape {shape}", path=path, where=where) from None
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise ReadError(f"must be finite numbers of shape {shape}, got {array.shape}", path=path, where=where)
    return array


def _check_rotation(R: np.ndarray, path: Path, where: str) -> None:
    with np.errstate(over="ignore", invalid="ignore"):   # huge entries: an overflow is simply not orthonormal
        orthonormal = bool(np.allclose(R @ R.T, np.eye(3), atol=1e-4)) and np.linalg.det(R) >= 0
    if not orthonormal:
        raise ReadError("the rotation must be orthonormal with determinant +1 (it is singular or a reflection)",
                        path=path, where=where)


def _check_intrinsics(K: np.ndarray, path: Path, where: str) -> None:
    if not (K[0, 0] > 0 and K[1, 1] > 0 and abs(K[2, 2] - 1) < 1e-9 and not np.any(K[2, :2])):
        raise ReadError("the camera matrix must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0",
                        path=path, where=where)


def from_z_up(R: np.ndarray, t: np.ndarray, *, meters_per_unit: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """World-to-camera ``R``, ``t`` of a Z-up world (in its units) as the toolkit's Y-up meters."""
    return R @ Z_UP_TO_Y_UP.T, np.asarray(t, dtype=np.float64) * meters_per_unit


def read_calibration(path: str | Path) -> dict[str, Camera]:
    """The cameras of a calibration file, by camera name (``front``, ``side``, ``cam01``, ...).

    The kind comes from the content: a Qualisys ``.qca.txt`` (XML), the toolkit's JSON
    (``schemas/calibration.schema.json``) or a Pose2Sim / AniPose ``.toml``.

    Raises
    ------
    ReadError
        Naming the file and the camera when the file is of no known kind or a camera is
        malformed (a singular rotation, a non-positive focal length, ...).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ReadError(f"cannot read: {exc.strerror}", path=path) from exc
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ReadError(f"not a calibration file (not UTF-8 text); expected {KINDS}", path=path) from None
    head = text.lstrip()[:1]
    if head == "<":
        cameras = _read_qualisys(text, path)
    elif head in ("{", "[") and path.suffix.lower() != ".toml":
        cameras = _read_toolkit_json(text, path)
    elif path.suffix.lower() == ".toml":
        cameras = _read_toml(text, path)
    else:
        raise ReadError(f"unknown kind of calibration file; expected {KINDS}", path=path)
    if not cameras:
        raise ReadError("the calibration has no cameras", path=path)
    return cameras


def _read_toolkit_json(text: str, path: Path) -> dict[str, Camera]:
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ReadError(f"invalid JSON: {exc}", path=path) from exc
    except RecursionError:
        raise ReadError("calibration JSON is nested too deeply", path=path) from None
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
        _check_rotation(R, path, f"{where}.R")
        t = _matrix(view.get("t"), (3,), path, f"{where}.t")
        if model == "pinhole":
            K = _matrix(view.get("K"), (3, 3), path, f"{where}.K")
            _check_intrinsics(K, path, f"{where}.K")
            try:
                dist = np.asarray(view.get("dist", [0, 0, 0, 0, 0]), dtype=np.float64).reshape(-1)
            except (TypeError, ValueError):
                raise ReadError("dist must be a list of numbers", path=path, where=f"{where}.dist") from None
            if dist.size not in (4, 5, 8, 12, 14) or not np.all(np.isfinite(dist)):
                raise ReadError("dist must be 4, 5, 8, 12 or 14 finite OpenCV coefficients", path=path,
                                where=f"{where}.dist")
            cameras[name] = Camera(name, model, (int(size[0]), int(size[1])), R, t, K=K, dist=dist)
        else:
            scale = view.get("scale")
            if not isinstance(scale, (int, float)) or not scale > 0 or not math.isfinite(scale):
                raise ReadError("an orthographic view needs a positive 'scale' (pixels per meter)", path=path,
                                where=f"{where}.scale")
            cameras[name] = Camera(name, model, (int(size[0]), int(size[1])), R, t, scale=float(scale))
    return cameras


def _read_toml(text: str, path: Path) -> dict[str, Camera]:
    """Pose2Sim / AniPose: one table per camera (``name``, ``size``, ``matrix``, ``distortions``,
    ``rotation`` as a Rodrigues vector, ``translation``), world Z-up, meters."""
    import cv2

    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ReadError(f"invalid TOML: {exc}", path=path) from exc
    cameras = {}
    for section, table in doc.items():
        if not isinstance(table, dict) or section == "metadata":
            continue
        where = f"[{section}]"
        missing = [k for k in ("size", "matrix", "rotation", "translation") if k not in table]
        if missing:
            raise ReadError(f"a camera table needs size, matrix, rotation and translation; missing "
                            f"{', '.join(missing)}", path=path, where=where)
        if table.get("fisheye", False):
            raise ReadError("fisheye cameras are not supported (pinhole with OpenCV distortion only)", path=path,
                            where=where)
        name = str(table.get("name", section))
        size = _matrix(table["size"], (2,), path, f"{where}.size")
        K = _matrix(table["matrix"], (3, 3), path, f"{where}.matrix")
        _check_intrinsics(K, path, f"{where}.matrix")
        try:
            dist = np.asarray(table.get("distortions", [0, 0, 0, 0]), dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise ReadError("distortions must be numbers", path=path, where=f"{where}.distortions") from None
        if dist.size not in (4, 5) or not np.all(np.isfinite(dist)):
            raise ReadError("distortions must be 4 or 5 finite numbers (k1, k2, p1, p2[, k3])", path=path,
                            where=f"{where}.distortions")
        rvec = _matrix(table["rotation"], (3,), path, f"{where}.rotation")
        t = _matrix(table["translation"], (3,), path, f"{where}.translation")
        R = cv2.Rodrigues(rvec)[0]
        R, t = from_z_up(R, t)
        if name in cameras:
            raise ReadError(f"two cameras are named {name!r}", path=path, where=where)
        cameras[name] = Camera(name, "pinhole", (int(round(size[0])), int(round(size[1]))), R, t, K=K,
                               dist=np.pad(dist, (0, 5 - dist.size)))
    if not cameras:
        raise ReadError("no camera tables (name, size, matrix, distortions, rotation, translation)", path=path)
    return cameras


def _read_qualisys(text: str, path: Path) -> dict[str, Camera]:
    """Qualisys ``.qca.txt``: per ``camera`` (``serial`` = name), ``fov_video`` (the image's pixel box on
    the sensor), ``intrinsic`` in 1/64-pixel sensor units, and ``transform``: the camera's position (mm)
    and orientation in a Z-up world. Converted as Pose2Sim's ``calib_qca_fun`` does (camera axes
    turned by 180 degrees about x to OpenCV's; distortion coefficients divided by 64 too)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ReadError(f"invalid XML: {exc}", path=path) from exc
    if root.tag != "calibration":
        raise ReadError(f"unknown kind of calibration file (XML whose root is <{root.tag}>); expected {KINDS}",
                        path=path)
    flip = np.diag([1.0, -1.0, -1.0])
    cameras = {}
    for k, cam in enumerate(root.findall("cameras/camera")):
        name = cam.get("serial") or f"camera{k + 1}"
        where = f"camera {name!r}"
        fov, intr, tf = cam.find("fov_video"), cam.find("intrinsic"), cam.find("transform")
        if fov is None or intr is None or tf is None:
            raise ReadError("a camera needs fov_video, intrinsic and transform elements", path=path, where=where)

        def number(element: ET.Element, key: str) -> float:
            try:
                value = float(element.get(key))
            except (TypeError, ValueError):
                raise ReadError(f"attribute {key!r} of <{element.tag}> must be a number", path=path,
                                where=where) from None
            if not math.isfinite(value):
                raise ReadError(f"attribute {key!r} of <{element.tag}> must be finite", path=path, where=where)
            return value

        left, top = number(fov, "left"), number(fov, "top")
        width = number(fov, "right") - left + 1
        height = number(fov, "bottom") - top + 1
        if width < 1 or height < 1:
            raise ReadError("fov_video is empty", path=path, where=where)
        K = np.array([[number(intr, "focalLengthU") / 64, 0, number(intr, "centerPointU") / 64 - left],
                      [0, number(intr, "focalLengthV") / 64, number(intr, "centerPointV") / 64 - top],
                      [0, 0, 1]])
        _check_intrinsics(K, path, f"{where}: intrinsic")
        dist = np.array([number(intr, "radialDistortion1"), number(intr, "radialDistortion2"),
                         number(intr, "tangentalDistortion1"), number(intr, "tangentalDistortion2"),
                         number(intr, "radialDistortion3")]) / 64
        rows = np.array([[number(tf, f"r{i}{j}") for j in (1, 2, 3)] for i in (1, 2, 3)])
        _check_rotation(rows, path, f"{where}: transform")
        position = np.array([number(tf, "x"), number(tf, "y"), number(tf, "z")])
        R = flip @ rows                          # world -> OpenCV camera, Z-up
        t = -R @ position
        R, t = from_z_up(R, t, meters_per_unit=0.001)
        if name in cameras:
            raise ReadError(f"two cameras are named {name!r}", path=path, where=where)
        cameras[name] = Camera(name, "pinhole", (int(round(width)), int(round(height))), R, t, K=K, dist=dist)
    if not cameras:
        raise ReadError("no <cameras><camera> elements", path=path)
    return cameras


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


def pose2sim_toml(cameras: dict[str, Camera]) -> str:
    """Pose2Sim's ``.toml`` text of pinhole ``cameras`` (world Z-up, meters; Rodrigues rotations)."""
    import cv2

    def numbers(values) -> str:
        return "[ " + ", ".join(repr(float(v)) for v in np.asarray(values).reshape(-1)) + "]"

    lines = []
    for name, cam in cameras.items():
        if cam.model != "pinhole":
            raise UsageError(f"camera {name!r} is orthographic; a .toml calibration holds pinhole cameras only")
        R = cam.R @ Z_UP_TO_Y_UP                # back to a Z-up world
        rvec = cv2.Rodrigues(R)[0].reshape(3)
        dist = np.asarray(cam.dist, dtype=np.float64).reshape(-1)
        key = "".join(c if c.isalnum() or c in "_-" else "_" for c in name) or "camera"
        lines += [f"[{key}]", f"name = {json.dumps(name)}", f"size = {numbers(cam.size)}",
                  "matrix = [ " + ", ".join(numbers(row) for row in cam.K) + "]",
                  f"distortions = {numbers(dist[:4] if dist.size < 5 or not dist[4] else dist[:5])}", f"rotation = {numbers(rvec)}",
                  f"translation = {numbers(cam.t)}", "fisheye = false", ""]
    lines += ["[metadata]", "adjusted = false", "error = 0.0", ""]
    return "\n".join(lines)


def write_calibration(path: str | Path, cameras: dict[str, Camera]) -> bytes:
    """The bytes of ``cameras`` as the toolkit's JSON, or as Pose2Sim TOML when ``path`` ends in ``.toml``."""
    if Path(path).suffix.lower() == ".toml":
        return pose2sim_toml(cameras).encode()
    return (json.dumps(calibration_document(cameras), indent=1) + "\n").encode()
