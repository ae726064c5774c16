"""Limb lengths of triangulated keypoints: their spread over a clip, and points held at constant limb lengths.

A real person's upper arm, forearm, thigh and shin keep their lengths; triangulated
detector keypoints do not (jitter, a detector's systematic error in a stretch of frames).
:func:`limb_length_spread` measures that (std / mean per limb) on the points as they are.
:func:`constant_limb_lengths` moves each limb's far end along the limb's own direction to the
limb's median length over the clip (the elbow along shoulder->elbow, the wrist along
elbow->wrist, carried along with the elbow), so directions, and hence joint angles, do not
change. It does not make bad input good: the frames where a limb was more than
``tolerance`` off its median are counted and listed, so a wrong stretch stays visible.
"""
from __future__ import annotations

import numpy as np

#: The limbs measured and held, as chains from the body outwards.
LIMB_CHAINS: tuple[tuple[str, ...], ...] = (("LShoulder", "LElbow", "LWrist"), ("RShoulder", "RElbow", "RWrist"),
                                            ("LHip", "LKnee", "LAnkle"), ("RHip", "RKnee", "RAnkle"))


def _limbs(names: tuple[str, ...]) -> list[tuple[int, int]]:
    index = {n: i for i, n in enumerate(names)}
    return [(index[a], index[b]) for chain in LIMB_CHAINS for a, b in zip(chain[:-1], chain[1:])
            if a in index and b in index]


def limb_length_spread(points: np.ndarray, names: tuple[str, ...]) -> dict[str, dict]:
    """Per limb (``"LShoulder-LElbow"``, ...): median length (meters) and spread std / mean (percent) over the
    frames where both ends are known. ``points`` (F, K, 3), meters, NaN where missing."""
    out = {}
    for a, b in _limbs(names):
        d = np.linalg.norm(points[:, b] - points[:, a], axis=-1)
        d = d[np.isfinite(d)]
        if d.size:
            out[f"{names[a]}-{names[b]}"] = {"median_m": round(float(np.median(d)), 4),
                                             "spread_pct": round(float(np.std(d) / np.mean(d) * 100), 2)}
    return out


def constant_limb_lengths(points: np.ndarray, names: tuple[str, ...], *,
                          tolerance: float = 0.10) -> tuple[np.ndarray, dict[str, dict]]:
    """The points with every limb of :data:`LIMB_CHAINS` at its median length, and what was changed.

    Each limb's far end moves along the limb's direction (near end to far end, as
    triangulated) to the median length; the joints beyond it move with it. Returns the new
    points (F, K, 3) and per limb: ``median_m``, ``spread_pct`` before, ``frames_off``
    (how many frames were more than ``tolerance`` of the median away) and ``off_frames``
    (the first 20 of them).
    """
    points = np.array(points, dtype=np.float64)
    raw = points.copy()
    report = {}
    index = {n: i for i, n in enumerate(names)}
    for chain in LIMB_CHAINS:
        ids = [index[n] for n in chain if n in index]
        if len(ids) < 2:
            continue
        for j in range(1, len(ids)):
            a, b = ids[j - 1], ids[j]
            vector = raw[:, b] - raw[:, a]                     # the limb's direction as triangulated
            length = np.linalg.norm(vector, axis=-1)
            known = np.isfinite(length) & (length > 0)
            if not known.any():
                continue
            median = float(np.median(length[known]))
            off = np.nonzero(known & (np.abs(length - median) > tolerance * median))[0]
            d = length[known]
            report[f"{names[a]}-{names[b]}"] = {"median_m": round(median, 4),
                                                "spread_pct": round(float(np.std(d) / np.mean(d) * 100), 2),
                                                "frames_off": int(off.size),
                                                "off_frames": [int(f) for f in off[:20]]}
            shift = np.zeros_like(vector)
            shift[known] = (points[known, a] + vector[known] / length[known, None] * median) - points[known, b]
            for c in ids[j:]:                                    # the far end and everything beyond it
                points[:, c] += shift
    return points, report
