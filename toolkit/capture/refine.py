"""Refining the cameras' rotations from the subject's own keypoints (``toolkit track --refine-calibration``).

A lab calibration is often off by a fraction of a degree of camera rotation (a camera
nudged after the wand dance): at 4 m that is 10-20 px of disagreement between the views.
The keypoints the detector finds over the clip are themselves calibration targets: the
rotations of every camera and the 3D keypoints are solved together so that the points
reproject onto the detections (bundle adjustment with the camera centres and intrinsics
held, a robust loss so that wrong detections count little, and a weak pull of every
rotation towards the calibration's).
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from ..model.camera import Camera
from .triangulate import median_px, triangulate_views


def _rotated(camera: Camera, rvec: np.ndarray) -> Camera:
    import cv2

    R = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3, 1))[0] @ camera.R
    centre = -camera.R.T @ camera.t
    return Camera(camera.name, camera.model, camera.size, R, -R @ centre, K=camera.K, dist=camera.dist,
                  scale=camera.scale)


def refine_rotations(cameras: Sequence[Camera], views: Sequence[np.ndarray], layout: str, *,
                     fix_mirrors: bool = True, max_frames: int = 150, loss_px: float = 4.0,
                     prior_px_per_degree: float = 2.0, min_confidence: float = 0.3,
                     rounds: int = 2) -> tuple[list[Camera], dict]:
    """The cameras with refined rotations, and a report (degrees turned per camera, reprojection before/after).

    The observations that take part are those the triangulation uses (outlier views
    dropped); a calibration that is off makes many good observations look like outliers,
    so after each round the points are triangulated again with the refined cameras and,
    for ``rounds`` rounds, the refinement runs again on what they use then.

    The report's ``reprojection_px_before`` / ``_after`` are the median reprojection of the
    triangulated points with each set of cameras, each with its own outlier decisions:
    refined cameras keep more observations (``observations_dropped_before`` / ``_after``),
    and the ones they bring back are the harder ones, so that figure can rise while every
    observation fits better; ``reprojection_px_after_same_observations`` is the refined
    cameras' on the observations the given ones used, the like-for-like comparison.

    Parameters
    ----------
    views : sequence of (F, K, 3) arrays
        Synchronized keypoints (pixels, confidence), one per camera.
    max_frames : int
        At most this many frames, evenly spread over the clip, take part.
    """
    from ..model.keypoints import LAYOUTS

    cameras = list(cameras)
    views = [np.asarray(v, dtype=np.float64) for v in views]
    if fix_mirrors:
        from .mirror import fix_mirrored_views

        views, _ = fix_mirrored_views(cameras, views, layout)
    F = views[0].shape[0]
    frames = np.unique(np.linspace(0, F - 1, min(F, max_frames)).round().astype(int))
    views = [v[frames] for v in views]
    names = LAYOUTS[layout]
    given = cameras
    first = triangulate_views(cameras, views, names, min_confidence=min_confidence)
    report: dict = {}
    for _ in range(max(rounds, 1)):
        cameras, report = _refine_round(cameras, views, names, loss_px=loss_px,
                                        prior_px_per_degree=prior_px_per_degree, min_confidence=min_confidence)
        if "note" in report:
            break
    turned = [round(float(np.degrees(np.arccos(np.clip((np.trace(c.R @ g.R.T) - 1) / 2, -1, 1)))), 3)
              for c, g in zip(cameras, given)]
    after_tri = triangulate_views(cameras, views, names, min_confidence=min_confidence)
    masked = [v.copy() for v in views]
    for k, v in enumerate(masked):
        v[~first.used[..., k], 2] = 0.0
    same = triangulate_views(cameras, masked, names, min_confidence=min_confidence, outlier_px=np.inf)
    before = median_px(first.error)
    report.update(rotation_deg=turned, frames=int(frames.size), rounds=max(rounds, 1),
                  reprojection_px_before=before, reprojection_px_after=median_px(after_tri.error)
                  if "note" not in report else before,
                  reprojection_px_after_same_observations=median_px(same.error),
                  observations_dropped_before=first.outliers, observations_dropped_after=after_tri.outliers)
    return cameras, report


def _refine_round(cameras: list[Camera], views: list[np.ndarray], names: tuple[str, ...], *, loss_px: float,
                  prior_px_per_degree: float, min_confidence: float) -> tuple[list[Camera], dict]:
    """One bundle adjustment of the rotations and the points the triangulation with ``cameras`` uses."""
    from scipy.optimize import least_squares
    from scipy.sparse import coo_matrix
    from threadpoolctl import threadpool_limits

    tri = triangulate_views(cameras, views, names, min_confidence=min_confidence)
    good = np.isfinite(tri.points[..., 0])
    points0 = tri.points[good]                                         # (P, 3)
    used = tri.used[good]                                              # (P, V)
    observed = np.stack([v[good][:, :2] for v in views], axis=1)       # (P, V, 2)
    weight = np.stack([v[good][:, 2] for v in views], axis=1) * used   # (P, V)
    P, V = used.shape
    if P < 10:
        return cameras, {"points": int(P), "note": "too few triangulated keypoints to refine"}
    rows_of = [np.nonzero(used[:, v])[0] for v in range(V)]
    prior = prior_px_per_degree * 180 / np.pi

    def residuals(x: np.ndarray) -> np.ndarray:
        rvecs = x[:3 * V].reshape(V, 3)
        points = x[3 * V:].reshape(P, 3)
        out = []
        for v in range(V):
            cam = _rotated(cameras[v], rvecs[v])
            idx = rows_of[v]
            r = (cam.project(points[idx]) - observed[idx, v]) * np.sqrt(weight[idx, v])[:, None]
            out.append(r.reshape(-1))
        out.append(prior * rvecs.reshape(-1))
        return np.concatenate(out)

    r_idx, c_idx = [], []
    row = 0
    for v in range(V):
        n = len(rows_of[v])
        rr = row + np.arange(2 * n)                                  # residual rows of this camera
        r_idx += [np.repeat(rr, 3), np.repeat(rr, 3)]
        c_idx += [np.tile(3 * v + np.arange(3), 2 * n),
                  (3 * V + 3 * np.repeat(rows_of[v], 2)[:, None] + np.arange(3)).reshape(-1)]
        row += 2 * n
    r_idx.append(row + np.arange(3 * V))
    c_idx.append(np.arange(3 * V))
    sparsity = coo_matrix((np.ones(sum(len(r) for r in r_idx), np.int8), (np.concatenate(r_idx),
                                                                           np.concatenate(c_idx))),
                          shape=(row + 3 * V, 3 * V + 3 * P)).tocsr()
    x0 = np.concatenate([np.zeros(3 * V), points0.reshape(-1)])
    # One BLAS thread, as in optimize.py: with OpenBLAS's two, the demo's refinement (4 views, 100
    # frames) took 3.75 CPU s against 2.51 for the same wall time and the same rotations (6e-8 apart).
    with threadpool_limits(limits=1, user_api="blas"):
        solution = least_squares(residuals, x0, jac_sparsity=sparsity, loss="soft_l1", f_scale=loss_px,
                                 x_scale="jac", method="trf", tr_solver="lsmr", max_nfev=60)
    rvecs = solution.x[:3 * V].reshape(V, 3)
    return [_rotated(c, r) for c, r in zip(cameras, rvecs)], {"points": int(P)}
