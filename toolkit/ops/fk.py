"""Forward kinematics: the paper's eq. 3 (local transforms) and eq. 8 (world chain)."""
from __future__ import annotations

import numpy as np

from ..conventions import EULER_ORDER
from ..errors import ValidationError
from ..model import Animation, Skeleton, local_to_world
from ..transforms import compose_trs, decompose_trs, euler_to_quat, quat_multiply

__all__ = ["local_matrices", "forward_kinematics", "animation_from_euler", "local_to_world"]


def local_matrices(animation: Animation) -> np.ndarray:
    """Per-frame local joint matrices ``T @ R @ S``, shape (F, J, 4, 4)."""
    return compose_trs(animation.translations, animation.rotations, animation.scales)


def forward_kinematics(skeleton: Skeleton, animation: Animation | None = None) -> np.ndarray:
    """World transforms of every joint at every frame.

    ``world[f, i] = world[f, parent(i)] @ local[f, i]`` down the chain from
    the root (eq. 8), in one pass over the joints' depth levels, vectorized
    over frames.

    Parameters
    ----------
    skeleton : Skeleton
    animation : Animation, optional
        Clip over ``skeleton``'s joints; ``None`` gives the rest pose as one frame.

    Returns
    -------
    numpy.ndarray, shape (F, J, 4, 4)
        Local-to-world matrices (meters, column vectors).

    Example
    -------
    >>> from toolkit.canonical import canonical_skeleton
    >>> skeleton = canonical_skeleton()
    >>> world = forward_kinematics(skeleton)       # the rest pose
    >>> world.shape
    (1, 56, 4, 4)
    >>> bool(world[0, skeleton.index("head"), 1, 3] > 1.5)   # the head is above 1.5 m
    True
    """
    if animation is None:
        return local_to_world(skeleton.parents, skeleton.rest_local[None])
    if animation.joint_count != skeleton.joint_count:
        raise ValidationError(f"animation has {animation.joint_count} joints, skeleton has "
                              f"{skeleton.joint_count}", where=f"animation {animation.name!r}")
    return local_to_world(skeleton.parents, local_matrices(animation))


def animation_from_euler(skeleton: Skeleton, times: np.ndarray, angles: np.ndarray, *,
                         order: str | list[str] = EULER_ORDER,
                         translations: np.ndarray | None = None,
                         fps: float, name: str = "clip") -> Animation:
    """An animation from per-joint Euler angles (the paper's Jx, Jy, Jz sets).

    Each joint's local transform at frame f is
    ``T(rest translation + offset) @ R_rest @ R_euler(angles[f, i])`` with
    ``R_euler = Rz @ Ry @ Rx`` for the default order: the paper's eq. 3 about
    the joint's rest axes. On the canonical skeleton the rest rotations are
    identities, so this is eq. 3 exactly.

    Parameters
    ----------
    skeleton : Skeleton
    times : array_like, shape (F,)
        Seconds, strictly increasing.
    angles : array_like, shape (F, J, 3)
        ``(rx, ry, rz)`` per joint in radians.
    order : str or list of str, default: ``"ZYX"``
        One order for all joints, or one per joint.
    translations : array_like, shape (F, J, 3), optional
        Offsets added to the rest translations, meters (the pelvis motion).
    fps : float
    name : str, default: ``"clip"``
    """
    angles = np.asarray(angles, dtype=np.float64)
    frames = np.asarray(times).shape[0]
    joints = skeleton.joint_count
    if angles.shape != (frames, joints, 3):
        raise ValidationError(f"angles must have shape ({frames}, {joints}, 3), got {angles.shape}")
    rest_t, rest_r, rest_s = decompose_trs(skeleton.rest_local)
    orders = [order] * joints if isinstance(order, str) else list(order)
    if len(orders) != joints:
        raise ValidationError(f"{len(orders)} rotation orders for {joints} joints")
    local_q = np.empty((frames, joints, 4))
    for o in sorted(set(orders)):
        cols = np.array([i for i, oi in enumerate(orders) if oi == o])
        local_q[:, cols] = euler_to_quat(angles[:, cols], o)
    rotations = quat_multiply(rest_r[None], local_q)
    offsets = np.zeros((frames, joints, 3)) if translations is None else np.asarray(translations)
    if offsets.shape != (frames, joints, 3):
        raise ValidationError(f"translations must have shape ({frames}, {joints}, 3), got "
                              f"{offsets.shape}")
    return Animation(name=name, fps=fps, times=times, rotations=rotations,
                     translations=rest_t[None] + offsets,
                     scales=np.broadcast_to(rest_s, (frames, joints, 3)))
