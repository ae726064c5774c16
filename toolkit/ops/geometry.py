"""Mesh geometry helpers: normals, bounds, polygon triangulation."""
from __future__ import annotations

import numpy as np

from ..errors import ValidationError


def face_normals(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unnormalized triangle normals (length = twice the area), shape (F, 3)."""
    p = np.asarray(points, dtype=np.float64)
    f = np.asarray(faces)
    return np.cross(p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]])


def vertex_normals(points: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals, shape (V, 3).

    Vertices used by no face (or only by degenerate ones), and those whose
    normal overflows or is not finite, get ``(0, 1, 0)``.
    """
    p = np.asarray(points, dtype=np.float64)
    f = np.asarray(faces)
    with np.errstate(over="ignore", invalid="ignore"):  # huge or non-finite points: +Y, below
        fn = face_normals(p, f)
        if f.size and 0 <= f.min() and f.max() < len(p) and p.ndim == 2 and p.shape[1] == 3:
            # Each vertex's face normals summed in np.add.at's order (corner 0 of every face, then 1,
            # then 2), by one bincount per axis: the same sums bit for bit, without add.at's per-item cost.
            at = f.T.reshape(-1)
            normals = np.stack([np.bincount(at, weights=np.tile(fn[:, k], 3), minlength=len(p))
                                for k in range(3)], axis=1)
        else:  # no faces, or indices add.at wraps or refuses: its own way
            normals = np.zeros_like(p)
            for corner in range(3):
                np.add.at(normals, f[:, corner], fn)
    return unit_normals(normals, min_length=1e-20)


def unit_normals(normals: np.ndarray, *, min_length: float = 1e-12) -> np.ndarray:
    """Rows of ``normals`` (shape (N, 3)) scaled to unit length; rows shorter than ``min_length``,
    or whose length is not finite, become ``(0, 1, 0)``."""
    normals = np.asarray(normals, dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        length = np.linalg.norm(normals, axis=1, keepdims=True)
        usable = (length > min_length) & np.isfinite(length)
        return np.where(usable, normals / np.where(usable, length, 1.0), [0.0, 1.0, 0.0])


def triangulate_polygons(counts: np.ndarray,
                         indices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fan-triangulate polygons given as face sizes and a flat index list.

    Parameters
    ----------
    counts : array_like of int, shape (P,)
        Number of corners of each polygon (>= 3).
    indices : array_like of int, shape (sum(counts),)
        Corner vertex indices, polygon after polygon.

    Returns
    -------
    triangles : numpy.ndarray, shape (T, 3)
        Vertex indices.
    corners : numpy.ndarray, shape (T, 3)
        Positions of each triangle corner in ``indices`` (for face-varying
        attributes).
    polygon : numpy.ndarray, shape (T,)
        The polygon each triangle came from.
    """
    counts = np.asarray(counts, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    if np.any(counts < 3):
        bad = np.nonzero(counts < 3)[0]
        raise ValidationError(f"polygons {bad[:5].tolist()} ({bad.size} in all) have fewer than 3 corners")
    if counts.sum() != indices.size:
        raise ValidationError(f"face sizes add up to {int(counts.sum())} corners but {indices.size} "
                              f"indices were given")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    tris_per_poly = counts - 2
    polygon = np.repeat(np.arange(counts.size), tris_per_poly)
    k = np.arange(polygon.size) - np.repeat(np.cumsum(tris_per_poly) - tris_per_poly, tris_per_poly)
    base = starts[polygon]
    corners = np.stack([base, base + k + 1, base + k + 2], axis=1)
    return indices[corners], corners, polygon
