"""Skin-weight operations: merge repeated joints, limit influences, normalize."""
from __future__ import annotations

import numpy as np

from ..errors import ValidationError
from ..model import Skin


def compact_influences(skin: Skin, max_influences: int | None = None, *,
                       normalize: bool = True) -> Skin:
    """Sorted, de-duplicated influences, at most ``max_influences`` per vertex.

    Repeated joints on a vertex are merged (weights added), zero and negative
    weights dropped, the largest ``max_influences`` kept, sorted by weight
    (largest first), and unused slots filled with joint 0 weight 0.

    Parameters
    ----------
    skin : Skin
    max_influences : int, optional
        Slot count K of the result; default: the largest number of non-zero
        influences any vertex has.
    normalize : bool, default: True
        Rescale each row to sum to 1 after dropping influences. A vertex left
        with no positive weight raises :class:`ValidationError`.

    Returns
    -------
    Skin
        With the same ``geom_bind``.
    """
    v = skin.vertex_count
    idx, val, width = _merged_rows(skin.joint_indices, skin.weights)
    order = np.argsort(-val, axis=1, kind="stable")
    idx = np.take_along_axis(idx, order, 1)
    val = np.take_along_axis(val, order, 1)
    k = width if max_influences is None else int(max_influences)
    if k < 1:
        raise ValidationError(f"max_influences must be at least 1, got {k}")
    if k < width:
        idx, val = idx[:, :k], val[:, :k]
    elif k > width:
        idx = np.hstack([idx, np.zeros((v, k - width), dtype=np.int64)])
        val = np.hstack([val, np.zeros((v, k - width))])
    if normalize:
        with np.errstate(over="ignore", invalid="ignore"):   # NaN, infinity or huge weights: said below
            sums = val.sum(axis=1, keepdims=True)
        broken = np.nonzero(~np.isfinite(sums[:, 0]))[0]
        if broken.size:
            raise ValidationError(f"vertices {broken[:5].tolist()} ({broken.size} in all) have weights that "
                                  f"are not finite numbers (NaN or infinity)")
        empty = np.nonzero(sums[:, 0] <= 0)[0]
        if empty.size:
            raise ValidationError(f"vertices {empty[:5].tolist()} ({empty.size} in all) have no "
                                  f"positive weight to normalize")
        val = val / sums
    idx[val <= 0] = 0
    return Skin(joint_indices=idx, weights=val, geom_bind=skin.geom_bind, method=skin.method)


def _merged_rows(joint_indices: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Each row's distinct joints (ascending) with their summed weights, negatives as 0 and zeros dropped.

    Returns padded ``(V, width)`` joint indices and weights (left-aligned, zero-filled) and ``width``,
    the largest number of non-zero entries of a row (at least 1). The sparse-matrix ``sum_duplicates``
    and ``eliminate_zeros`` of one (V, J) matrix, in numpy alone (no scipy import on the read path).
    """
    v, k = joint_indices.shape
    if joint_indices.size and joint_indices.min() < 0:
        raise ValueError("negative joint index found")
    if v == 0 or k == 0:
        return np.zeros((v, 1), dtype=np.int64), np.zeros((v, 1)), 1
    order = np.argsort(joint_indices, axis=1, kind="stable")
    idx = np.take_along_axis(joint_indices.astype(np.int64), order, 1).reshape(-1)
    w = np.take_along_axis(np.asarray(weights, dtype=np.float64), order, 1).reshape(-1)
    row = np.repeat(np.arange(v), k)
    first = np.ones(idx.size, dtype=bool)
    first[1:] = (idx[1:] != idx[:-1]) | (row[1:] != row[:-1])
    starts = np.nonzero(first)[0]
    summed = np.add.reduceat(w, starts)
    idx, row = idx[starts], row[starts]
    summed[summed < 0] = 0.0
    keep = summed != 0
    idx, row, summed = idx[keep], row[keep], summed[keep]
    counts = np.bincount(row, minlength=v)
    width = max(int(counts.max(initial=0)), 1)
    col = np.arange(idx.size) - np.repeat(np.cumsum(counts) - counts, counts)
    out_idx = np.zeros((v, width), dtype=np.int64)
    out_val = np.zeros((v, width))
    out_idx[row, col] = idx
    out_val[row, col] = summed
    return out_idx, out_val, width


def float32_unit_rows(weights: np.ndarray) -> np.ndarray:
    """Float32 weights whose rows sum to 1 as closely as float32 allows.

    The largest weight of each row absorbs the rounding of the others, so a
    validator summing the stored values in double precision sees
    ``|sum - 1| <= 2**-24``.

    Parameters
    ----------
    weights : array_like, shape (V, K)
        Rows already summing to 1 in float64, largest weight first.
    """
    w = np.asarray(weights, dtype=np.float64)
    w32 = w.astype(np.float32)
    biggest = np.argmax(w, axis=1)
    rows = np.arange(w.shape[0])
    w32[rows, biggest] = 0
    rest = w32.astype(np.float64).sum(axis=1)
    w32[rows, biggest] = (1.0 - rest).astype(np.float32)
    return w32


def weight_sum_problem(weights: np.ndarray, tolerance: float, noun: str = "vertices") -> str | None:
    """A one-line description of the rows whose weights do not sum to 1 within ``tolerance``, or None."""
    sums = np.asarray(weights, dtype=np.float64).sum(axis=1)
    off = np.nonzero(np.abs(sums - 1.0) > tolerance)[0]
    if off.size == 0:
        return None
    return (f"weights of {off.size} {noun} do not sum to 1 (sums {float(sums.min()):.3g}.."
            f"{float(sums.max()):.3g}; first {noun} {off[:5].tolist()})")
