"""Draco-compressed mesh data (glTF's ``KHR_draco_mesh_compression``), decoded by DracoPy.

DracoPy (Google's Draco decoder) is optional: ``pip install "toolkit[draco]"``. Without it a file
that needs Draco is refused with an error that says so.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ReadError
from ..limits import check_limit

#: The glTF extension name.
EXTENSION = "KHR_draco_mesh_compression"
#: What to install for it.
INSTALL_HINT = 'pip install "toolkit[draco]"'


def _module() -> Any:
    """DracoPy, or ``None`` when it is not installed."""
    try:
        import DracoPy
    except ImportError:
        return None
    return DracoPy


def available() -> bool:
    """Whether Draco-compressed primitives can be decoded here (DracoPy is importable)."""
    return _module() is not None


def missing_error(path: Path | str, where: str) -> ReadError:
    """The error for a file that needs Draco when DracoPy is not installed."""
    return ReadError(f"the file is Draco-compressed ({EXTENSION}) and decoding it needs DracoPy, which is not "
                     f"installed: {INSTALL_HINT}", path=path, where=where)


@dataclass(frozen=True)
class DracoMesh:
    """One decoded Draco mesh: ``faces`` (F, 3) int64 point indices, and each attribute's per-point values
    (N, components) in the type Draco stored them, by the attribute's Draco unique id."""

    faces: np.ndarray
    point_count: int
    attributes: dict[int, np.ndarray]


def _varint(data: bytes, at: int) -> tuple[int, int]:
    value = shift = 0
    while True:
        if at >= len(data) or shift > 35:
            raise ValueError("truncated")
        byte = data[at]
        value |= (byte & 0x7F) << shift
        at, shift = at + 1, shift + 7
        if not byte & 0x80:
            return value, at


def header_counts(data: bytes) -> tuple[int, int, int, int] | None:
    """From a Draco 2.2 bitstream's header (the version every encoder since Draco 1.3 writes): its encoder
    type (0 point cloud, 1 mesh), method (0 sequential, 1 edgebreaker), and for a mesh its triangle count
    and its vertex count (sequential: the points; edgebreaker: the connectivity's vertices, at most the
    points). ``None`` for another version, whose layout this does not read (the decoder still checks it).

    Read before decoding, so the counts meet the accessors' (and the limits) before the decoder allocates.
    """
    if len(data) < 11 or data[:5] != b"DRACO":
        raise ValueError("no DRACO magic")
    if (data[5], data[6]) != (2, 2):
        return None
    encoder_type, method, at = data[7], data[8], 11
    if data[10] & 0x80:  # the metadata flag: the metadata comes before the connectivity, not read here
        return None
    if encoder_type != 1:
        return encoder_type, method, 0, 0
    if method == 0:
        faces, at = _varint(data, at)
        vertices, at = _varint(data, at)
    else:
        vertices, at = _varint(data, at + 1)  # after the traversal decoder's type
        faces, at = _varint(data, at)
    return encoder_type, method, faces, vertices


def decode(data: bytes, path: Path | str, where: str, *, points: int, faces: int | None) -> DracoMesh:
    """Decode one Draco mesh buffer; anything the decoder refuses is a :class:`ReadError` at ``where``.

    ``points`` is the vertex count the accessors declare (already within the limits), ``faces`` the
    triangle count of the indices accessor (``None``: no indices accessor); a header that promises more is
    refused before decoding.
    """
    draco = _module()
    if draco is None:
        raise missing_error(path, where)
    data = bytes(data)
    try:
        header = header_counts(data)
    except ValueError:
        raise ReadError("the Draco buffer does not decode (no valid Draco header)", path=path, where=where) from None
    if header is not None:
        encoder_type, method, count, vertices = header
        if encoder_type != 1:
            raise ReadError("the Draco buffer holds a point cloud, not a triangle mesh", path=path, where=where)
        if faces is not None and count != faces:
            raise ReadError(f"the Draco header declares {count} triangles, the indices accessor {faces}",
                            path=path, where=where)
        check_limit("vertices", count, "triangles in the Draco header", path=path, where=where)
        if (vertices != points) if method == 0 else (vertices > points):
            raise ReadError(f"the Draco header declares {vertices} vertices, the accessors {points}",
                            path=path, where=where)
    try:
        mesh = draco.decode(data)
    except Exception as exc:  # DracoPy raises ValueError, FileTypeException or others on bad bytes
        detail = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
        raise ReadError(f"the Draco buffer does not decode ({detail})", path=path, where=where) from None
    triangles = getattr(mesh, "faces", None)
    if triangles is None or not isinstance(mesh, draco.DracoMesh):
        raise ReadError("the Draco buffer holds a point cloud, not a triangle mesh", path=path, where=where)
    triangles = np.asarray(triangles).reshape(-1, 3).astype(np.int64)
    attributes: dict[int, np.ndarray] = {}
    point_count = 0
    for info in mesh.attributes:
        if info.get("data") is None:
            continue
        values = np.asarray(info["data"])
        values = values.reshape(values.shape[0], -1)
        attributes[int(info["unique_id"])] = values
        point_count = max(point_count, values.shape[0])
    if triangles.size and (triangles.min() < 0 or triangles.max() >= point_count):
        raise ReadError(f"the Draco faces reach point {int(triangles.max())} of {point_count}", path=path, where=where)
    return DracoMesh(faces=triangles, point_count=point_count, attributes=attributes)
