"""One camera only (a phone video): BlazePose's own metric 3D landmarks lifted into world points and tracks.

BlazePose estimates, per frame, 3D landmarks in meters around the midpoint of the hips,
in the camera's axes (x right, y down, z away). With the camera's calibration, each
keypoint is put on the ray through its pixel at the hips' depth (where the landmarks'
metric spread matches the image's) plus BlazePose's depth of that landmark relative to the
hips: the image gives the directions, the detector the relative depths. Then, frame by
frame, the depths along those rays are fitted (:func:`fit_segment_depths`) so that the
limbs and the torso's sides keep their median lengths over the clip (each leg's thigh and shin
one common length) while each segment's
depth difference stays close to BlazePose's (the less visible its ends, the looser). A
foreshortened limb in the image then gets the depth its length implies, where BlazePose
alone tends to flatten it. Without a calibration, the landmarks are used as they are, the
camera taken as level and looking along the world's -Z (the subject faces it), and the
hips stay at the origin.

Limitation (said in the report): a single view cannot resolve depth. Which way a limb
points, toward the camera or away, and how far, come from a learned prior (the lengths
only bound how far), so depth is much less certain than triangulation from two views, and
the root does not travel without a calibration.
"""
from __future__ import annotations

import numpy as np

from ..conventions import DEFAULT_FPS
from ..model.camera import FRONT_R, SIDE_R, Camera
from ..model.keypoints import LAYOUTS
from .detect import Detection, to_layout, world_to_layout
from .detectors import DETECTORS
from .pipeline import CaptureResult, capture_views

LIMITATION = ("one view: a single view cannot resolve depth; it is BlazePose's learned estimate held to constant "
              "limb lengths, not triangulated (elbow and knee flexion within a median 7.5-9.7 degrees of a four-view "
              "reconstruction on real footage, a limb turned away from the camera up to 29 degrees off; body "
              "heading and root depth much less certain)")

#: The segments whose lengths :func:`fit_segment_depths` holds at their clip medians: the limbs and the torso's sides.
FIT_SEGMENTS: tuple[tuple[str, str], ...] = (
    ("LShoulder", "LElbow"), ("LElbow", "LWrist"), ("RShoulder", "RElbow"), ("RElbow", "RWrist"),
    ("LHip", "LKnee"), ("LKnee", "LAnkle"), ("RHip", "RKnee"), ("RKnee", "RAnkle"),
    ("LShoulder", "RShoulder"), ("LHip", "RHip"), ("LShoulder", "LHip"), ("RShoulder", "RHip"))


def lifted_points(detection: Detection, camera: Camera | None = None, layout: str = "body25",
                  *, fix_mirrors: bool = True, fit: bool = True) -> np.ndarray:
    """World points (F, K, 3), meters, of one view; NaN where no person was found.

    With a pinhole camera each keypoint lies on the ray through its pixel, at the hips'
    depth plus BlazePose's own depth of that landmark relative to the hips (the image gives
    the directions, the detector only the relative depths); the hips' depth is where the
    landmarks' metric spread matches their spread in pixels; with ``fit``, the depths are then
    fitted to constant limb lengths (:func:`fit_segment_depths`). Without one, BlazePose's metric
    landmarks as they are, the camera taken as level and looking along -Z. Frames whose
    labels jump to the other side (the detector mirrored the body) are swapped back by
    continuity with the frame before.
    """
    import cv2

    local = world_to_layout(detection.world, layout)                       # (F, K, 3) camera axes, hip-centred
    pixels = to_layout(detection.keypoints, layout)
    if fix_mirrors:
        pixels, local = _unmirror_by_continuity(pixels, local, layout)
    if camera is None or camera.model != "pinhole":
        R = camera.R if camera is not None else FRONT_R
        return local @ R                                                    # R.T @ p, per point
    f = float(np.sqrt(camera.K[0, 0] * camera.K[1, 1]))
    depth = np.full(local.shape[:2], np.nan)
    for i in range(local.shape[0]):
        ok = (pixels[i, :, 2] > 0.3) & np.all(np.isfinite(local[i]), axis=1)
        if ok.sum() < 4:
            continue
        spread_px = np.sqrt(np.sum(np.var(pixels[i, ok, :2], axis=0)))
        spread_m = np.sqrt(np.sum(np.var(local[i, ok, :2], axis=0)))
        if spread_px <= 0 or spread_m <= 0:
            continue
        depth[i] = f * spread_m / spread_px + local[i, :, 2]                # (K,) along the optical axis
    rays = cv2.undistortPoints(pixels[..., :2].reshape(-1, 1, 2).astype(np.float64), camera.K,
                               camera.dist).reshape(pixels.shape[:2] + (2,))
    rays = np.concatenate([rays, np.ones(rays.shape[:2] + (1,))], axis=-1)  # (F, K, 3), z = 1
    if fit:
        depth = fit_segment_depths(rays, depth, local[..., 2], pixels[..., 2], LAYOUTS[layout])
    out = (rays * depth[..., None] - camera.t) @ camera.R                  # R.T @ (p - t)
    out[~np.all(np.isfinite(local), axis=-1)] = np.nan
    return out


#: Groups of :data:`FIT_SEGMENTS` held at one common length, the mean of their clip medians: each leg's thigh
#: (hip to knee) and shin (knee to ankle), anatomically about as long as each other (Winter's segment table:
#: 0.245 and 0.246 of the body's height). One view often places the knee a few centimeters up or down the leg
#: (it cannot see where along the leg the joint is when the leg points at it), which lengthens one of the two
#: and shortens the other; their sum is robust to that. The arms are not pooled: the upper arm is longer.
EQUAL_SEGMENTS: tuple[tuple[tuple[str, str], ...], ...] = (
    (("LHip", "LKnee"), ("LKnee", "LAnkle")), (("RHip", "RKnee"), ("RKnee", "RAnkle")))


def fit_segment_depths(rays: np.ndarray, depth: np.ndarray, relative_depth: np.ndarray, confidence: np.ndarray,
                       names: tuple[str, ...] | list[str], *, depth_sigma: float = 0.1, length_sigma: float = 0.02,
                       iterations: int = 60, lengths: np.ndarray | None = None,
                       equal: tuple[tuple[tuple[str, str], ...], ...] = EQUAL_SEGMENTS) -> np.ndarray:
    """Depths (F, K) along the keypoints' rays that keep the limbs at their clip-median lengths.

    ``rays`` (F, K, 3) are the keypoints' viewing rays in the camera's axes, scaled to z = 1;
    ``depth`` (F, K), meters along the optical axis, is the start (a point is ``rays * depth``);
    ``relative_depth`` (F, K), meters, is the detector's depth of each keypoint (only its
    differences along a segment count); ``confidence`` (F, K) in [0, 1] its visibility.

    Per frame, a Levenberg-Marquardt least-squares fit of the depths of the keypoints of
    :data:`FIT_SEGMENTS` (all frames at once, vectorized) to three terms: each segment's
    length against its median over the clip's starting points (``length_sigma`` meters),
    each segment's depth difference against the detector's (``depth_sigma`` meters, times
    the smaller confidence of its ends squared: an occluded limb follows its length more),
    and the mean depth against the start's (the scale stays). The points stay on their rays,
    so the image is matched exactly. A keypoint outside the segments (head, neck, mid-hip,
    hands, feet) moves in depth with the keypoints it hangs from. Frames where a segment's
    keypoint is missing (NaN) keep their starting depths. ``lengths`` (S,), meters, one per
    segment of :data:`FIT_SEGMENTS` present in ``names``, replaces the clip medians. Without it, the
    segments of each group of ``equal`` (default :data:`EQUAL_SEGMENTS`: thigh and shin) share the mean of
    their clip medians.
    """
    names = list(names)
    segments = [(a, b) for a, b in FIT_SEGMENTS if a in names and b in names]
    fitted = sorted({names.index(n) for seg in segments for n in seg})
    if not segments:
        return depth.copy()
    column = {k: i for i, k in enumerate(fitted)}
    a = np.array([column[names.index(s[0])] for s in segments])
    b = np.array([column[names.index(s[1])] for s in segments])
    n_seg, n_key = len(segments), len(fitted)
    R = rays[:, fitted]
    z0 = depth[:, fitted]
    frames = np.all(np.isfinite(z0), axis=1) & np.all(np.isfinite(R), axis=(1, 2)) \
        & np.all(np.isfinite(relative_depth[:, fitted]), axis=1)
    out = depth.copy()
    if not frames.any():
        return out
    R, z0 = R[frames], z0[frames]
    rel = relative_depth[frames][:, fitted]
    conf = np.clip(np.nan_to_num(confidence[frames][:, fitted]), 0.0, 1.0)
    weight = np.minimum(conf[:, a], conf[:, b]) ** 2 / depth_sigma                 # (n, S)
    start = R * z0[..., None]
    if lengths is None:
        lengths = np.median(np.linalg.norm(start[:, a] - start[:, b], axis=-1), axis=0)  # (S,)
        for group in equal:
            members = [segments.index(g) for g in group if g in segments]
            if len(members) == len(group) > 1:
                lengths[members] = lengths[members].mean()
    target = rel[:, a] - rel[:, b]
    mean0 = z0.mean(axis=1)
    rows = np.arange(n_seg)
    n = z0.shape[0]

    def residuals(z):
        X = R * z[..., None]
        d = X[:, a] - X[:, b]
        length = np.maximum(np.linalg.norm(d, axis=-1), 1e-9)
        u = d / length[..., None]
        J = np.zeros((n, 2 * n_seg + 1, n_key))
        J[:, rows, a] = np.sum(u * R[:, a], axis=-1) / length_sigma
        J[:, rows, b] -= np.sum(u * R[:, b], axis=-1) / length_sigma
        J[:, n_seg + rows, a] = weight
        J[:, n_seg + rows, b] = -weight
        J[:, -1, :] = 1.0 / n_key / 0.01
        e = np.concatenate([(length - lengths) / length_sigma, (z[:, a] - z[:, b] - target) * weight,
                            ((z.mean(axis=1) - mean0) / 0.01)[:, None]], axis=1)
        return e, J

    # A hand-written loop on purpose, not scipy.optimize.least_squares (measured 2026-12-15 on the demo's four
    # cameras, docs/capture.md): one least_squares call over all frames (trf, LSMR on the block-sparse Jacobian,
    # the same residuals) shares one trust region between the frames: it stops at its 60-evaluation cap in 3 of
    # the 4 cameras and takes 0.12 s against this loop's 0.06 s for 100 frames; its points are up to 94 mm
    # (p99 16 mm; 204 mm without the mirror pass) from this loop's, and one bench row moves in its printed digit
    # (cam03 without the mirror pass 7.64 -> 7.65 deg). Neither is the exact answer: at 60 iterations this loop
    # stops up to 96 mm from the per-frame minima (MINPACK per frame at 1e-15); with 1000 iterations it reaches
    # them (within 0.1 mm in 798 of 800 frames, the other two 0.10 and 1.2 mm), the flexion rows then within
    # 0.03 deg of today's.
    z = z0.copy()
    e, J = residuals(z)
    cost = np.sum(e * e, axis=1)
    damping = np.full(n, 1e-3)
    eye = np.eye(n_key)
    stalled = 0
    for _ in range(iterations):
        H = np.einsum("nrk,nrl->nkl", J, J)
        g = np.einsum("nrk,nr->nk", J, e)
        H_damped = H + damping[:, None, None] * np.einsum("nkk->nk", H)[:, :, None] * eye + 1e-9 * eye
        trial = z - np.linalg.solve(H_damped, g[..., None])[..., 0]
        e_t, J_t = residuals(trial)
        cost_t = np.sum(e_t * e_t, axis=1)
        better = cost_t < cost
        gain = np.where(better, (cost - cost_t) / np.maximum(cost, 1e-12), 0.0)
        z[better], e[better], J[better], cost[better] = trial[better], e_t[better], J_t[better], cost_t[better]
        damping = np.where(better, damping / 3, damping * 4)
        stalled = stalled + 1 if gain.max() < 1e-9 else 0
        if stalled >= 5:                                  # no frame improves any more
            break
    fitted_depth = depth[frames].copy()
    fitted_depth[:, fitted] = z
    change = fitted_depth - depth[frames]
    for k, name in enumerate(names):
        if k in column:
            continue
        anchors = [names.index(n) for n in _hangs_from(name) if n in names and names.index(n) in column]
        if anchors:
            fitted_depth[:, k] = depth[frames][:, k] + change[:, anchors].mean(axis=1)
    out[frames] = fitted_depth
    return out


def _hangs_from(name: str) -> tuple[str, ...]:
    """The fitted keypoints whose depth change a keypoint outside :data:`FIT_SEGMENTS` follows."""
    side = name[0] if name[:1] in "LR" and name[1:2].isupper() else ""
    part = name[1:] if side else name
    if part in ("Heel", "BigToe", "SmallToe", "FootIndex"):
        return (side + "Ankle",)
    if part in ("Pinky", "Index", "Thumb"):
        return (side + "Wrist",)
    if name == "MidHip":
        return ("LHip", "RHip")
    return ("LShoulder", "RShoulder")                      # neck and head


def _unmirror_by_continuity(pixels: np.ndarray, local: np.ndarray, layout: str) -> tuple[np.ndarray, np.ndarray]:
    """Swap left and right back in frames where the keypoints jumped to the other side of the body."""
    from ..model.keypoints import mirror_name, mirror_order

    order = list(mirror_order(layout))
    sided = np.array([mirror_name(n) != n for n in LAYOUTS[layout]])
    pixels, local = pixels.copy(), local.copy()
    previous = None
    for i in range(pixels.shape[0]):
        if previous is not None:
            ok = sided & (pixels[i, :, 2] > 0.3) & (previous[:, 2] > 0.3)
            if ok.sum() >= 3:
                kept = np.median(np.linalg.norm(pixels[i, ok, :2] - previous[ok, :2], axis=-1))
                swapped = np.median(np.linalg.norm(pixels[i, order][ok, :2] - previous[ok, :2], axis=-1))
                if swapped < 0.5 * kept:
                    pixels[i], local[i] = pixels[i, order], local[i, order]
        if np.sum(pixels[i, :, 2] > 0.3) >= 3:
            previous = pixels[i]
    return pixels, local


def lift_one_view(detection: Detection, camera: Camera | None = None, *, video_fps: float | None = None,
                  fps: float = DEFAULT_FPS, keyframe_mode: str = "auto", smooth: str | None = None,
                  limits: dict | None = None) -> CaptureResult:
    """Tracks from one video's BlazePose landmarks (see the module's limitation)."""
    names = LAYOUTS["body25"]
    points = lifted_points(detection, camera, "body25")
    # The solver works from views: two exact orthographic views of the lifted points give them back exactly.
    ortho = [Camera("front", "orthographic", (2000, 2000), FRONT_R, np.array([1000.0, 1000, 0]), scale=500.0),
             Camera("side", "orthographic", (2000, 2000), SIDE_R, np.array([1000.0, 1000, 0]), scale=500.0)]
    seen = np.all(np.isfinite(points), axis=-1)
    views = []
    for cam in ortho:
        px = cam.project(np.nan_to_num(points))
        views.append(np.concatenate([px, seen[..., None].astype(float)], axis=-1))
    result = capture_views(ortho, views, "body25", video_fps=video_fps or detection.fps, fps=fps,
                           keyframe_mode=keyframe_mode, smooth=smooth, limits=limits)
    report = {k: v for k, v in result.report.items() if k not in ("reprojection_px", "per_view", "views")}
    report.update(views=1, limitation=LIMITATION, source=str(detection.path),
                  frames_with_person=int(detection.found.sum()), calibrated=camera is not None,
                  depth=("pixel rays, BlazePose's relative depths fitted to clip-median limb and torso lengths"
                         if camera is not None and camera.model == "pinhole"
                         else "BlazePose's metric landmarks as they are")
                  + (" (landmarks averaged with the mirrored frames')" if detection.mirror_pass else ""),
                  flip_test=detection.flip_test,
                  detector=DETECTORS[detection.detector].label,
                  detector_fps=round(detection.keypoints.shape[0] / max(detection.seconds, 1e-9), 1))
    points[~seen] = np.nan
    return CaptureResult(tracks=result.tracks, keyframes=result.keyframes, report=report, points=points,
                         names=names, points_fps=video_fps or detection.fps)
