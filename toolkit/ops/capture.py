"""From two views to Euler tracks: triangulate keypoints, fix bone lengths, solve joint angles.

The paper measured each joint's angles in a front and a side keyframe by hand; here the
keypoints come from a detector (or markers), are triangulated with the calibration, and
each limb's rotation is solved from the observed bone directions:

- the pelvis orientation from the two hip points (its X axis) and the spine (its Y axis);
- the chest from the spine and the shoulder line; the neck toward the nose;
- each limb's *swing* from its rest direction to the observed direction in its parent's
  frame (minimal twist), so bone directions are exactly the observed ones;
- angles as ``R = Rz Ry Rx`` in degrees, interpolated to v fps by slerp.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..canonical import canonical_skeleton
from ..conventions import DEFAULT_FPS
from ..errors import ValidationError
from ..io.calibration import Camera
from ..io.keypoints import LAYOUTS
from ..model import Animation, Skeleton
from ..model.tracks import EulerTracks
from ..transforms import matrix_to_euler, matrix_to_quat, quat_to_matrix
from .fk import forward_kinematics
from .resample import frame_times, sample_quaternions
from .retarget import _align

#: Where each keypoint sits on the canonical figure: a joint and an offset in that joint's frame (meters).
KEYPOINT_SITES: dict[str, tuple[str, tuple[float, float, float]]] = {
    "Nose": ("head", (0.0, 0.075, 0.1)), "Neck": ("neck", (0, 0, 0)),
    "RShoulder": ("rShldr", (0, 0, 0)), "RElbow": ("rForeArm", (0, 0, 0)), "RWrist": ("rHand", (0, 0, 0)),
    "LShoulder": ("lShldr", (0, 0, 0)), "LElbow": ("lForeArm", (0, 0, 0)), "LWrist": ("lHand", (0, 0, 0)),
    "RHip": ("rThigh", (0, 0, 0)), "RKnee": ("rShin", (0, 0, 0)), "RAnkle": ("rFoot", (0, 0, 0)),
    "LHip": ("lThigh", (0, 0, 0)), "LKnee": ("lShin", (0, 0, 0)), "LAnkle": ("lFoot", (0, 0, 0)),
    "REye": ("rightEye", (0, 0, 0.02)), "LEye": ("leftEye", (0, 0, 0.02)),
    "REar": ("head", (-0.075, 0.075, 0.0)), "LEar": ("head", (0.075, 0.075, 0.0)),
    "LBigToe": ("lToe", (0.01, -0.01, 0.07)), "RBigToe": ("rToe", (-0.01, -0.01, 0.07)),
    "LSmallToe": ("lToe", (0.04, -0.01, 0.05)), "RSmallToe": ("rToe", (-0.04, -0.01, 0.05)),
    "LHeel": ("lFoot", (0.0, -0.06, -0.05)), "RHeel": ("rFoot", (0.0, -0.06, -0.05)),
}


def keypoint_positions(skeleton: Skeleton, animation: Animation, layout: str = "body25") -> np.ndarray:
    """World positions (F, K, 3) of a layout's keypoints on a posed canonical figure (for synthetic views)."""
    world = forward_kinematics(skeleton, animation)
    names = LAYOUTS[layout]
    out = np.empty((animation.frame_count, len(names), 3))
    for k, name in enumerate(names):
        if name == "MidHip":
            out[:, k] = (world[:, skeleton.index("lThigh"), :3, 3] + world[:, skeleton.index("rThigh"), :3, 3]) / 2
            continue
        joint, offset = KEYPOINT_SITES[name]
        m = world[:, skeleton.index(joint)]
        out[:, k] = m[:, :3, 3] + m[:, :3, :3] @ np.asarray(offset)
    return out


@dataclass
class Triangulation:
    """3D keypoints and how well they agree with the two views."""

    points: np.ndarray        # (F, K, 3), NaN where not seen in both views
    error: np.ndarray         # (F, K) reprojection error in pixels (mean of the views), NaN where missing
    names: tuple[str, ...]


def triangulate(cameras: dict[str, Camera], front: np.ndarray, side: np.ndarray, names: tuple[str, ...],
                *, min_confidence: float = 0.05) -> Triangulation:
    """Linear (DLT) triangulation of keypoints seen in both views; works for pinhole and orthographic.

    Parameters
    ----------
    cameras : dict
        With ``front`` and ``side``.
    front, side : array_like, shape (F, K, 3)
        Pixel x, y and confidence per keypoint.
    """
    front = np.asarray(front, dtype=np.float64)
    side = np.asarray(side, dtype=np.float64)
    if front.shape != side.shape:
        raise ValidationError(f"the views have {front.shape[0]} and {side.shape[0]} frames (or different layouts); "
                              f"they must be synchronized")
    rows = np.concatenate([cameras["front"].equations(front[..., :2]), cameras["side"].equations(side[..., :2])],
                          axis=-2)                                                  # (F, K, 4, 4)
    _, _, vt = np.linalg.svd(rows)
    homogeneous = vt[..., -1, :]
    w = homogeneous[..., 3:4]
    with np.errstate(divide="ignore", invalid="ignore"):
        points = homogeneous[..., :3] / w
    seen = (front[..., 2] > min_confidence) & (side[..., 2] > min_confidence) & (np.abs(w[..., 0]) > 1e-12)
    points[~seen] = np.nan
    errors = []
    for cam, view in (("front", front), ("side", side)):
        reprojected = cameras[cam].project(np.nan_to_num(points))
        errors.append(np.linalg.norm(reprojected - view[..., :2], axis=-1))
    error = np.where(seen, (errors[0] + errors[1]) / 2, np.nan)
    return Triangulation(points=points, error=error, names=tuple(names))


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

    undistorted = cv2.undistortPoints(pixel.reshape(1, 1, 2), camera.K, camera.dist).reshape(2)
    direction = camera.R.T @ np.array([undistorted[0], undistorted[1], 1.0])
    return -camera.R.T @ camera.t, direction / np.linalg.norm(direction)


def complete_one_view(tri: Triangulation, cameras: dict[str, Camera], front: np.ndarray, side: np.ndarray,
                      *, min_confidence: float = 0.05) -> tuple[np.ndarray, int]:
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
            views = [(cameras[v], arr[f, k]) for v, arr in (("front", front), ("side", side))
                     if arr[f, k, 2] > min_confidence]
            if base is None or not np.all(np.isfinite(base)) or len(views) != 1:
                continue
            origin, direction = _ray(views[0][0], views[0][1][:2])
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


def one_euro(values: np.ndarray, rate: float, *, min_cutoff: float = 3.0, beta: float = 1.0,
             d_cutoff: float = 1.0) -> np.ndarray:
    """The One-Euro filter (Casiez et al. 2012) along axis 0 of (F, ...) samples at ``rate`` Hz.

    Little smoothing where the signal moves fast (``beta``), more where it is still
    (``min_cutoff`` Hz): jitter goes, lag stays small.
    """
    def alpha(cutoff: np.ndarray | float) -> np.ndarray:
        tau = 1.0 / (2 * np.pi * np.asarray(cutoff))
        return 1.0 / (1.0 + tau * rate)

    out = np.array(values, dtype=np.float64)
    derivative = np.zeros_like(out[0])
    for f in range(1, out.shape[0]):
        raw_derivative = (values[f] - out[f - 1]) * rate
        derivative = derivative + alpha(d_cutoff) * (raw_derivative - derivative)
        a = alpha(min_cutoff + beta * np.abs(derivative))
        out[f] = out[f - 1] + a * (values[f] - out[f - 1])
    return out


def _fill_gaps(values: np.ndarray) -> np.ndarray:
    """Linear interpolation over NaN frames of (F, ...) data, per component; held at both ends."""
    out = values.copy()
    flat = out.reshape(out.shape[0], -1)
    frames = np.arange(out.shape[0])
    for c in range(flat.shape[1]):
        good = np.isfinite(flat[:, c])
        if good.any() and not good.all():
            flat[~good, c] = np.interp(frames[~good], frames[good], flat[good, c])
    return out


def keyframes(front: np.ndarray, side: np.ndarray, mode: str = "auto", *, min_spacing: int = 3) -> np.ndarray:
    """Frame indices to solve: ``all``, ``every:N``, or ``auto`` (local maxima of motion energy, both views).

    The first and last frame are always included.
    """
    count = front.shape[0]
    if mode == "all":
        return np.arange(count)
    if mode.startswith("every:"):
        step = int(mode.split(":", 1)[1])
        if step < 1:
            raise ValidationError(f"--keyframes every:N needs N >= 1, got {step}")
        return np.unique(np.append(np.arange(0, count, step), count - 1))
    if mode != "auto":
        raise ValidationError(f"--keyframes must be auto, all or every:N, not {mode!r}")
    both = np.concatenate([front[..., :2], side[..., :2]], axis=1)
    motion = np.nan_to_num(np.linalg.norm(np.diff(both, axis=0), axis=-1)).sum(axis=1)
    energy = np.concatenate([[0.0], motion])
    picks = [0]
    for f in np.argsort(-energy):
        if all(abs(int(f) - p) >= min_spacing for p in picks):
            picks.append(int(f))
        if len(picks) >= max(2, count // min_spacing):
            break
    return np.unique(np.array(picks + [count - 1]))


@dataclass
class CaptureResult:
    """Euler tracks recovered from two views, with a quality report."""

    tracks: EulerTracks
    keyframes: np.ndarray
    report: dict = field(default_factory=dict)


def _rotation_from_axes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Rotation whose X axis is along ``x`` and Y axis as close to ``y`` as orthogonality allows (F, 3, 3)."""
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    z = np.cross(x, y)
    z /= np.linalg.norm(z, axis=-1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)


#: Twist references: joint -> (the keypoint beyond its child, the child joint): the bend of the limb sets the twist.
TWISTS = {"lShldr": ("LWrist", "lForeArm"), "rShldr": ("RWrist", "rForeArm"), "lThigh": ("LAnkle", "lShin"),
          "rThigh": ("RAnkle", "rShin"), "lShin": ("LBigToe", "lFoot"), "rShin": ("RBigToe", "rFoot")}
#: Rest direction of the limb's bend (where the next segment turns to when the joint flexes), per joint's frame.
BEND_AXES = {"lShldr": (0.0, 0.0, 1.0), "rShldr": (0.0, 0.0, 1.0), "lThigh": (0.0, 0.0, -1.0),
             "rThigh": (0.0, 0.0, -1.0), "lShin": (0.0, 0.0, 1.0), "rShin": (0.0, 0.0, 1.0)}


def _twist_to(local: np.ndarray, parent_world: np.ndarray, joint_pos: np.ndarray, child_pos: np.ndarray,
              beyond: np.ndarray, bend_rest: np.ndarray, bone_rest: np.ndarray) -> np.ndarray:
    """Turn a swung joint about its bone so the limb's bend faces the observed point beyond the child.

    Only when the limb is bent (more than 10 degrees) is the bend plane defined; straight
    limbs keep the minimal-twist swing.
    """
    out = local.copy()
    for f in range(local.shape[0]):
        upper = child_pos[f] - joint_pos[f]
        lower = beyond[f] - child_pos[f]
        if not (np.all(np.isfinite(upper)) and np.all(np.isfinite(lower))):
            continue
        u, l = upper / np.linalg.norm(upper), lower / np.linalg.norm(lower)
        if np.degrees(np.arccos(np.clip(u @ l, -1, 1))) < 10:
            continue
        world = parent_world[f] @ local[f]
        axis = world @ (bone_rest / np.linalg.norm(bone_rest))
        want = l - (l @ axis) * axis
        have = world @ np.asarray(bend_rest)
        have = have - (have @ axis) * axis
        if np.linalg.norm(want) < 1e-9 or np.linalg.norm(have) < 1e-9:
            continue
        want, have = want / np.linalg.norm(want), have / np.linalg.norm(have)
        angle = np.arctan2(np.cross(have, want) @ axis, have @ want)
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        turn = np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)
        out[f] = parent_world[f].T @ turn @ world
    return out


#: Joints whose swing the keypoints determine: joint -> (the keypoint it points at, the keypoint it starts from).
SWINGS = {"neck": ("Nose", "Neck"), "lShldr": ("LElbow", "LShoulder"), "lForeArm": ("LWrist", "LElbow"),
          "rShldr": ("RElbow", "RShoulder"), "rForeArm": ("RWrist", "RElbow"), "lThigh": ("LKnee", "LHip"),
          "lShin": ("LAnkle", "LKnee"), "lFoot": ("LBigToe", "LAnkle"), "rThigh": ("RKnee", "RHip"),
          "rShin": ("RAnkle", "RKnee"), "rFoot": ("RBigToe", "RAnkle")}


def _rest_target(skel: Skeleton, keypoint: str) -> np.ndarray:
    joint, offset = KEYPOINT_SITES[keypoint]
    return skel.rest_positions()[skel.index(joint)] + np.asarray(offset)


def solve_angles(points: np.ndarray, names: tuple[str, ...], *, skeleton: Skeleton | None = None
                 ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Local rotations (F, J, 3, 3) and pelvis offsets (F, 3) of the canonical skeleton from 3D keypoints.

    Returns the rotations, the pelvis translation offsets from rest (meters), and the
    names of the joints the keypoints determined (the others stay at rest).
    """
    skel = skeleton or canonical_skeleton()
    index = {n: i for i, n in enumerate(names)}
    frames = points.shape[0]
    rest = skel.rest_positions()

    def point(name: str) -> np.ndarray | None:
        derived = None
        if name == "MidHip" and {"LHip", "RHip"} <= set(index):
            derived = (points[:, index["LHip"]] + points[:, index["RHip"]]) / 2
        elif name == "Neck" and {"LShoulder", "RShoulder"} <= set(index):
            derived = (points[:, index["LShoulder"]] + points[:, index["RShoulder"]]) / 2
        if name in index:
            seen = points[:, index[name]]
            return seen if derived is None else np.where(np.isfinite(seen), seen, derived)
        return derived

    hip, lhip, rhip, neck = point("MidHip"), point("LHip"), point("RHip"), point("Neck")
    if lhip is None or rhip is None or neck is None:
        raise ValidationError("the keypoints need both hips and the neck (or both shoulders) to orient the body")
    lsh, rsh = point("LShoulder"), point("RShoulder")
    mid_rest = (rest[skel.index("lThigh")] + rest[skel.index("rThigh")]) / 2
    chest_world = _rotation_from_axes(lsh - rsh, neck - hip) if lsh is not None and rsh is not None else None
    # The head's own orientation from the ears (its X axis) and the nose (forward); its joint from the ears.
    lear, rear, nose = point("LEar"), point("REar"), point("Nose")
    head_world = head_joint = None
    if lear is not None and rear is not None and nose is not None:
        ears = (lear + rear) / 2
        across = lear - rear
        head_world = _rotation_from_axes(across, np.cross(nose - ears, across))
        ear_site = (_rest_target(skel, "LEar") + _rest_target(skel, "REar")) / 2 - rest[skel.index("head")]
        head_joint = ears - np.einsum("fij,j->fi", head_world, ear_site)
    local = np.tile(np.eye(3), (frames, skel.joint_count, 1, 1))
    world = np.tile(np.eye(3), (frames, skel.joint_count, 1, 1))
    solved: list[str] = []
    offsets = np.zeros((frames, 3))
    for j, name in enumerate(skel.names):
        p = skel.parents[j]
        parent_world = world[:, p] if p >= 0 else np.tile(np.eye(3), (frames, 1, 1))
        if name == "hip":
            # X along the hips, Y toward the neck (the rest pose has both along +X and +Y).
            local[:, j] = np.swapaxes(parent_world, -1, -2) @ _rotation_from_axes(lhip - rhip, neck - hip)
            solved.append(name)
        elif name == "abdomen" and chest_world is not None:
            # Bend the abdomen so the chest, oriented by the shoulders, puts the neck where it was seen.
            pelvis_world = world[:, skel.index("hip")]
            hip_at = hip + np.einsum("fij,j->fi", pelvis_world, rest[skel.index("hip")] - mid_rest)
            abdomen_at = hip_at + np.einsum("fij,j->fi", pelvis_world, rest[j] - rest[skel.index("hip")])
            chest_at = neck - np.einsum("fij,j->fi", chest_world, rest[skel.index("neck")] - rest[skel.index("chest")])
            in_parent = np.einsum("fji,fj->fi", parent_world, chest_at - abdomen_at)
            rest_dir = rest[skel.index("chest")] - rest[j]
            for f in np.nonzero(np.all(np.isfinite(in_parent), axis=1))[0]:
                local[f, j] = _align(rest_dir, in_parent[f])
            solved.append(name)
        elif name == "chest" and chest_world is not None:
            local[:, j] = np.swapaxes(parent_world, -1, -2) @ chest_world
            solved.append(name)
        elif name == "head" and head_world is not None:
            local[:, j] = np.swapaxes(parent_world, -1, -2) @ head_world
            solved.append(name)
        elif name in SWINGS:
            target, start = SWINGS[name]
            tip, base = point(target), point(start)
            if name == "neck" and head_joint is not None:
                target_point = rest[skel.index("head")]
                tip = head_joint
            else:
                target_point = _rest_target(skel, target)
            if tip is not None and base is not None:
                rest_dir = target_point - rest[j]
                in_parent = np.einsum("fji,fj->fi", parent_world, tip - base)  # R^T d
                for f in np.nonzero(np.all(np.isfinite(in_parent), axis=1))[0]:
                    local[f, j] = _align(rest_dir, in_parent[f])
                if name in TWISTS and point(TWISTS[name][0]) is not None:
                    beyond_kp, child_joint = TWISTS[name]
                    local[:, j] = _twist_to(local[:, j], parent_world, base, tip, point(beyond_kp),
                                            np.asarray(BEND_AXES[name]), rest[skel.index(child_joint)] - rest[j])
                solved.append(name)
        world[:, j] = parent_world @ local[:, j]
    j_hip = skel.index("hip")
    hip_position = hip + np.einsum("fij,j->fi", world[:, j_hip], rest[j_hip] - mid_rest)
    offsets = hip_position - rest[j_hip]
    return local, offsets, solved


def apply_limits(tracks: EulerTracks, limits: dict[str, dict[str, tuple[float, float]]]) -> tuple[EulerTracks, dict]:
    """Clamp track channels to ``{joint: {"rx": (min, max), ...}}`` (degrees); counts the clamped samples per channel."""
    values = tracks.values.copy()
    clamped = {}
    for c, column in enumerate(tracks.columns):
        joint, _, channel = column.rpartition(".")
        bounds = limits.get(joint, {}).get(channel)
        if bounds is None:
            continue
        low, high = bounds
        outside = (values[:, c] < low) | (values[:, c] > high)
        if outside.any():
            clamped[column] = int(outside.sum())
            values[:, c] = np.clip(values[:, c], low, high)
    from dataclasses import replace

    return replace(tracks, values=values), clamped


def read_limits(path) -> dict[str, dict[str, tuple[float, float]]]:
    """Joint limits from a JSON file ``{joint: {"rx": [min, max], ...}}`` or a Poser figure's channel limits.

    A ``.cr2``/``.crz`` gives each actor's ``rotateX/Y/Z`` ``min``/``max`` (with ``forceLimits`` or not),
    mapped onto canonical names; Poser's own axis order is not converted (the limits bound the
    canonical Z-Y-X angles about the same axes).
    """
    import json
    from pathlib import Path

    from ..canonical import match_joint_names
    from ..errors import ReadError

    path = Path(path)
    if path.suffix.lower() in (".cr2", ".crz"):
        from ..io.poser import parse_figure

        figure = parse_figure(path)
        mapping = match_joint_names(list(figure.actors)).mapping
        out: dict[str, dict[str, tuple[float, float]]] = {}
        for name, actor in figure.actors.items():
            if name in mapping:
                for kind, bounds in actor.limits.items():
                    if bounds[1] - bounds[0] < 1e4:  # Poser's "no limit" is +-100000
                        out.setdefault(mapping[name], {})["r" + kind[-1].lower()] = bounds
        return out
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        return {j: {c: (float(b[0]), float(b[1])) for c, b in chans.items()} for j, chans in doc.items()}
    except (OSError, ValueError, TypeError, AttributeError, IndexError, json.JSONDecodeError) as exc:
        raise ReadError(f"joint limits must be {{joint: {{channel: [min, max]}}}} ({exc})", path=path) from None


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
    points = _fill_gaps(points)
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
