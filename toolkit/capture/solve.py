"""From two views to Euler tracks: triangulate keypoints, fix bone lengths, solve joint angles.

The paper measured each joint's angles in a front and a side keyframe by hand; here the
keypoints come from a detector (or markers), are triangulated with the calibration, and
each limb's rotation is solved from the observed bone directions:

- the pelvis orientation from the two hip points (its X axis) and the spine (its Y axis);
- the chest from the spine and the shoulder line; the abdomen between them, turned so the
  neck lies on the seen spine line; the head from the ears and nose, the neck toward it;
- directions only: the subject's segment lengths never enter, the canonical figure's
  proportions fill in (the angles are the same for a subject of any size or build);
- each limb's *swing* from its rest direction to the observed direction in its parent's
  frame (minimal twist), so bone directions are exactly the observed ones;
- angles as ``R = Rz Ry Rx`` in degrees, interpolated to v fps by slerp.

This module: joint rotations of the canonical skeleton from 3D keypoints, and joint limits.
"""
from __future__ import annotations

import numpy as np

from ..canonical import canonical_skeleton
from ..errors import ValidationError
from ..model import Skeleton
from ..model.tracks import EulerTracks
from ..transforms import matrix_to_quat, quat_slerp, quat_to_matrix
from .sites import rest_target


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


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(norm > 1e-12, norm, 1.0)


def _axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotations (F, 3, 3) by ``angle`` (F,) radians about unit ``axis`` (F, 3) (Rodrigues)."""
    k = np.zeros(axis.shape[:-1] + (3, 3))
    k[..., 0, 1], k[..., 0, 2], k[..., 1, 2] = -axis[..., 2], axis[..., 1], -axis[..., 0]
    k = k - np.swapaxes(k, -1, -2)
    s, c = np.sin(angle)[..., None, None], np.cos(angle)[..., None, None]
    return np.eye(3) + s * k + (1 - c) * (k @ k)


def _rotations_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per row the smallest rotation (F, 3, 3) taking direction ``a`` (F, 3) or (3,) onto ``b`` (F, 3).

    Rows with a zero or non-finite direction give the identity; opposite directions a half turn
    about an axis perpendicular to ``a``.
    """
    a, b = np.broadcast_arrays(np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    good = np.all(np.isfinite(a) & np.isfinite(b), axis=-1) & (np.linalg.norm(a, axis=-1) > 1e-12) \
        & (np.linalg.norm(b, axis=-1) > 1e-12)
    a = _unit(np.where(good[..., None], a, [0.0, 1.0, 0.0]))
    b = _unit(np.where(good[..., None], b, [0.0, 1.0, 0.0]))
    v = np.cross(a, b)
    c = np.sum(a * b, axis=-1)
    opposite = c < -1 + 1e-9
    vx = np.zeros(v.shape[:-1] + (3, 3))
    vx[..., 0, 1], vx[..., 0, 2], vx[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    vx = vx - np.swapaxes(vx, -1, -2)
    out = np.eye(3) + vx + (vx @ vx) / np.where(opposite, 1.0, 1 + c)[..., None, None]
    if opposite.any():
        other = np.where(np.abs(a[opposite, 0:1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        axis = _unit(np.cross(a[opposite], other))
        out[opposite] = 2 * axis[:, :, None] * axis[:, None, :] - np.eye(3)
    out[~good] = np.eye(3)
    return out


def _twist_to(local: np.ndarray, parent_world: np.ndarray, joint_pos: np.ndarray, child_pos: np.ndarray,
              beyond: np.ndarray, bend_rest: np.ndarray, bone_rest: np.ndarray) -> np.ndarray:
    """Turn a swung joint about its bone so the limb's bend faces the observed point beyond the child.

    Only when the limb is bent (more than 10 degrees) is the bend plane defined; straight
    limbs keep the minimal-twist swing.
    """
    u, l = _unit(child_pos - joint_pos), _unit(beyond - child_pos)
    world = parent_world @ local
    axis = world @ _unit(np.asarray(bone_rest, dtype=np.float64))
    want = l - np.sum(l * axis, axis=-1, keepdims=True) * axis
    have = world @ np.asarray(bend_rest, dtype=np.float64)
    have = have - np.sum(have * axis, axis=-1, keepdims=True) * axis
    with np.errstate(invalid="ignore"):
        bent = np.sum(u * l, axis=-1) < np.cos(np.radians(10))
    ok = (np.all(np.isfinite(u) & np.isfinite(l), axis=-1) & bent & (np.linalg.norm(want, axis=-1) > 1e-9)
          & (np.linalg.norm(have, axis=-1) > 1e-9))
    want, have = _unit(want), _unit(have)
    angle = np.arctan2(np.sum(np.cross(have, want) * axis, axis=-1), np.sum(have * want, axis=-1))
    out = local.copy()
    out[ok] = np.swapaxes(parent_world[ok], -1, -2) @ _axis_angle(axis[ok], angle[ok]) @ world[ok]
    return out


#: Joints whose swing the keypoints determine: joint -> (the keypoint it points at, the keypoint it starts from).
SWINGS = {"neck": ("Nose", "Neck"), "lShldr": ("LElbow", "LShoulder"), "lForeArm": ("LWrist", "LElbow"),
          "rShldr": ("RElbow", "RShoulder"), "rForeArm": ("RWrist", "RElbow"), "lThigh": ("LKnee", "LHip"),
          "lShin": ("LAnkle", "LKnee"), "lFoot": ("LBigToe", "LAnkle"), "rThigh": ("RKnee", "RHip"),
          "rShin": ("RAnkle", "RKnee"), "rFoot": ("RBigToe", "RAnkle")}



IDENTITY_QUAT = np.array([0.0, 0.0, 0.0, 1.0])


def _along(direction: np.ndarray, before: np.ndarray, after: np.ndarray,
           length: float | np.ndarray) -> np.ndarray:
    """Unit bone directions (F, 3), ``length`` m (or (F,)), so that ``before + bone + after`` is along ``direction``.

    ``before`` and ``after`` (F, 3) are the figure's own segments on either side of the
    bone (already oriented); the bone is the one free segment of the chain. Solves
    ``|s u - before - after| = length`` for the larger ``s`` (the chain reaches out along
    ``u``); where no ``s`` reaches (the segments beside the bone are longer than the
    whole chain could bend), the nearest point on the line. Only directions and the
    figure's proportions matter, never the subject's segment lengths.
    """
    u = direction / np.linalg.norm(direction, axis=-1, keepdims=True)
    rest = before + after
    along = np.sum(u * rest, axis=-1)
    disc = along ** 2 - np.sum(rest * rest, axis=-1) + length ** 2
    s = along + np.sqrt(np.maximum(disc, 0.0))
    bone = s[..., None] * u - rest
    norm = np.linalg.norm(bone, axis=-1, keepdims=True)
    return np.where(norm > 1e-12, bone / np.where(norm > 1e-12, norm, 1.0), u)


def _swing_frames(rest_dir: np.ndarray, in_parent: np.ndarray) -> np.ndarray:
    """Per frame the smallest rotation (F, 3, 3) from ``rest_dir`` onto ``in_parent`` (identity where unknown)."""
    return _rotations_between(np.broadcast_to(rest_dir, in_parent.shape), in_parent)


def smooth_directions(vectors: np.ndarray, window: int) -> np.ndarray:
    """Vectors (F, 3) smoothed over time: Savitzky-Golay (order 2) over ``window`` frames of their unit directions.

    Linear in the directions, so the result does not depend on the vectors' lengths (the
    subject's size). ``window`` < 5 or longer than the clip, or NaN rows: returned as they are.
    """
    window = int(window)
    if window < 5 or vectors.shape[0] < window or not np.all(np.isfinite(vectors)):
        return vectors
    from scipy.signal import savgol_filter

    window -= 1 - window % 2
    return savgol_filter(_unit(vectors), window, 2, axis=0, mode="interp")


def solve_angles(points: np.ndarray, names: tuple[str, ...], *, skeleton: Skeleton | None = None,
                 root_scale: float = 1.0, floor: float | None = None, torso_window: int = 0
                 ) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Local rotations (F, J, 3, 3) and pelvis offsets (F, 3) of the canonical skeleton from 3D keypoints.

    Rotations come from directions only: the subject's segment lengths never enter, the
    figure's own proportions fill in (a short hip-to-neck distance does not fold the spine).
    The pelvis position is the subject's, scaled to the figure: ``root_scale`` (the
    figure's leg length over the subject's) times the horizontal position, and
    ``root_scale`` times the height above ``floor`` (the subject's ankle height on the
    ground, meters; default the figure's own rest ankle height) on top of the figure's
    rest ankle height, so the feet are on the floor where the subject's are.

    ``torso_window`` (odd number of frames, 0: off) smooths the torso's directions only
    (hips line, hip-to-neck line, shoulder line) over time before the pelvis, abdomen and
    chest are solved from them (:func:`smooth_directions`); limbs keep every frame's
    keypoints. The torso's few, close keypoints make its directions the noisiest while
    its motion is the slowest.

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
    across_hips, up = smooth_directions(lhip - rhip, torso_window), smooth_directions(neck - hip, torso_window)
    across_shoulders = smooth_directions(lsh - rsh, torso_window) if lsh is not None and rsh is not None else None
    mid_rest = (rest[skel.index("lThigh")] + rest[skel.index("rThigh")]) / 2
    chest_world = _rotation_from_axes(across_shoulders, up) if across_shoulders is not None else None
    # The head's own orientation from the ears (its X axis) and the nose (forward); its joint from the ears.
    lear, rear, nose = point("LEar"), point("REar"), point("Nose")
    head_world = None
    if lear is not None and rear is not None and nose is not None:
        ears = (lear + rear) / 2
        across = lear - rear
        head_world = _rotation_from_axes(across, np.cross(nose - ears, across))
        ear_site = (rest_target(skel, "LEar") + rest_target(skel, "REar")) / 2 - rest[skel.index("head")]
    local = np.tile(np.eye(3), (frames, skel.joint_count, 1, 1))
    world = np.tile(np.eye(3), (frames, skel.joint_count, 1, 1))
    solved: list[str] = []
    offsets = np.zeros((frames, 3))
    for j, name in enumerate(skel.names):
        p = skel.parents[j]
        parent_world = world[:, p] if p >= 0 else np.tile(np.eye(3), (frames, 1, 1))
        if name == "hip":
            # X along the hips, Y toward the neck (the rest pose has both along +X and +Y).
            local[:, j] = np.swapaxes(parent_world, -1, -2) @ _rotation_from_axes(across_hips, up)
            solved.append(name)
        elif name == "abdomen" and chest_world is not None:
            # The abdomen takes half the turn from the pelvis to the chest (oriented by the shoulders), then the
            # spine above it turns about it so that, on the figure's own proportions, the neck lies on the seen
            # hip-to-neck line. Directions only: a short or long hip-to-neck distance never folds the spine.
            rest_dir = rest[skel.index("chest")] - rest[j]
            half = quat_slerp(np.broadcast_to(IDENTITY_QUAT, (frames, 4)),
                              matrix_to_quat(np.swapaxes(parent_world, -1, -2) @ chest_world), np.full(frames, 0.5))
            abdomen_world = parent_world @ quat_to_matrix(half)
            above = (np.einsum("fij,j->fi", abdomen_world, rest_dir)
                     + np.einsum("fij,j->fi", chest_world, rest[skel.index("neck")] - rest[skel.index("chest")]))
            before = np.einsum("fij,j->fi", parent_world, rest[j] - mid_rest)
            wanted = _along(up, before, np.zeros_like(before), np.linalg.norm(above, axis=-1))
            ok = np.all(np.isfinite(above) & np.isfinite(wanted), axis=1)
            turn = np.tile(np.eye(3), (frames, 1, 1))
            turn[ok] = _rotations_between(above[ok], wanted[ok])
            local[:, j] = np.swapaxes(parent_world, -1, -2) @ turn @ abdomen_world
            chest_world = turn @ chest_world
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
            if name == "neck" and head_world is not None:
                # The neck bone such that, with the head as the ears and nose orient it, the figure's ears
                # lie along the seen neck-to-ears line (directions and the figure's proportions only).
                target_point = rest[skel.index("head")]
                tip = base + _along(ears - base, np.zeros_like(ears), np.einsum("fij,j->fi", head_world, ear_site),
                                    float(np.linalg.norm(target_point - rest[j])))
            else:
                target_point = rest_target(skel, target)
            if tip is not None and base is not None:
                rest_dir = target_point - rest[j]
                local[:, j] = _swing_frames(rest_dir, np.einsum("fji,fj->fi", parent_world, tip - base))  # R^T d
                if name in TWISTS and point(TWISTS[name][0]) is not None:
                    beyond_kp, child_joint = TWISTS[name]
                    local[:, j] = _twist_to(local[:, j], parent_world, base, tip, point(beyond_kp),
                                            np.asarray(BEND_AXES[name]), rest[skel.index(child_joint)] - rest[j])
                solved.append(name)
        world[:, j] = parent_world @ local[:, j]
    j_hip = skel.index("hip")
    ankle = float(np.mean([rest[skel.index(f), 1] for f in ("lFoot", "rFoot")]))
    ground = ankle if floor is None else float(floor)
    mid = root_scale * hip
    mid[:, 1] = ankle + root_scale * (hip[:, 1] - ground)
    hip_position = mid + np.einsum("fij,j->fi", world[:, j_hip], rest[j_hip] - mid_rest)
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
    except (OSError, ValueError, TypeError, AttributeError, IndexError, KeyError, RecursionError,
            json.JSONDecodeError) as exc:
        raise ReadError(f"joint limits must be {{joint: {{channel: [min, max]}}}} ({exc})", path=path) from None
