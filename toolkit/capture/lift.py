"""One camera only (a phone video): BlazePose's own metric 3D landmarks lifted into world points and tracks.

BlazePose estimates, per frame, 3D landmarks in meters around the midpoint of the hips,
in the camera's axes (x right, y down, z away). With the camera's calibration, each
keypoint is put on the ray through its pixel at the hips' depth (where the landmarks'
metric spread matches the image's) plus BlazePose's depth of that landmark relative to the
hips: the image gives the directions, the detector the relative depths. Without one, the
landmarks are used as they are, the camera taken as level and looking along the world's
-Z (the subject faces it), and the hips stay at the origin.

Limitation (said in the report): depth comes from a learned prior, not from geometry, so
it is much less certain than triangulation from two views, and the root does not travel
without a calibration.
"""
from __future__ import annotations

import numpy as np

from ..conventions import DEFAULT_FPS
from ..model.camera import FRONT_R, SIDE_R, Camera
from ..model.keypoints import LAYOUTS
from .detect import Detection, to_layout, world_to_layout
from .pipeline import CaptureResult, capture_views

LIMITATION = ("one view: depth is BlazePose's learned estimate, not triangulated (flexion within about 10 degrees "
              "of a multi-view reconstruction, body heading and root depth much less certain)")


def lifted_points(detection: Detection, camera: Camera | None = None, layout: str = "body25",
                  *, fix_mirrors: bool = True) -> np.ndarray:
    """World points (F, K, 3), meters, of one view; NaN where no person was found.

    With a pinhole camera each keypoint lies on the ray through its pixel, at the hips'
    depth plus BlazePose's own depth of that landmark relative to the hips (the image gives
    the directions, the detector only the relative depths); the hips' depth is where the
    landmarks' metric spread matches their spread in pixels. Without one, BlazePose's metric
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
    out = np.full(local.shape, np.nan)
    for i in range(local.shape[0]):
        ok = (pixels[i, :, 2] > 0.3) & np.all(np.isfinite(local[i]), axis=1)
        if ok.sum() < 4:
            continue
        spread_px = np.sqrt(np.sum(np.var(pixels[i, ok, :2], axis=0)))
        spread_m = np.sqrt(np.sum(np.var(local[i, ok, :2], axis=0)))
        if spread_px <= 0 or spread_m <= 0:
            continue
        depth = f * spread_m / spread_px + local[i, :, 2]                   # (K,) along the optical axis
        rays = cv2.undistortPoints(pixels[i, :, :2].reshape(-1, 1, 2).astype(np.float64), camera.K,
                                   camera.dist).reshape(-1, 2)
        cam_points = np.concatenate([rays * depth[:, None], depth[:, None]], axis=1)
        out[i] = (cam_points - camera.t) @ camera.R                         # R.T @ (p - t)
    out[~np.all(np.isfinite(local), axis=-1)] = np.nan
    return out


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
                  detector_fps=round(detection.keypoints.shape[0] / max(detection.seconds, 1e-9), 1))
    points[~seen] = np.nan
    return CaptureResult(tracks=result.tracks, keyframes=result.keyframes, report=report, points=points,
                         names=names, points_fps=video_fps or detection.fps)
