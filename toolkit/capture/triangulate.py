"""3D keypoints from calibrated views: linear (DLT) triangulation polished to the reprojection minimum, and one-view
completion."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import ValidationError
from ..model.camera import Camera


@dataclass
class Triangulation:
    """3D keypoints and how well they agree with the views."""

    points: np.ndarray        # (F, K, 3) meters, NaN where seen in fewer than two views
    error: np.ndarray         # (F, K) reprojection error in pixels (mean over the views used), NaN where missing
    names: tuple[str, ...]
    used: np.ndarray | None = None          # (F, K, V) the views each point was triangulated from
    view_error: np.ndarray | None = None    # (F, K, V) reprojection error in each view, pixels (NaN: not seen)

    @property
    def outliers(self) -> int:
        """Joint-frame-views seen (confidence above the threshold) but dropped as outliers."""
        return 0 if self.used is None else int(np.sum(np.isfinite(self.view_error) & ~self.used
                                                      & np.isfinite(self.points[..., :1])))


def median_px(errors: np.ndarray) -> float | None:
    """The median of the finite reprojection errors (pixels), rounded to 0.001; None when there are none."""
    errors = errors[np.isfinite(errors)]
    return round(float(np.median(errors)), 3) if errors.size else None


def error_summary(errors: np.ndarray) -> dict[str, float | None]:
    """``{"median": ..., "p95": ...}`` of the finite reprojection errors (pixels, rounded; None when none)."""
    finite = errors[np.isfinite(errors)]
    return {"median": median_px(finite), "p95": round(float(np.percentile(finite, 95)), 3) if finite.size else None}


def _solve(rows: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted DLT: rows (F, K, V, 2, 4), weights (F, K, V) -> points (F, K, 3) and a validity mask."""
    scale = np.linalg.norm(rows[..., :3], axis=-1, keepdims=True)
    scale[scale == 0] = 1.0
    a = (rows / scale) * weights[..., None, None]
    a = a.reshape(a.shape[:-3] + (-1, 4))
    _, _, vt = np.linalg.svd(a)
    homogeneous = vt[..., -1, :]
    w = homogeneous[..., 3]
    ok = (np.sum(weights > 0, axis=-1) >= 2) & (np.abs(w) > 1e-12)
    with np.errstate(divide="ignore", invalid="ignore"):
        points = homogeneous[..., :3] / w[..., None]
    points[~ok] = np.nan
    return points, ok


def polish_points(cameras: Sequence[Camera], pixels: np.ndarray, weights: np.ndarray, points: np.ndarray, *,
                  max_evaluations: int = 30) -> np.ndarray:
    """Each point moved to the minimum of its weighted reprojection error (the "gold standard" triangulation).

    Minimises ``sum_v w_v |project_v(X) - x_v|^2`` (pixels squared) over the views with
    ``w_v > 0``, separately for every point, started at ``points`` (a DLT's). All points
    are one call of ``scipy.optimize.least_squares`` (trust region reflective, LSMR on the
    block-sparse Jacobian: 3 unknowns per point, meters; 2 residuals, pixels times
    ``sqrt(w_v)``, per view it uses), whose Jacobian is one forward-difference step per
    coordinate through :meth:`Camera.project` (so lens distortion is included). The
    points are independent, so their sum is minimised where each point's own error is.
    Points seen by fewer than two views, not finite, or without a pixel in a view they use
    (at or behind a pinhole camera's center plane, :meth:`Camera.in_front`) are returned as
    they are.

    Parameters
    ----------
    pixels : (F, K, V, 2) array
        The observed pixels per view.
    weights : (F, K, V) array
        Each observation's weight (its confidence; 0 where the view is not used).
    points : (F, K, 3) array
        The starting points, meters.
    max_evaluations : int
        At most this many evaluations of the residuals (the demo's four views take 5).
    """
    from scipy.optimize import least_squares
    from scipy.sparse import csr_matrix
    from threadpoolctl import threadpool_limits

    points = np.asarray(points, dtype=np.float64)
    weights = np.asarray(weights, dtype=np.float64)
    out = points.copy()
    live = (np.sum(weights > 0, axis=-1) >= 2) & np.all(np.isfinite(points), axis=-1)
    V = len(cameras)

    def project(trial: np.ndarray) -> np.ndarray:
        """(..., M, 2) pixels of the observations' points (..., M, 3), each in its own view."""
        pix = np.empty(trial.shape[:-1] + (2,))
        for v in range(V):
            if by_view[v].size:
                pix[..., by_view[v], :] = cameras[v].project(trial[..., by_view[v], :])
        return pix

    for _ in range(2):  # a second time only without the points that project to a non-finite pixel
        if not live.any():
            return out
        X0 = points[live]                                               # (N, 3)
        w = weights[live]                                               # (N, V)
        N = X0.shape[0]
        obs_n, obs_v = np.nonzero(w > 0)                                # the observations, M of them
        by_view = [np.nonzero(obs_v == v)[0] for v in range(V)]
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            base0 = project(X0[obs_n])
            seen = np.all(np.isfinite(base0), axis=-1)
            for v in range(V):
                seen[by_view[v]] &= cameras[v].in_front(X0[obs_n[by_view[v]]])
        bad = np.unique(obs_n[~seen])   # at or behind a camera it uses, say: left alone
        if not bad.size:
            break
        live[tuple(np.argwhere(live)[bad].T)] = False
    xy = pixels[live][obs_n, obs_v]                                     # (M, 2)
    sw = np.sqrt(w[obs_n, obs_v])[:, None]                              # (M, 1)
    M = obs_n.size
    indptr = np.arange(0, 6 * M + 1, 3)                                 # CSR: 3 columns (the point's) per row
    indices = np.repeat((3 * obs_n)[:, None, None] + np.arange(3), 2, axis=1).reshape(-1)
    last = {"x": X0.reshape(-1), "pixels": base0}                       # the pixels last computed, and where

    def pixels_at(x: np.ndarray) -> np.ndarray:
        if not np.array_equal(last["x"], x):
            last["x"], last["pixels"] = x.copy(), project(x.reshape(N, 3)[obs_n])
        return last["pixels"]

    def residuals(x: np.ndarray) -> np.ndarray:
        return ((pixels_at(x) - xy) * sw).reshape(-1)

    def jacobian(x: np.ndarray) -> csr_matrix:
        X = x.reshape(N, 3)
        base = pixels_at(x)          # least_squares asks where it last evaluated the residuals: no new projection
        step = (1e-6 * np.maximum(1.0, np.abs(X).max(axis=-1)))[obs_n]  # meters
        trial = X[obs_n][None] + np.eye(3)[:, None, :] * step[None, :, None]
        J = (project(trial) - base[None]) / step[None, :, None] * sw[None]  # (3, M, 2)
        return csr_matrix((J.transpose(1, 2, 0).reshape(-1), indices, indptr), shape=(2 * M, 3 * N))

    # Tolerances: LSMR's 1e-8 (its default 1e-6 leaves two-view points up to 0.04 mm short of their
    # minimum, and more evaluations do not make up for it), ftol 1e-12 (the cost is a sum over all points).
    # One BLAS thread, as in optimize.py: 4 views give ~16,000 residuals, past OpenBLAS's threading size.
    with threadpool_limits(limits=1, user_api="blas"), np.errstate(invalid="ignore", over="ignore"):
        solution = least_squares(residuals, X0.reshape(-1), jac=jacobian, method="trf", tr_solver="lsmr",
                                 tr_options={"atol": 1e-8, "btol": 1e-8}, x_scale="jac",
                                 ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=max_evaluations)
    out[live] = solution.x.reshape(N, 3)
    return out


def triangulate_views(cameras: Sequence[Camera], views: Sequence[np.ndarray], names: tuple[str, ...], *,
                      min_confidence: float = 0.05, outlier_px: float = 25.0,
                      outlier_ratio: float = 2.5, polish: bool = True) -> Triangulation:
    """Confidence-weighted linear (DLT) triangulation over every view that sees a joint, dropping outlier views.

    Each view adds two equations per keypoint, normalized and weighted by the keypoint's
    confidence. Where three or more views see a joint, the view with the largest
    reprojection error is dropped for that joint and frame while that error exceeds both
    ``outlier_px`` pixels and ``outlier_ratio`` times the median of the other views', then
    the point is solved again (down to two views). Works for pinhole and orthographic cameras.

    With ``polish`` (the default), each point is then moved to the minimum of its
    confidence-weighted reprojection error over the views it kept (:func:`polish_points`,
    the "gold standard" of Hartley & Zisserman): the DLT minimises an algebraic error, not
    the pixels. The outlier decisions are the DLT's (each leave-one-out trial stays a
    closed-form solve; the polish moves a point by about a pixel's worth, against a 25 px
    threshold).

    Parameters
    ----------
    cameras : sequence of Camera
        One per view, in the order of ``views``.
    views : sequence of array_like, each (F, K, 3)
        Pixel x, y and confidence per keypoint; all of the same shape (synchronized).
    """
    views = [np.asarray(v, dtype=np.float64) for v in views]
    if len(views) != len(cameras) or len(views) < 2:
        raise ValidationError(f"triangulation needs two or more views, each with its camera; got {len(views)} views "
                              f"and {len(cameras)} cameras")
    shapes = {v.shape for v in views}
    if len(shapes) != 1:
        frames = ", ".join(str(v.shape[0]) for v in views)
        raise ValidationError(f"the views have {frames} frames (or different layouts); they must be synchronized")
    stack = np.stack(views, axis=2)                                                  # (F, K, V, 3)
    rows = np.stack([cam.equations(v[..., :2]) for cam, v in zip(cameras, views)], axis=2)  # (F, K, V, 2, 4)
    seen = (stack[..., 2] > min_confidence) & np.all(np.isfinite(stack[..., :2]), axis=-1)
    weights = np.where(seen, stack[..., 2], 0.0)
    rows = np.where(seen[..., None, None], rows, 0.0)
    def errors_of(points: np.ndarray) -> np.ndarray:
        return np.stack([np.linalg.norm(cam.project(np.nan_to_num(points)) - v[..., :2], axis=-1)
                         for cam, v in zip(cameras, views)], axis=-1)                 # (F, K, V)

    points, ok = _solve(rows, weights)
    view_error = errors_of(points)
    for _ in range(max(len(views) - 2, 0)):
        used = weights > 0
        candidates = (used.sum(axis=-1) >= 3) & ok
        if not candidates.any():
            break
        # Leave each view out in turn: the one whose absence leaves the others agreeing best is the suspect.
        best_rest = np.full(ok.shape, np.inf)
        best_view = np.zeros(ok.shape, int)
        best_held = np.zeros(ok.shape)
        for v in range(len(views)):
            trial = weights.copy()
            trial[..., v] = 0.0
            p_v, ok_v = _solve(rows, trial)
            e_v = errors_of(p_v)
            rest = np.sum(np.where(trial > 0, e_v, 0.0), axis=-1) / np.maximum((trial > 0).sum(-1), 1)
            better = used[..., v] & ok_v & (rest < best_rest)
            best_rest = np.where(better, rest, best_rest)
            best_view = np.where(better, v, best_view)
            best_held = np.where(better, e_v[..., v], best_held)
        drop = candidates & (best_held > outlier_px) & (best_held > outlier_ratio * np.maximum(best_rest, 1.0))
        if not drop.any():
            break
        f, k = np.nonzero(drop)
        weights[f, k, best_view[f, k]] = 0.0
        points, ok = _solve(rows, weights)
        view_error = errors_of(points)
    if polish:
        points = polish_points(cameras, stack[..., :2], weights, points)
        view_error = errors_of(points)
    used = weights > 0
    view_error = np.where(seen, view_error, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        error = np.where(ok, np.sum(np.where(used, view_error, 0.0), axis=-1) / np.maximum(used.sum(-1), 1), np.nan)
    return Triangulation(points=points, error=error, names=tuple(names), used=used & ok[..., None],
                         view_error=view_error)


def triangulate(cameras: dict[str, Camera], front: np.ndarray, side: np.ndarray, names: tuple[str, ...],
                *, min_confidence: float = 0.05) -> Triangulation:
    """:func:`triangulate_views` of the paper's two views (``cameras["front"]``, ``cameras["side"]``).

    Parameters
    ----------
    front, side : array_like, shape (F, K, 3)
        Pixel x, y and confidence per keypoint.
    """
    front = np.asarray(front, dtype=np.float64)
    side = np.asarray(side, dtype=np.float64)
    if front.shape != side.shape:
        raise ValidationError(f"the views have {front.shape[0]} and {side.shape[0]} frames (or different layouts); "
                              f"they must be synchronized")
    return triangulate_views([cameras["front"], cameras["side"]], [front, side], names,
                             min_confidence=min_confidence)


#: Keypoint -> the keypoint it hangs from, for completing a joint seen in one view only (parents first).
KEYPOINT_PARENTS = {"LHip": "RHip", "RHip": "LHip", "LShoulder": "RShoulder", "RShoulder": "LShoulder",
                    "LElbow": "LShoulder", "RElbow": "RShoulder",
                    "LWrist": "LElbow", "RWrist": "RElbow", "LKnee": "LHip",
                    "RKnee": "RHip", "LAnkle": "LKnee", "RAnkle": "RKnee", "LBigToe": "LAnkle", "RBigToe": "RAnkle",
                    "LEar": "Nose", "REar": "Nose"}
_MIRROR = {n: ("R" + n[1:] if n[0] == "L" else "L" + n[1:]) for n in KEYPOINT_PARENTS}


def _ray(camera: Camera, pixel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Origin and unit direction of the world line that projects to ``pixel``."""
    if camera.model == "orthographic":
        local = np.array([(pixel[0] - camera.t[0]) / camera.scale, (pixel[1] - camera.t[1]) / camera.scale, 0.0])
        return camera.R.T @ local, camera.R.T @ np.array([0.0, 0.0, 1.0])
    import cv2

    undistorted = cv2.undistortPoints(pixel.reshape(1, 1, 2), camera.K,  # type: ignore[arg-type]  # None: no
                                      camera.dist).reshape(2)                # distortion, for cv2 too
    direction = camera.R.T @ np.array([undistorted[0], undistorted[1], 1.0])
    return -camera.R.T @ camera.t, direction / np.linalg.norm(direction)


def complete_one_view(tri: Triangulation, cameras: dict[str, Camera], front: np.ndarray, side: np.ndarray,
                      *, min_confidence: float = 0.05) -> tuple[np.ndarray, int]:
    """:func:`complete_from_one_view` of the paper's front and side views."""
    return complete_from_one_view(tri, [cameras["front"], cameras["side"]], [front, side],
                                  min_confidence=min_confidence)


def complete_from_one_view(tri: Triangulation, cameras: Sequence[Camera], views: Sequence[np.ndarray], *,
                           min_confidence: float = 0.05) -> tuple[np.ndarray, int]:
    """Joints seen in one view only, placed on that view's ray at their bone length from their parent.

    Bone lengths are the median over frames where both ends were triangulated (else the
    mirror side's). Of the two points at that distance, the one nearer the joint's position
    in the previous frame wins (at first, the one nearer the mirror joint's depth).
    Returns the completed points and how many joint-frames were completed.
    """
    names = tri.names
    points = tri.points.copy()
    index = {n: i for i, n in enumerate(names)}

    def position(name: str, f: int) -> np.ndarray:
        if name == "MidHip" and name not in index:
            return (points[f, index["LHip"]] + points[f, index["RHip"]]) / 2
        if name == "Neck" and name not in index:
            return (points[f, index["LShoulder"]] + points[f, index["RShoulder"]]) / 2
        return points[f, index[name]]

    lengths = {}
    for name, parent in KEYPOINT_PARENTS.items():
        if name in index and (parent in index or parent in ("MidHip", "Neck")):
            d = np.array([np.linalg.norm(position(name, f) - position(parent, f)) for f in range(points.shape[0])])
            d = d[np.isfinite(d)]
            if d.size:
                lengths[name] = float(np.median(d))
    completed = 0
    previous: dict[str, np.ndarray] = {}
    for f in range(points.shape[0]):
        for name, parent in KEYPOINT_PARENTS.items():
            if name not in index:
                continue
            k = index[name]
            if np.all(np.isfinite(points[f, k])):
                previous[name] = points[f, k]
                continue
            length = lengths.get(name, lengths.get(_MIRROR[name]))
            base = position(parent, f) if (parent in index or parent in ("MidHip", "Neck")) else None
            seen = [(cam, arr[f, k]) for cam, arr in zip(cameras, views) if arr[f, k, 2] > min_confidence]
            if base is None or not np.all(np.isfinite(base)) or len(seen) != 1:
                continue
            origin, direction = _ray(seen[0][0], seen[0][1][:2])
            if length is None:  # never seen whole (a far-side hip): as deep along the ray as its partner
                along = float((base - origin) @ direction)
                points[f, k] = previous[name] = origin + along * direction
                completed += 1
                continue
            # |origin + s d - base| = length
            w = origin - base
            b = float(w @ direction)
            disc = b * b - (float(w @ w) - length * length)
            s0 = -b
            if disc >= 0:
                candidates = [origin + (s0 - np.sqrt(disc)) * direction, origin + (s0 + np.sqrt(disc)) * direction]
            else:  # the ray passes farther than the bone length: take its nearest point
                candidates = [origin + s0 * direction]
            if name in previous:
                guide = previous[name]
            else:
                mirror = index.get(_MIRROR[name])
                guide = points[f, mirror] if mirror is not None and np.all(np.isfinite(points[f, mirror])) else base
            best = min(candidates, key=lambda c: float(np.linalg.norm(c - guide)))
            points[f, k] = best
            previous[name] = best
            completed += 1
    return points, completed
