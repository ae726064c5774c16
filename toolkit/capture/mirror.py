"""Left/right mirror fixing: a detector that labels the whole body the wrong way round in one view.

BlazePose sometimes swaps left and right for a whole stretch of frames in one view (a person
seen from behind or from the side looks much the same mirrored). A mirrored view disagrees
with the others geometrically (its left knee's ray misses the other views' left knee), and
its keypoints jump across the body at the frame where the swap starts.

Per frame, every combination of swapped views is tried: the cost of a combination is the
median reprojection error of the points triangulated from it (the geometry) plus, per view,
the median distance of its keypoints from the same view's keypoints one frame before
(continuity over time). The cheapest combination wins, ties going to the one that swaps the
fewest views. With two views, geometry says whether they disagree and continuity says which
of them swapped.
"""
from __future__ import annotations

import itertools
from typing import Sequence

import numpy as np

from ..model.camera import Camera
from ..model.keypoints import LAYOUTS, mirror_order, mirror_name


def fix_mirrored_views(cameras: Sequence[Camera], views: Sequence[np.ndarray], layout: str, *,
                       min_confidence: float = 0.3, max_views: int = 8) -> tuple[list[np.ndarray], np.ndarray]:
    """The views with their mirrored frames swapped back, and which (frame, view) were swapped, (F, V) bool.

    Parameters
    ----------
    views : sequence of (F, K, 3) arrays
        Pixel x, y and confidence, synchronized.
    """
    views = [np.asarray(v, dtype=np.float64) for v in views]
    V = len(views)
    F = views[0].shape[0]
    swapped = np.zeros((F, V), bool)
    names = LAYOUTS[layout]
    order = np.asarray(mirror_order(layout))
    sided = np.array([mirror_name(n) != n for n in names])
    if V < 2 or V > max_views or not sided.any():
        return views, swapped
    # Geometry of every combination (the first view is never swapped here; continuity decides below).
    combos = np.array(list(itertools.product((False, True), repeat=V)))          # (S, V)
    combos = combos[np.argsort(combos.sum(axis=1), kind="stable")]
    mirrored = [v[:, order] for v in views]
    rows = [(cam.equations(v[..., :2]), cam.equations(m[..., :2])) for cam, v, m in zip(cameras, views, mirrored)]
    geometry = np.full((F, len(combos)), np.inf)
    keep = sided
    for s, combo in enumerate(combos):
        if combo[0]:
            continue
        chosen = [mirrored[v] if combo[v] else views[v] for v in range(V)]
        eqs = np.stack([rows[v][1] if combo[v] else rows[v][0] for v in range(V)], axis=2)   # (F, K, V, 2, 4)
        conf = np.stack([c[..., 2] for c in chosen], axis=2)
        w = np.where(conf > min_confidence, conf, 0.0)
        scale = np.linalg.norm(eqs[..., :3], axis=-1, keepdims=True)
        scale[scale == 0] = 1
        a = (np.nan_to_num(eqs) / scale * w[..., None, None]).reshape(F, len(names), -1, 4)
        _, _, vt = np.linalg.svd(a)
        h = vt[..., -1, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            points = h[..., :3] / h[..., 3:4]
        errors = []
        for v in range(V):
            e = np.linalg.norm(cameras[v].project(np.nan_to_num(points)) - chosen[v][..., :2], axis=-1)
            errors.append(np.where(w[..., v] > 0, e, np.nan))
        e = np.stack(errors, axis=-1)[:, keep]                                        # (F, K', V)
        good = (np.sum(w > 0, axis=-1) >= 2)[:, keep]
        e = np.where(good[..., None], e, np.nan).reshape(F, -1)
        with np.errstate(all="ignore"):
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                geometry[:, s] = np.nanmedian(e, axis=1)
    for s, combo in enumerate(combos):
        if combo[0]:  # the same geometry as its complement (every view swapped the other way)
            geometry[:, s] = geometry[:, np.where((combos == ~combo).all(axis=1))[0][0]]
    geometry = np.where(np.isfinite(geometry), geometry, 0.0)
    # Frame by frame: geometry + continuity of each view with its previous (fixed) frame.
    out = [v.copy() for v in views]
    previous: list[np.ndarray | None] = [None] * V
    for f in range(F):
        continuity = np.zeros(len(combos))
        for v in range(V):
            if previous[v] is None:
                continue
            for flip in (False, True):
                current = mirrored[v][f] if flip else views[v][f]
                ok = (current[:, 2] > min_confidence) & (previous[v][:, 2] > min_confidence) & sided
                if ok.sum() < 3:
                    continue
                d = float(np.median(np.linalg.norm(current[ok, :2] - previous[v][ok, :2], axis=-1)))
                continuity[combos[:, v] == flip] += d / V
        cost = geometry[f] + continuity + 0.01 * combos.sum(axis=1)
        best = combos[int(np.argmin(cost))]
        for v in range(V):
            if best[v]:
                out[v][f] = mirrored[v][f]
                swapped[f, v] = True
            if np.sum(out[v][f, :, 2] > min_confidence) >= 3:
                previous[v] = out[v][f]
    return out, swapped
