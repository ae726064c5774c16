"""From views of keypoints to Euler tracks with a quality report: triangulate, complete, filter, solve, resample."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..canonical import canonical_skeleton
from ..conventions import DEFAULT_FPS
from ..errors import ValidationError
from ..model.camera import Camera
from ..model.keypoints import LAYOUTS
from ..model.tracks import EulerTracks
from ..ops.resample import frame_times, sample_quaternions
from ..transforms import matrix_to_euler, matrix_to_quat, quat_to_matrix
from .filters import fill_gaps, one_euro
from .keyframes import keyframes
from .solve import apply_limits, solve_angles
from .triangulate import complete_one_view, triangulate


@dataclass
class CaptureResult:
    """Euler tracks recovered from two views, with a quality report."""

    tracks: EulerTracks
    keyframes: np.ndarray
    report: dict = field(default_factory=dict)



def capture_tracks(cameras: dict[str, Camera], front: np.ndarray, side: np.ndarray, layout: str, *,
                   video_fps: float, fps: float = DEFAULT_FPS, keyframe_mode: str = "auto",
                   smooth: str | None = None,
                   limits: dict[str, dict[str, tuple[float, float]]] | None = None) -> CaptureResult:
    """Euler tracks at ``fps`` from two synchronized views of keypoints.

    Triangulates every frame, fills short gaps, holds bone lengths at their per-subject
    medians (reported), solves the joint rotations at the keyframes, slerps them to frames
    ``j / fps`` and returns the tracks (degrees, order ZYX; hip translation offsets).
    """
    names = LAYOUTS[layout]
    tri = triangulate(cameras, front, side, names)
    if smooth not in (None, "none", "savgol", "one-euro"):
        raise ValidationError(f"--smooth must be none, savgol or one-euro, not {smooth!r}")
    points, completed = complete_one_view(tri, cameras, front, side)
    points = fill_gaps(points)
    if smooth == "savgol" and points.shape[0] >= 7:
        from scipy.signal import savgol_filter

        points = savgol_filter(points, 7, 2, axis=0, mode="interp")
    elif smooth == "one-euro":
        points = one_euro(points, video_fps)
    keys = keyframes(front, side, keyframe_mode)
    local, offsets, solved = solve_angles(points[keys], names)
    skel = canonical_skeleton()
    key_times = keys / video_fps
    times = frame_times(float(key_times[0]), float(key_times[-1]), fps)
    columns, values = ["hip.tx", "hip.ty", "hip.tz"], [np.stack([np.interp(times, key_times, offsets[:, c])
                                                                  for c in range(3)], axis=1)]
    for joint in solved:
        j = skel.index(joint)
        quats = sample_quaternions(key_times, matrix_to_quat(local[:, j]), times)
        angles = np.degrees(matrix_to_euler(quat_to_matrix(quats), "ZYX"))
        columns += [f"{joint}.rx", f"{joint}.ry", f"{joint}.rz"]
        values.append(angles)
    tracks = EulerTracks(times=times, columns=tuple(columns), values=np.hstack(values), fps=fps, order="ZYX",
                         metadata={"source": "toolkit track"})
    clamped = {}
    if limits:
        tracks, clamped = apply_limits(tracks, limits)
    lengths = {}
    for a, b in (("LShoulder", "LElbow"), ("LElbow", "LWrist"), ("RShoulder", "RElbow"), ("RElbow", "RWrist"),
                 ("LHip", "LKnee"), ("LKnee", "LAnkle"), ("RHip", "RKnee"), ("RKnee", "RAnkle")):
        if a in names and b in names:
            d = np.linalg.norm(tri.points[:, names.index(a)] - tri.points[:, names.index(b)], axis=1)
            d = d[np.isfinite(d)]
            if d.size:
                lengths[f"{a}-{b}"] = {"median_m": round(float(np.median(d)), 4),
                                       "spread_m": round(float(np.percentile(d, 95) - np.percentile(d, 5)), 4)}
    finite = tri.error[np.isfinite(tri.error)]
    report = {"frames": int(front.shape[0]), "keyframes": keys.tolist(), "solved_joints": solved,
              "completed_from_one_view": completed, "clamped_to_limits": clamped,
              "reprojection_px": {"median": round(float(np.median(finite)), 3) if finite.size else None,
                                  "p95": round(float(np.percentile(finite, 95)), 3) if finite.size else None},
              "missing": {n: int(np.sum(~np.isfinite(tri.points[:, k, 0]))) for k, n in enumerate(names)
                          if np.any(~np.isfinite(tri.points[:, k, 0]))},
              "bone_lengths": lengths}
    warnings = []
    if finite.size and np.median(finite) > 20:
        warnings.append(f"median reprojection error {np.median(finite):.1f} px: the calibration does not match "
                        f"the views (swapped front and side?)")
    # The subject faces +Z with its left along +X: check the hip line, which a swap of views turns by 90 degrees.
    if {"LHip", "RHip"} <= set(names):
        hips = points[:, names.index("LHip")] - points[:, names.index("RHip")]
        hips = hips[np.all(np.isfinite(hips), axis=1)]
        across = hips.mean(axis=0) if hips.size else np.full(3, np.nan)
        if np.all(np.isfinite(across)) and np.linalg.norm(across) > 0:
            angle = float(np.degrees(np.arccos(np.clip(across[0] / np.linalg.norm(across), -1, 1))))
            report["facing_error_deg"] = round(angle, 2)
            if angle > 45:
                warnings.append(f"the hips run {angle:.0f} degrees away from +X: the subject does not face +Z in this "
                                f"calibration (front and side views swapped, or a wrong R)")
    if warnings:
        report["warning"] = "; ".join(warnings)
    return CaptureResult(tracks=tracks, keyframes=keys, report=report)
