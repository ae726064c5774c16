"""Small array helpers that give numpy's results without numpy's import of ``numpy.ma``.

numpy 2.x imports ``numpy.ma`` (about 10 ms, a tenth of a Poser conversion's start-up) the first
time a plain ``np.unique(x)`` (no ``return_*``), ``np.percentile`` or a float ``np.median`` runs:
they ask ``np.ma.is_masked`` / ``np.ma.isMaskedArray`` of their argument. These helpers compute
the same values, bit for bit, from a sort (the tests compare them with numpy's).
"""
from __future__ import annotations

import math

import numpy as np


def sorted_unique(values: np.ndarray) -> np.ndarray:
    """``np.unique(values)`` of an integer or boolean array: its distinct values ascending, shape (K,).

    Same dtype as ``values`` (flattened first, as ``np.unique`` does).
    """
    flat = np.asarray(values)
    if flat.dtype.kind not in "biu":
        raise TypeError(f"sorted_unique takes integer or boolean arrays, not {flat.dtype}")
    flat = np.sort(flat.reshape(-1))
    if flat.size < 2:
        return flat
    keep = np.empty(flat.size, dtype=bool)
    keep[0] = True
    np.not_equal(flat[1:], flat[:-1], out=keep[1:])
    return flat[keep]


def percentile(values: np.ndarray, q: float) -> float:
    """``float(np.percentile(values, q))`` (method ``linear``) of a non-empty float64 array, bit for bit.

    ``q`` in percent, 0 to 100. Any NaN in ``values`` gives NaN, as numpy does. Other dtypes go to
    ``np.percentile`` itself. numpy's own steps: the same partition (equal values such as 0.0 and -0.0
    land where numpy's put them), the same indices and weight, the same interpolation.
    """
    a = np.asarray(values)
    q = float(q)
    if a.dtype != np.float64 or a.size == 0 or not 0.0 <= q <= 100.0:
        return float(np.percentile(a, q))
    n = a.size
    # The virtual index (n - 1) q, its floor and the next, both the last element at or past the end.
    virtual = (n - 1) * (q / 100)
    if virtual >= n - 1:
        previous, following = -1.0, -1.0
    else:
        previous = float(math.floor(virtual))
        following = previous + 1.0
    gamma = virtual - previous
    part = a.flatten()
    part.partition(np.array(sorted({0, -1, int(previous), int(following)}), dtype=np.intp))
    if math.isnan(part[-1]):  # NaNs sort last
        return float(part[-1])
    below, above = part[int(previous)], part[int(following)]
    # numpy's _lerp: from below, or from above when the weight is at least a half.
    diff = above - below
    if gamma >= 0.5:
        return float(above - diff * (1 - gamma))
    return float(below + diff * gamma)


def median(values: np.ndarray) -> float:
    """``float(np.median(values))`` of a non-empty float64 array (flattened), bit for bit.

    The middle value, or the mean of the two middle values, of numpy's own partition; any NaN gives
    NaN. Other dtypes go to ``np.median`` itself.
    """
    a = np.asarray(values)
    if a.dtype != np.float64 or a.size == 0:
        return float(np.median(a))
    half = a.size // 2
    kth = [half - 1, half, -1] if a.size % 2 == 0 else [(a.size - 1) // 2, -1]
    part = np.partition(a, kth, axis=None)
    if math.isnan(part[-1]):
        return float(part[-1])
    # np.mean of the middle one or two: a sum from +0.0 (so -0.0 comes back as 0.0), then divided.
    if a.size % 2:
        return float((0.0 + part[half]) / 1)
    return float((0.0 + part[half - 1] + part[half]) / 2)
