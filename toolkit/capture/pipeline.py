"""From views of keypoints to Euler tracks with a quality report: triangulate, complete, filter, solve, resample."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..canonical import canonical_skeleton
from ..conventions import DEFAULT_FPS
from ..errors import ValidationError
from ..model.camera import Camera
from ..model.keypoints import LAYOUTS
from ..model.tracks import EulerTracks
from ..ops.resample import frame_times, sample_quaternions
from ..transforms import matrix_to_euler, matrix_to_quat, quat_to_matrix
from .bones import limb_length_spread
from .filters import fill_gaps, one_euro
from .keyframes import parse_keyframe_mode, select_keyframes
from .solve import apply_limits, solve_angles

#: How long (seconds) the torso's directions are smoothed over before the spine is solved (see
#: :func:`.solve.smooth_directions`); limbs are not smoothed.
TORSO_SMOOTHING_S = 0.2
#: Keypoints jittering more than this (meters, see :func:`keypoint_jitter`; 3 mm is about 0.7 degrees on
#: a 25 cm bone, frame to frame) get a ``hint`` in the report: ``--keyframes auto`` bounds its error
#: against the per-frame solve, noise included, so it keeps most frames; ``--smooth`` filters first.
JITTER_HINT_M = 0.003


def keypoint_jitter(points: np.ndarray) -> float:
    """The keypoints' frame-to-frame noise (meters, a standard deviation) from (F, K, 3) 3D points.

    The median over keypoints and axes of the robust spread (1.4826 MAD) of the second
    differences, over sqrt(6) (white noise of deviation s has second differences of deviation
    s sqrt(6)); smooth motion's second differences are its acceleration times the frame
    time squared, small for the many slow keypoints. NaN when fewer than 3 frames.
    """
    second = np.diff(points, n=2, axis=0)
    spread = []
    for k in range(second.shape[1]):
        for c in range(3):
            v = second[:, k, c]
            v = v[np.isfinite(v)]
            if v.size:
                spread.append(1.4826 * np.median(np.abs(v - np.median(v))))
    return float(np.median(spread) / np.sqrt(6)) if spread else float("nan")


def smooth_points(points: np.ndarray, window: int) -> np.ndarray:
    """3D keypoints (F, K, 3) smoothed over time: Savitzky-Golay (order 2) over ``window`` frames (odd);
    keypoints never seen stay NaN; fewer frames than the window: as they are."""
    points = points.copy()
    if window < 5 or points.shape[0] < window:
        return points
    from scipy.signal import savgol_filter

    whole = np.all(np.isfinite(points), axis=(0, 2))
    points[:, whole] = savgol_filter(points[:, whole], window, 2, axis=0, mode="interp")
    return points
from .triangulate import complete_from_one_view, error_summary, median_px, triangulate_views


@dataclass
class CaptureResult:
    """Euler tracks recovered from the views, with a quality report."""

    tracks: EulerTracks
    keyframes: np.ndarray
    report: dict = field(default_factory=dict)
    points: np.ndarray | None = None      # (F, K, 3) the triangulated (and completed) keypoints, meters; NaN: missing
    names: tuple[str, ...] = ()            # their keypoint names
    points_fps: float | None = None        # their rate, the views' (frame f at f / points_fps)



def capture_tracks(cameras: dict[str, Camera], front: np.ndarray, side: np.ndarray, layout: str, *,
                   video_fps: float, fps: float = DEFAULT_FPS, keyframe_mode: str = "auto",
                   smooth: str | None = None,
                   limits: dict[str, dict[str, tuple[float, float]]] | None = None) -> CaptureResult:
    """Euler tracks at ``fps`` from the paper's two synchronized views (``cameras["front"]``, ``cameras["side"]``),
    see :func:`capture_views`.

    Example
    -------
    Two orthographic views of the canonical figure waving, back to tracks:

    >>> import numpy as np
    >>> from toolkit.canonical import canonical_skeleton
    >>> from toolkit.creation import wave_motion
    >>> from toolkit.capture.sites import keypoint_positions
    >>> from toolkit.model.camera import FRONT_R, SIDE_R, Camera
    >>> cameras = {name: Camera(name, "orthographic", (1280, 720), R, np.array([640, 700, 0.0]), scale=350.0)
    ...            for name, R in (("front", FRONT_R), ("side", SIDE_R))}
    >>> points = keypoint_positions(canonical_skeleton(), wave_motion(seconds=2.0), "body25")
    >>> front, side = (np.concatenate([px, np.ones(px.shape[:2] + (1,))], axis=-1)
    ...                for px in (cameras["front"].project(points), cameras["side"].project(points)))
    >>> result = capture_tracks(cameras, front, side, "body25", video_fps=25)
    >>> result.tracks.times.size, result.report["reprojection_px"]["median"] < 1e-6
    (51, True)
    """
    return capture_views([cameras["front"], cameras["side"]], [front, side], layout, video_fps=video_fps, fps=fps,
                         keyframe_mode=keyframe_mode, smooth=smooth, limits=limits)


def capture_views(cameras: Sequence[Camera], views: Sequence[np.ndarray], layout: str, *,
                  video_fps: float, fps: float = DEFAULT_FPS, keyframe_mode: str = "auto",
                  smooth: str | None = None,
                  limits: dict[str, dict[str, tuple[float, float]]] | None = None,
                  fix_mirrors: bool = False, triangulation: str = "dlt") -> CaptureResult:
    """Euler tracks at ``fps`` from two or more synchronized views of keypoints, each with its camera.

    Optionally swaps back views the detector mirrored (left <-> right, :mod:`.mirror`),
    triangulates every frame over all views that see a joint (outlier views dropped,
    :func:`.triangulate.triangulate_views`), completes joints seen in one view only, fills
    short gaps, solves the joint rotations at every frame (from directions, on the
    canonical figure's proportions), keeps the keyframes
    ``keyframe_mode`` asks for (``auto[:DEGREES]``: the fewest whose slerp stays within the
    tolerance at p95 of the joints' world rotations solved at every frame, the same solve
    ``all`` keeps, see :mod:`.keyframes`; keypoints are smoothed only as ``smooth`` asks, and
    the report's ``hint`` suggests it when they jitter by more than ``JITTER_HINT_M``),
    slerps them to frames ``j / fps`` and returns the
    tracks (degrees, order ZYX, rotations from the canonical T-pose; hip translation
    offsets from its rest, scaled to the canonical figure by leg length, see
    :func:`body_scale`). The report checks the facing at every keyframe (:func:`check_facing`).

    Parameters
    ----------
    views : sequence of (F, K, 3) arrays
        Pixel x, y and confidence per keypoint of ``layout``, one array per camera.
    video_fps : float
        The views' frame rate (any; the tracks come out at ``fps``).
    triangulation : str
        ``"dlt"``: each joint and frame on its own (the points as the views give them);
        ``"optimize"``: the DLT refined over the whole clip with constant segment lengths and
        smooth motion as soft priors (:func:`.optimize.optimize_triangulation`; ``toolkit
        track``'s default). The report keeps the DLT's reprojection and limb-length spread
        (``reprojection_px_dlt``, ``limb_lengths_dlt``) beside those of the points used.
    """
    views = [np.asarray(v, dtype=np.float64) for v in views]
    cameras = list(cameras)
    front = views[0]
    mirrored = np.zeros((views[0].shape[0], len(views)), bool)
    if fix_mirrors:
        from .mirror import fix_mirrored_views

        views, mirrored = fix_mirrored_views(cameras, views, layout)
    parse_keyframe_mode(keyframe_mode)
    names = LAYOUTS[layout]
    if triangulation not in ("dlt", "optimize"):
        raise ValidationError(f"triangulation must be dlt or optimize, not {triangulation!r}")
    if smooth not in (None, "none", "savgol", "one-euro"):
        raise ValidationError(f"--smooth must be none, savgol or one-euro, not {smooth!r}")
    tri = triangulate_views(cameras, views, names)
    dlt = tri
    optimized = None
    if triangulation == "optimize":
        from dataclasses import replace

        from .optimize import optimize_triangulation, reprojection_of

        optimized = optimize_triangulation(cameras, views, names, tri.points, tri.used, fps=video_fps)
        view_error, error = reprojection_of(cameras, views, optimized.points, tri.used,
                                            np.isfinite(tri.view_error))
        tri = replace(tri, points=optimized.points, error=error, view_error=view_error)
    points, completed = complete_from_one_view(tri, cameras, views)
    triangulated = points.copy()
    points = fill_gaps(points)
    if smooth == "savgol":
        points = smooth_points(points, 7)   # keypoints never seen (BlazePose has no small toes) stay NaN
    elif smooth == "one-euro":
        points = one_euro(points, video_fps)
    jitter = keypoint_jitter(points)
    skel = canonical_skeleton()
    body = body_scale(points, names, skel)
    torso_window = int(round(TORSO_SMOOTHING_S * video_fps)) // 2 * 2 + 1
    local, offsets, solved = solve_angles(points, names, skeleton=skel, root_scale=body["root_scale"],
                                          floor=body["floor_m"], torso_window=torso_window)
    solved_index = [skel.index(joint) for joint in solved]
    keys = select_keyframes(points.shape[0], keyframe_mode, local[:, solved_index], offsets,
                            parents=_solved_parents(skel, solved_index))
    key_times = keys / video_fps
    times = frame_times(float(key_times[0]), float(key_times[-1]), fps)
    columns, values = ["hip.tx", "hip.ty", "hip.tz"], [np.stack([np.interp(times, key_times, offsets[keys, c])
                                                                  for c in range(3)], axis=1)]
    for joint in solved:
        j = skel.index(joint)
        quats = sample_quaternions(key_times, matrix_to_quat(local[keys, j]), times)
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
    report = {"frames": int(front.shape[0]), "views": len(views), "keyframes": keys.tolist(),
              "keyframe_count": int(keys.size),
              "keypoint_jitter_mm": round(1000 * jitter, 2) if np.isfinite(jitter) else None,
              "solved_joints": solved,
              "body": {k: (round(v, 4) if isinstance(v, float) else v) for k, v in body.items()},
              "completed_from_one_view": completed, "clamped_to_limits": clamped,
              "reprojection_px": error_summary(tri.error),
              "missing": {n: int(np.sum(~np.isfinite(tri.points[:, k, 0]))) for k, n in enumerate(names)
                          if np.any(~np.isfinite(tri.points[:, k, 0]))},
              "bone_lengths": lengths,
              "per_view": [{"reprojection_px": median_px(tri.view_error[..., v][tri.used[..., v]]),
                            "dropped_as_outlier": int(np.sum(~tri.used[..., v] & np.isfinite(tri.view_error[..., v])
                                                             & np.isfinite(tri.points[..., 0]))),
                            "mirrored_frames": int(mirrored[:, v].sum())} for v in range(len(views))]}
    if optimized is not None:
        # What the plain DLT gave, beside the optimized points' figures above.
        report["triangulation"] = optimized.report
        report["reprojection_px_dlt"] = error_summary(dlt.error)
        report["limb_lengths_dlt"] = limb_length_spread(dlt.points, names)
        jitter_dlt = keypoint_jitter(dlt.points)
        report["keypoint_jitter_mm_dlt"] = round(1000 * jitter_dlt, 2) if np.isfinite(jitter_dlt) else None
    warnings = []
    median = report["reprojection_px"]["median"]
    if median is not None and median > 20:
        warnings.append(f"median reprojection error {median:.1f} px: the calibration does not match "
                        f"the views (swapped front and side?)")
    if smooth in (None, "none") and np.isfinite(jitter) and jitter > JITTER_HINT_M:
        report["hint"] = (f"the keypoints jitter by {1000 * jitter:.1f} mm from frame to frame: --keyframes auto "
                          f"bounds its error against every frame's solve, noise included, so it keeps most frames; "
                          f"--smooth savgol or one-euro filters the keypoints first")
    facing, facing_warnings = check_facing(points[keys], names, keys)
    report["facing"] = facing
    warnings += facing_warnings
    if warnings:
        report["warning"] = "; ".join(warnings)
    return CaptureResult(tracks=tracks, keyframes=keys, report=report, points=triangulated, names=names,
                         points_fps=video_fps)


def _solved_parents(skeleton, solved_index: list[int]) -> list[int]:
    """Each solved joint's nearest solved ancestor, as an index into ``solved_index`` (-1: none); the joints
    between them stay at rest, so composing the solved ones alone gives their world rotations."""
    position = {j: i for i, j in enumerate(solved_index)}
    out = []
    for j in solved_index:
        p = skeleton.parents[j]
        while p >= 0 and p not in position:
            p = skeleton.parents[p]
        out.append(position[p] if p >= 0 else -1)
    return out


def body_scale(points: np.ndarray, names: tuple[str, ...], skeleton) -> dict:
    """How the subject's size maps onto the figure's, from 3D keypoints (F, K, 3), any number of views.

    ``subject_leg_m``: the median hip-knee plus knee-ankle distance (both legs' mean);
    ``root_scale``: the figure's leg (thigh plus shin, rest) over it; ``floor_m``: the
    subject's ankle height on the ground: the lower ankle's at the frames where the subject
    stands straight (hips at least 97 % of a leg above it; ``upright_frames``), their lower
    10th percentile so a jump's apex does not lift it; with no such frame, the 10th percentile of
    the lower ankle over all frames. Without legs, scale 1 and the figure's own ankle height.
    """
    rest = skeleton.rest_positions()
    figure_leg = float(np.mean([np.linalg.norm(rest[skeleton.index(f"{s}Thigh")] - rest[skeleton.index(f"{s}Shin")])
                                + np.linalg.norm(rest[skeleton.index(f"{s}Shin")] - rest[skeleton.index(f"{s}Foot")])
                                for s in "lr"]))
    ankle = float(np.mean([rest[skeleton.index(f), 1] for f in ("lFoot", "rFoot")]))
    index = {n: i for i, n in enumerate(names)}
    legs = []
    for side in "LR":
        hip, knee, foot = (f"{side}Hip", f"{side}Knee", f"{side}Ankle")
        if {hip, knee, foot} <= set(index):
            upper = np.linalg.norm(points[:, index[hip]] - points[:, index[knee]], axis=1)
            lower = np.linalg.norm(points[:, index[knee]] - points[:, index[foot]], axis=1)
            both = upper + lower
            if np.isfinite(both).any():
                legs.append(float(np.nanmedian(both)))
    ankles = [index[a] for a in ("LAnkle", "RAnkle") if a in index]
    if not legs or not ankles:
        return {"subject_leg_m": None, "figure_leg_m": round(figure_leg, 4), "root_scale": 1.0, "floor_m": ankle}
    subject_leg = float(np.mean(legs))
    lowest = np.nanmin(points[:, ankles, 1], axis=1)
    hips = [index[h] for h in ("LHip", "RHip") if h in index]
    upright = np.nanmean(points[:, hips, 1], axis=1) - lowest >= 0.97 * subject_leg
    # The floor where the subject stands straight (a jump's apex is higher and rarer: a low percentile),
    # else under the lower ankle most of the time.
    floor = np.nanpercentile(lowest[upright], 10) if upright.any() else np.nanpercentile(lowest, 10)
    return {"subject_leg_m": round(subject_leg, 4), "figure_leg_m": round(figure_leg, 4),
            "root_scale": figure_leg / subject_leg, "floor_m": float(floor), "upright_frames": int(upright.sum())}


def _horizontal(v: np.ndarray) -> np.ndarray:
    v = v.copy()
    v[..., 1] = 0.0
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / norm


def check_facing(points: np.ndarray, names: tuple[str, ...], frames: np.ndarray) -> tuple[dict, list[str]]:
    """Where the subject faces at each keyframe, and whether its body is mirrored there.

    ``points`` (K, N, 3) are the 3D keypoints at the keyframes ``frames``. The facing
    is left (the hips, else the shoulders) crossed with up (hips to neck), as a yaw
    from +Z in degrees: a subject who turns just turns. A body whose left-right disagrees
    with where its nose (ahead of the ears, else of the neck) and big toes (ahead of the
    ankles) point is mirrored: what swapped front and side views of an orthogonal rig
    give (a reflection, which reprojects perfectly), or a detector's left-right swap.
    Returns the report part and the warnings.
    """
    index = {n: i for i, n in enumerate(names)}

    def at(name: str) -> np.ndarray | None:
        if name in index:
            return points[:, index[name]]
        pair = {"MidHip": ("LHip", "RHip"), "Neck": ("LShoulder", "RShoulder")}.get(name)
        if pair and set(pair) <= set(index):
            return (points[:, index[pair[0]]] + points[:, index[pair[1]]]) / 2
        return None

    left = None
    for a, b in (("LHip", "RHip"), ("LShoulder", "RShoulder")):
        if a in index and b in index:
            left = points[:, index[a]] - points[:, index[b]]
            break
    hip, neck = at("MidHip"), at("Neck")
    if left is None or hip is None or neck is None:
        return {}, []
    forward = _horizontal(np.cross(left, neck - hip))
    yaw = np.degrees(np.arctan2(forward[:, 0], forward[:, 2]))
    evidence = np.zeros(points.shape[0])
    weights = np.zeros(points.shape[0])
    head = at("Nose")
    lear, rear = at("LEar"), at("REar")
    base = (lear + rear) / 2 if lear is not None and rear is not None else neck
    cues = [(head, base, 1.0)] if head is not None else []
    cues += [(at(f"{s}BigToe"), at(f"{s}Ankle"), 0.5) for s in "LR" if at(f"{s}BigToe") is not None
             and at(f"{s}Ankle") is not None]
    for tip, root, weight in cues:
        cos = np.sum(_horizontal(tip - root) * forward, axis=-1)
        ok = np.isfinite(cos)
        evidence[ok] += weight * cos[ok]
        weights[ok] += weight
    known = weights > 0
    mirrored = known & (evidence < -0.25 * weights)
    report = {"yaw_deg": [round(float(v), 1) if np.isfinite(v) else None for v in yaw],
              "turned_deg": round(float(np.ptp(np.unwrap(np.radians(yaw[np.isfinite(yaw)]))) * 180 / np.pi), 1)
              if np.isfinite(yaw).any() else None,
              "mirrored_keyframes": [int(f) for f in np.asarray(frames)[mirrored]],
              "checked_keyframes": int(known.sum())}
    warnings = []
    if known.any() and mirrored.sum() > 0.5 * known.sum():
        warnings.append(f"the body is mirrored in {int(mirrored.sum())} of {int(known.sum())} keyframes (its left "
                        f"and right disagree with where the nose and toes point): front and side views swapped, "
                        f"or a wrong R")
    elif mirrored.any():
        shown = ", ".join(str(f) for f in report["mirrored_keyframes"][:10])
        warnings.append(f"the body looks mirrored at frames {shown}: left and right keypoints swapped by the "
                        f"detector?")
    return report, warnings
