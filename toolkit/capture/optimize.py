"""Triangulation by optimisation over the whole clip: reprojection, constant limb lengths, smooth motion.

A linear (DLT) triangulation solves every joint and frame on its own, so a detector's error
in a stretch of frames (a wrist placed a few pixels short in both views) becomes a forearm
that shrinks for those frames. Field practice (AniPose's ``triangulate_optim``, "spatial
constraints"; Pose2Sim's filtering) instead solves all frames together: the 3D keypoints
minimise

- the confidence-weighted reprojection error in every view that was used, under a robust
  (soft-L1) loss so that a wrong detection counts little;
- plus soft priors: each limb (upper arm, forearm, thigh, shin, hip width and the foot) has a
  length of its own over the clip, a free variable, and the points are pulled toward it;
- and smooth motion: the keypoints' accelerations are pulled toward zero.

Every residual is in units of its own standard deviation (``pixel_sigma`` for the views,
``limb_sigma_m`` for the lengths, ``accel_sigma`` for the motion), so the weights are
statements about the data, not tuning knobs: the priors move a point only where the views
leave it free or disagree by more than the detector's noise. It is solved by
``scipy.optimize.least_squares`` (trust region reflective, LSMR on a sparse Jacobian): the
reprojection block by one finite-difference step per coordinate for all points at once, the
priors analytically.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..model.camera import Camera
from .bones import LIMB_CHAINS

#: Segments held at a constant length besides the limbs of :data:`.bones.LIMB_CHAINS` (rigid enough).
EXTRA_SEGMENTS: tuple[tuple[str, str], ...] = (("LHip", "RHip"), ("LAnkle", "LHeel"), ("RAnkle", "RHeel"),
                                               ("LAnkle", "LBigToe"), ("RAnkle", "RBigToe"))


@dataclass
class OptimizedPoints:
    """3D keypoints from :func:`optimize_triangulation`, and how the solve went."""

    points: np.ndarray                 # (F, K, 3) meters, NaN where the initial points were missing
    lengths: dict[str, float]          # segment -> its solved length over the clip, meters
    report: dict = field(default_factory=dict)


def segments_of(names: Sequence[str]) -> list[tuple[int, int]]:
    """Index pairs of the constant-length segments present in ``names`` (limbs first)."""
    index = {n: i for i, n in enumerate(names)}
    pairs = [(a, b) for chain in LIMB_CHAINS for a, b in zip(chain[:-1], chain[1:])] + list(EXTRA_SEGMENTS)
    return [(index[a], index[b]) for a, b in pairs if a in index and b in index]


def _robust(res: np.ndarray, scale: float) -> np.ndarray:
    """2D residuals (N, 2) rescaled so that their squared norm is the soft-L1 loss of the original's,
    ``2 s^2 (sqrt(1 + e^2 / s^2) - 1)``: about ``e^2`` below ``scale``, about ``2 s e`` above."""
    e2 = np.sum(res * res, axis=-1)
    rho = 2 * scale * scale * (np.sqrt(1 + e2 / (scale * scale)) - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        g = np.where(e2 > 1e-24, np.sqrt(rho / np.maximum(e2, 1e-300)), 1.0)
    return res * g[:, None]


def optimize_triangulation(cameras: Sequence[Camera], views: Sequence[np.ndarray], names: Sequence[str],
                           initial: np.ndarray, used: np.ndarray, *, fps: float, pixel_sigma: float = 4.0,
                           loss_sigmas: float = 2.0, limb_sigma_m: float = 0.01, accel_sigma: float = 40.0,
                           max_nfev: int = 30) -> OptimizedPoints:
    """Keypoints that best explain all views of the clip at once, with constant segment lengths and smooth motion.

    Parameters
    ----------
    cameras, views : one per view; views are (F, K, 3) pixels and confidence, synchronized.
    initial : (F, K, 3) array
        The starting points (a DLT, meters); only keypoint-frames finite here are solved, the rest stay NaN.
    used : (F, K, V) bool
        The views each point may use (the DLT's, outlier views already dropped).
    fps : float
        The views' frame rate (the acceleration prior is per second squared).
    pixel_sigma : float
        The detector's noise, pixels: a reprojection residual of this much (at confidence 1) costs as much
        as a segment ``limb_sigma_m`` off its length or an acceleration ``accel_sigma`` m/s^2 off zero.
    loss_sigmas : float
        Reprojection residuals beyond this many ``pixel_sigma`` grow linearly, not quadratically (soft L1).
    max_nfev : int
        At most this many evaluations of the residuals; the solve also stops when a step lowers
        the cost by less than 1e-4 of it (``ftol``).

    Notes
    -----
    What is minimised: over ``x`` = the P solved points (P = the keypoint-frames finite in
    ``initial``; x, y, z in meters, ``3 P`` values) followed by the S segment lengths (meters, one
    per segment of :func:`segments_of` present), ``0.5 |r(x)|^2`` where ``r`` stacks, all
    dimensionless (in standard deviations):

    - per observation (a point in a view it may use, N of them), the 2D reprojection residual
      (pixels) times ``sqrt(confidence) / pixel_sigma``, rescaled along itself so that its squared
      norm is the soft-L1 loss of its length with scale ``loss_sigmas`` (:func:`_robust`: one loss
      per 2D point, the same in every image direction): ``2 N`` values;
    - per frame and segment with both ends solved, (distance of the ends - the segment's length)
      / ``limb_sigma_m``;
    - per keypoint, frame and axis with the frames before and after solved, the second difference
      (meters per frame^2) divided by ``accel_sigma / fps^2``.

    ``scipy.optimize.least_squares`` (``method="trf"``, ``tr_solver="lsmr"``, ``x_scale="jac"``,
    ``loss="linear"``: the robust loss is already in ``r``; scipy's own ``soft_l1`` would act on each
    residual on its own, the priors too, see docs/capture.md) minimises it from the DLT's points and
    their median segment lengths, with the sparse Jacobian of ``r`` (CSR, ``len(r)`` by ``3 P + S``:
    the reprojection rows by one finite-difference step per coordinate, the priors' analytically),
    on one BLAS thread (``threadpoolctl``).
    """
    from scipy.optimize import least_squares
    from scipy.sparse import csr_matrix
    from threadpoolctl import threadpool_limits

    start = time.perf_counter()
    initial = np.asarray(initial, dtype=np.float64)
    F, K, _ = initial.shape
    V = len(views)
    known = np.all(np.isfinite(initial), axis=-1)                        # (F, K)
    pid = -np.ones((F, K), int)
    pid[known] = np.arange(int(known.sum()))
    P = int(known.sum())
    out = initial.copy()
    segs = [(a, b) for a, b in segments_of(names) if np.any(known[:, a] & known[:, b])]
    if P == 0:
        return OptimizedPoints(out, {}, {"method": "optimized", "points": 0, "note": "nothing to optimize"})
    # Observations: every (point, view) the point may use.
    oks = [known & used[..., v] & np.all(np.isfinite(np.asarray(arr)[..., :2]), axis=-1) for v, arr in enumerate(views)]
    obs_p = np.concatenate([pid[ok] for ok in oks])
    obs_v = np.concatenate([np.full(int(ok.sum()), v) for v, ok in enumerate(oks)])
    obs_xy = np.concatenate([np.asarray(arr, dtype=np.float64)[ok][:, :2] for arr, ok in zip(views, oks)])
    obs_w = np.concatenate([np.sqrt(np.clip(np.asarray(arr, dtype=np.float64)[ok][:, 2], 0.0, 1.0)) / pixel_sigma
                            for arr, ok in zip(views, oks)])
    by_view = [np.nonzero(obs_v == v)[0] for v in range(V)]
    # Segment-length residuals: one per (frame, segment) with both ends known.
    frames_of = [np.nonzero(known[:, a] & known[:, b])[0] for a, b in segs]
    seg_f = np.concatenate(frames_of) if segs else np.zeros(0, int)
    seg_s = np.concatenate([np.full(f.size, s) for s, f in enumerate(frames_of)]) if segs else np.zeros(0, int)
    seg_a = np.array([segs[s][0] for s in seg_s], int)
    seg_b = np.array([segs[s][1] for s in seg_s], int)
    pa, pb = pid[seg_f, seg_a], pid[seg_f, seg_b]
    # Acceleration residuals: one per keypoint, frame and axis with the frames before and after known.
    trip = known[:-2] & known[1:-1] & known[2:] if F >= 3 else np.zeros((0, K), bool)
    tf, tk = np.nonzero(trip)
    p0, p1, p2 = pid[tf, tk], pid[tf + 1, tk], pid[tf + 2, tk]
    accel_w = 1.0 / (accel_sigma / (fps * fps))                          # meters per frame^2 -> sigmas
    length_w = 1.0 / limb_sigma_m
    loss_scale = loss_sigmas                                             # residuals are in sigmas already
    n_obs, n_seg, n_acc = obs_p.size, seg_f.size, tf.size
    S = len(segs)
    lengths0 = np.array([np.median(np.linalg.norm(initial[known[:, a] & known[:, b], b]
                                                  - initial[known[:, a] & known[:, b], a], axis=-1))
                         for a, b in segs])

    def project_all(X: np.ndarray) -> np.ndarray:
        pix = np.empty((n_obs, 2))
        for v in range(V):
            idx = by_view[v]
            if idx.size:
                pix[idx] = cameras[v].project(X[obs_p[idx]])
        return pix

    def reprojection(X: np.ndarray) -> np.ndarray:
        return _robust((project_all(X) - obs_xy) * obs_w[:, None], loss_scale)

    def residuals(x: np.ndarray) -> np.ndarray:
        X = x[:3 * P].reshape(P, 3)
        L = x[3 * P:]
        d = np.linalg.norm(X[pb] - X[pa], axis=-1)
        acc = (X[p0] - 2 * X[p1] + X[p2]) * accel_w
        return np.concatenate([reprojection(X).reshape(-1), (d - L[seg_s]) * length_w, acc.reshape(-1)])

    # The Jacobian's fixed pattern: rows and columns of each block, data filled per call.
    r_obs = np.arange(2 * n_obs).reshape(n_obs, 2)
    rows_rep = np.repeat(r_obs[:, :, None], 3, axis=2)                   # (n_obs, 2, 3)
    cols_rep = np.broadcast_to((3 * obs_p)[:, None, None] + np.arange(3), (n_obs, 2, 3))
    r_seg = 2 * n_obs + np.arange(n_seg)
    rows_seg = np.concatenate([np.repeat(r_seg, 3), np.repeat(r_seg, 3), r_seg])
    cols_seg = np.concatenate([(3 * pb[:, None] + np.arange(3)).reshape(-1), (3 * pa[:, None] + np.arange(3)).reshape(-1),
                               3 * P + seg_s])
    r_acc = (2 * n_obs + n_seg + np.arange(3 * n_acc)).reshape(n_acc, 3)
    rows_acc = np.concatenate([r_acc.reshape(-1)] * 3)
    cols_acc = np.concatenate([(3 * p[:, None] + np.arange(3)).reshape(-1) for p in (p0, p1, p2)])
    data_acc = np.concatenate([np.full(3 * n_acc, accel_w), np.full(3 * n_acc, -2 * accel_w),
                               np.full(3 * n_acc, accel_w)])
    rows = np.concatenate([rows_rep.reshape(-1), rows_seg, rows_acc])
    cols = np.concatenate([cols_rep.reshape(-1), cols_seg, cols_acc])
    shape = (2 * n_obs + n_seg + 3 * n_acc, 3 * P + S)
    step = 1e-6                                                          # meters

    def jacobian(x: np.ndarray) -> csr_matrix:
        X = x[:3 * P].reshape(P, 3)
        base = reprojection(X)
        rep = np.empty((n_obs, 2, 3))
        for c in range(3):
            Xc = X.copy()
            Xc[:, c] += step
            rep[:, :, c] = (reprojection(Xc) - base) / step
        u = X[pb] - X[pa]
        u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-12) * length_w
        data = np.concatenate([rep.reshape(-1), u.reshape(-1), -u.reshape(-1), np.full(n_seg, -length_w), data_acc])
        return csr_matrix((data, (rows, cols)), shape=shape)

    x0 = np.concatenate([initial[known].reshape(-1), lengths0])
    cost0 = float(0.5 * np.sum(residuals(x0) ** 2))
    # One BLAS thread for the solve, whatever the caller's OpenBLAS setting: LSMR's products of
    # vectors longer than 10,000 (the demo's 100 frames: 17,000 residuals) go multi-threaded, and
    # on a shared machine the threads wait for each other: unpinned at load 7, 1.9-2.3 s for what
    # takes 0.23 s with one thread (`toolkit track` pins OpenBLAS itself; this is for library callers).
    with threadpool_limits(limits=1, user_api="blas"):
        solution = least_squares(residuals, x0, jac=jacobian, method="trf", tr_solver="lsmr", x_scale="jac",
                                 loss="linear", ftol=1e-4, max_nfev=max_nfev)
    X = solution.x[:3 * P].reshape(P, 3)
    out[known] = X
    lengths = {f"{names[a]}-{names[b]}": round(float(length), 4) for (a, b), length in zip(segs, solution.x[3 * P:])}
    moved = np.linalg.norm(X - initial[known], axis=-1)
    report = {"method": "optimized", "points": P, "segments": S, "evaluations": int(solution.nfev),
              "jacobians": int(solution.njev),
              "cost_before": round(cost0, 2), "cost_after": round(float(solution.cost), 2),
              "moved_mm": {"median": round(1000 * float(np.median(moved)), 2),
                           "p95": round(1000 * float(np.percentile(moved, 95)), 2),
                           "max": round(1000 * float(np.max(moved)), 2)},
              "priors": {"pixel_sigma_px": pixel_sigma, "loss_beyond_px": round(loss_sigmas * pixel_sigma, 3),
                         "limb_sigma_m": limb_sigma_m, "accel_sigma_m_per_s2": accel_sigma},
              "seconds": round(time.perf_counter() - start, 3)}
    return OptimizedPoints(out, lengths, report)


def reprojection_of(cameras: Sequence[Camera], views: Sequence[np.ndarray], points: np.ndarray,
                    used: np.ndarray, seen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Reprojection errors of ``points`` (F, K, 3): per view (F, K, V) pixels where ``seen`` (F, K, V)
    (NaN elsewhere), and per point (F, K) the mean over the views in ``used`` (NaN where missing)."""
    pts = np.nan_to_num(points)
    view_error = np.stack([np.linalg.norm(cam.project(pts) - np.asarray(v)[..., :2], axis=-1)
                           for cam, v in zip(cameras, views)], axis=-1)
    seen = seen & np.isfinite(view_error)
    view_error = np.where(seen, view_error, np.nan)
    ok = np.all(np.isfinite(points), axis=-1)
    use = used & seen & ok[..., None]
    with np.errstate(invalid="ignore", divide="ignore"):
        error = np.where(ok & use.any(-1), np.sum(np.where(use, view_error, 0.0), axis=-1) / use.sum(-1), np.nan)
    return view_error, error
