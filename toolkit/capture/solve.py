"""From two views to Euler tracks: triangulate keypoints, fix bone lengths, solve joint angles.

The paper measured each joint's angles in a front and a side keyframe by hand; here the
keypoints come from a detector (or markers), are triangulated with the calibration, and
each limb's rotation is solved from the observed bone directions:

- the pelvis orientation from the two hip points (its X axis) and the spine (its Y axis);
- the chest from the spine and the shoulder line; the neck toward the nose;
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
from ..transforms import rotation_between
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
        ear_site = (rest_target(skel, "LEar") + rest_target(skel, "REar")) / 2 - rest[skel.index("head")]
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
                local[f, j] = rotation_between(rest_dir, in_parent[f])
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
                target_point = rest_target(skel, target)
            if tip is not None and base is not None:
                rest_dir = target_point - rest[j]
                in_parent = np.einsum("fji,fj->fi", parent_world, tip - base)  # R^T d
                for f in np.nonzero(np.all(np.isfinite(in_parent), axis=1))[0]:
                    local[f, j] = rotation_between(rest_dir, in_parent[f])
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
