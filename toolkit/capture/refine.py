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
from .triangulate import triangulate_views


def _rotated(camera: Camera, rvec: np.ndarray) -> Camera:
    import cv2

    R = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64).reshape(3, 1))[0] @ camera.R
    centre = -camera.R.T @ camera.t
    return Camera(camera.name, camera.model, camera.size, R, -R @ centre, K=camera.K, dist=camera.dist,
                  scale=camera.scale)


def refine_rotations(cameras: Sequence[Camera], views: Sequence[np.ndarray], layout: str, *,
                     fix_mirrors: bool = True, max_frames: int = 150, loss_px: float = 4.0,
                     prior_px_per_degree: float = 2.0, min_confidence: float = 0.3) -> tuple[list[Camera], dict]:
    """The cameras with refined rotations, and a report (degrees turned per camera, reprojection before/after).

    Parameters
    ----------
    views : sequence of (F, K, 3) arrays
        Synchronized keypoints (pixels, confidence), one per camera.
    max_frames : int
        At most this many frames, evenly spread over the clip, take part.
    """
    from scipy.optimize import least_squares
    from scipy.sparse import coo_matrix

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
    tri = triangulate_views(cameras, views, names, min_confidence=min_confidence)
    good = np.isfinite(tri.points[..., 0])
    points0 = tri.points[good]                                         # (P, 3)
    used = tri.used[good]                                              # (P, V)
    observed = np.stack([v[good][:, :2] for v in views], axis=1)       # (P, V, 2)
    weight = np.stack([v[good][:, 2] for v in views], axis=1) * used   # (P, V)
    P, V = used.shape
    before = float(np.median(tri.error[good])) if P else None
    if P < 10:
        return cameras, {"rotation_deg": [0.0] * V, "points": int(P), "reprojection_px_before": before,
                         "reprojection_px_after": before, "note": "too few triangulated keypoints to refine"}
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
    solution = least_squares(residuals, x0, jac_sparsity=sparsity, loss="soft_l1", f_scale=loss_px,
                             x_scale="jac", method="trf", tr_solver="lsmr", max_nfev=60)
    rvecs = solution.x[:3 * V].reshape(V, 3)
    refined = [_rotated(c, r) for c, r in zip(cameras, rvecs)]
    after_tri = triangulate_views(refined, views, names, min_confidence=min_confidence)
    after = float(np.nanmedian(after_tri.error)) if np.isfinite(after_tri.error).any() else None
    return refined, {"rotation_deg": [round(float(np.degrees(np.linalg.norm(r))), 3) for r in rvecs],
                     "points": int(P), "frames": int(frames.size),
                     "reprojection_px_before": round(before, 3), "reprojection_px_after": round(after, 3)
                     if after is not None else None}
