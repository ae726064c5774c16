"""Pelvis translation compensation (the paper's eq. 9-10) and foot-lock, with a drift report.

The figure's motion is rooted at the pelvis (``hip``); when the pelvis
rotates, the legs swing around it and the feet slide ("drift"). Three
methods (see ``docs/motion.md``):

- ``none``: the clip as it is;
- ``paper``: per frame, translate the pelvis by ``(I - R) (0, -L, 0)``, where R
  is the pelvis rotation relative to its rest and L the rest height of the
  pelvis joint above the ankles: the point at distance L straight below the
  pelvis stays where it was. For a pure rotation θ about X this is exactly
  eq. 9 (ΔZ = L sin θ, ΔY = -2 L sin²(θ/2)); about Z, eq. 10 (ΔX = -L sin θ,
  same ΔY). Combined rotations compose through the full matrix R, not by
  adding the per-axis formulas.
- ``foot-lock`` (the default with a motion): the lower foot supports the
  body (switching only when the other foot is lower by more than a
  hysteresis); the root is translated horizontally so the supporting ankle
  stays where it was; when support changes, the new foot is anchored where it
  is, so the offset carries over without a jump. Vertically, frame by frame,
  the root moves so the lower foot's ankle is at the height it has at rest
  (the floor); the other foot keeps its height above it, so a foot the motion
  lifts (a step) lifts. A motion with a root height of its own (BVH, a clip
  of another rig) keeps it where it leaves the ground: frames whose lower
  ankle is more than 8 cm above the lowest it is within half a second
  (a jump) take the correction interpolated from the grounded frames around
  them, so jumps stay jumps.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, replace

import numpy as np

from ..canonical import PELVIS_JOINT
from ..errors import UsageError, ValidationError
from ..model import Animation, Skeleton
from ..transforms import decompose_trs, quat_to_matrix
from .fk import forward_kinematics

METHODS = ("none", "paper", "foot-lock")
FEET = ("lFoot", "rFoot")
#: A foot is in contact when its ankle is less than this above its rest height (m).
CONTACT_HEIGHT = 0.05
#: Speed above which a foot in contact is skating (m/s).
SKATE_SPEED = 0.5
#: Support switches to the other foot only when it is lower by more than this (m).
SUPPORT_HYSTERESIS = 0.015


@dataclass(frozen=True)
class DriftReport:
    """How much a clip's feet drift.

    Attributes
    ----------
    foot_skate_m : float
        Total horizontal slide of the supporting ankle over frames in contact, meters.
    skating_ratio : float
        Share of contact frames whose supporting ankle moves faster than 0.5 m/s.
    penetration_m : float
        Deepest an ankle goes below its rest (ground) height, meters.
    root_path_m : float
        Path length of the pelvis joint, meters.
    contact_frames : int
    frames : int
    vertical_skate_m : float
        Total vertical travel of the lower ankle (the one on the ground) over consecutive
        frames in contact (less than 5 cm above its rest height), meters.
    float_m : float
        Highest the lower ankle is above its rest height over frames in contact, meters.
    """

    foot_skate_m: float
    skating_ratio: float
    penetration_m: float
    root_path_m: float
    contact_frames: int
    frames: int
    #: Total vertical travel of the lower ankle over consecutive frames in contact, meters.
    vertical_skate_m: float = 0.0
    #: Highest the lower ankle is above its rest (ground) height over frames in contact, meters.
    float_m: float = 0.0

    def as_dict(self) -> dict:
        return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in asdict(self).items()}


def missing_drift_joints(skeleton: Skeleton) -> list[str]:
    """The canonical joints that drift reports and compensation need (``hip``, ``lFoot``, ``rFoot``) and
    ``skeleton`` lacks; empty when it has them all."""
    return [n for n in (PELVIS_JOINT,) + FEET if n not in skeleton.names]


def _indices(skeleton: Skeleton) -> tuple[int, list[int]]:
    missing = missing_drift_joints(skeleton)
    if missing:
        raise ValidationError(f"compensation needs the canonical joints {', '.join(missing)}")
    return skeleton.index(PELVIS_JOINT), [skeleton.index(f) for f in FEET]


def leg_length(skeleton: Skeleton) -> float:
    """Rest height of the pelvis joint above the ankles (mean of both), meters: the paper's L."""
    pelvis, feet = _indices(skeleton)
    pos = skeleton.rest_positions()
    return float(pos[pelvis, 1] - pos[feet, 1].mean())


def support_foot(heights: np.ndarray) -> np.ndarray:
    """Index (0 left, 1 right) of the supporting foot per frame, lower foot with hysteresis."""
    support = np.empty(heights.shape[0], dtype=np.int64)
    current = int(np.argmin(heights[0]))
    for f, h in enumerate(heights):
        other = 1 - current
        if h[other] < h[current] - SUPPORT_HYSTERESIS:
            current = other
        support[f] = current
    return support


def drift_report(skeleton: Skeleton, animation: Animation, *, world: np.ndarray | None = None) -> DriftReport:
    """Foot skate, skating ratio, ground penetration and root path of a clip.

    ``world``: ``forward_kinematics(skeleton, animation)`` (F, J, 4, 4), when the caller has it already.
    """
    pelvis, feet = _indices(skeleton)
    world = forward_kinematics(skeleton, animation) if world is None else world
    ankles = world[:, feet][..., :3, 3]
    rest = skeleton.rest_positions()[feet, 1]
    heights = ankles[..., 1] - rest
    support = support_foot(heights)
    frames = np.arange(animation.frame_count)
    support_pos = ankles[frames, support]
    contact = heights[frames, support] < CONTACT_HEIGHT
    step = np.linalg.norm(np.diff(support_pos[:, [0, 2]], axis=0), axis=1)
    steady = contact[1:] & contact[:-1] & (support[1:] == support[:-1])
    dt = np.diff(animation.times)
    skate = float(step[steady].sum())
    speed = step / np.where(dt > 0, dt, 1.0)
    skating = int(np.sum(steady & (speed > SKATE_SPEED)))
    root = world[:, pelvis, :3, 3]
    # Vertically the foot on the ground is the lower one (no hysteresis: that is where the weight is).
    lower = heights.min(axis=1)
    grounded = lower < CONTACT_HEIGHT
    vertical = float(np.abs(np.diff(lower))[grounded[1:] & grounded[:-1]].sum())
    floating = float(max(0.0, lower[grounded].max(initial=0.0)))
    return DriftReport(foot_skate_m=skate, skating_ratio=skating / max(int(contact.sum()), 1),
                       penetration_m=float(max(0.0, -heights.min())),
                       root_path_m=float(np.linalg.norm(np.diff(root, axis=0), axis=1).sum()),
                       contact_frames=int(contact.sum()), frames=animation.frame_count,
                       vertical_skate_m=vertical, float_m=floating)


def _with_pelvis_offsets(skeleton: Skeleton, animation: Animation, offsets: np.ndarray) -> Animation:
    """The clip with offsets (F, 3), in the pelvis's parent frame, added to the pelvis translation."""
    pelvis, _ = _indices(skeleton)
    translations = animation.translations.copy()
    translations[:, pelvis] += offsets
    return replace(animation, translations=translations, metadata=dict(animation.metadata))


def _world_to_pelvis_parent(skeleton: Skeleton, animation: Animation, offsets: np.ndarray,
                            world: np.ndarray | None = None) -> np.ndarray:
    pelvis, _ = _indices(skeleton)
    parent = skeleton.parents[pelvis]
    if parent < 0:
        return offsets
    world = forward_kinematics(skeleton, animation) if world is None else world
    parent_rot = world[:, parent, :3, :3]
    return np.einsum("fji,fj->fi", parent_rot, offsets)  # R^T d


def paper_offsets(skeleton: Skeleton, animation: Animation) -> np.ndarray:
    """Per-frame pelvis offsets ``(I - R) (0, -L, 0)`` in the pelvis's parent frame, shape (F, 3)."""
    pelvis, _ = _indices(skeleton)
    length = leg_length(skeleton)
    _, rest_r, _ = decompose_trs(skeleton.rest_local[pelvis])
    relative = quat_to_matrix(animation.rotations[:, pelvis]) @ quat_to_matrix(rest_r).T
    below = np.array([0.0, -length, 0.0])
    return below - relative @ below


#: A motion with its own root height is airborne where its lower ankle is this far above the lowest
#: it gets within :data:`GROUND_WINDOW` seconds either side (m).
AIRBORNE_HEIGHT = 0.08
GROUND_WINDOW = 0.5


def grounded_frames(lower: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Frames whose lower ankle height ``lower`` (F,) is within 8 cm of the lowest within 0.5 s (bool, F)."""
    lower = np.asarray(lower, dtype=float)
    times = np.asarray(times, dtype=float)
    start = np.searchsorted(times, times - GROUND_WINDOW, side="left")
    stop = np.searchsorted(times, times + GROUND_WINDOW, side="right")
    nearby = np.array([lower[a:b].min() for a, b in zip(start, stop)])
    grounded = lower - nearby <= AIRBORNE_HEIGHT
    # Widen each airborne run to the lowest frames around it (take-off and landing), so the whole jump
    # keeps the motion's height, not just its part above the threshold.
    air = ~grounded
    count = lower.size
    for f in np.nonzero(air & ~np.roll(air, 1) | (air & (np.arange(count) == 0)))[0]:
        a = f
        while a - 1 > 0 and lower[a - 2] < lower[a - 1]:
            a -= 1
        air[a:f] = True
    for f in np.nonzero(air & ~np.roll(air, -1) | (air & (np.arange(count) == count - 1)))[0]:
        b = f
        while b + 2 < count and lower[b + 2] < lower[b + 1]:
            b += 1
        air[f:b + 1] = True
    return ~air


def foot_lock_offsets(skeleton: Skeleton, animation: Animation, *, root_height: bool = False,
                      world: np.ndarray | None = None) -> np.ndarray:
    """Per-frame world offsets of the root that keep the supporting ankle in place, shape (F, 3).

    Horizontally the supporting ankle stays where it was (re-anchored at each
    change of support); vertically the lower ankle is put at its rest height.
    With ``root_height`` (the motion has a root height of its own) frames in
    the air keep the motion's height: their vertical offset is interpolated
    from the grounded frames around them. ``world``: ``forward_kinematics(skeleton, animation)``,
    when the caller has it already.
    """
    _, feet = _indices(skeleton)
    world = forward_kinematics(skeleton, animation) if world is None else world
    ankles = world[:, feet][..., :3, 3]
    rest = skeleton.rest_positions()[feet, 1]
    heights = ankles[..., 1] - rest
    support = support_foot(heights)
    offsets = np.zeros((animation.frame_count, 3))
    anchor = ankles[0, support[0], [0, 2]].copy()
    horizontal = np.zeros(2)
    for f in range(animation.frame_count):
        s = support[f]
        if f > 0 and s != support[f - 1]:
            anchor = ankles[f, s, [0, 2]] + horizontal  # anchor the new foot where it is now: no jump
        horizontal = anchor - ankles[f, s, [0, 2]]
        offsets[f, [0, 2]] = horizontal
    lower = heights.min(axis=1)
    vertical = -lower
    if root_height:
        grounded = grounded_frames(lower, animation.times)
        if not grounded.any():
            vertical[:] = 0.0
        elif not grounded.all():
            frames = np.arange(animation.frame_count)
            vertical = np.interp(frames, frames[grounded], vertical[grounded])
    offsets[:, 1] = vertical
    return offsets


def clip_has_root_height(skeleton: Skeleton, animation: Animation) -> bool:
    """Whether a clip moves its root joints up and down by itself (more than 1 mm), as BVH and mocap do."""
    roots = [i for i, p in enumerate(skeleton.parents) if p < 0]
    world = forward_kinematics(skeleton, animation)
    movers = list(roots) + [c for r in roots for c in skeleton.children(r)]
    return bool(np.ptp(world[:, movers, 1, 3], axis=0).max(initial=0.0) > 1e-3)


def tracks_have_root_height(tracks) -> bool:
    """Whether Euler tracks carry a vertical root translation (``hip.ty`` or ``BODY.ty`` varying by over 1 mm)."""
    for joint in ("BODY", PELVIS_JOINT):
        values = tracks.channel(joint, "ty")
        if values is not None and np.ptp(values) > 1e-3:
            return True
    return False


def compensate(skeleton: Skeleton, animation: Animation, method: str = "foot-lock", *,
               root_height: bool = False) -> tuple[Animation, DriftReport, DriftReport]:
    """Apply a pelvis translation compensation.

    Parameters
    ----------
    skeleton : Skeleton
        Needs the canonical ``hip``, ``lFoot`` and ``rFoot`` joints.
    animation : Animation
    method : {"none", "paper", "foot-lock"}, default: ``"foot-lock"``
    root_height : bool, default: False
        The clip carries a root height of its own (BVH, mocap): ``foot-lock``
        keeps it in the air (jumps stay jumps); without one (Euler tracks) the
        lower ankle is held at its rest height every frame.

    Returns
    -------
    (Animation, DriftReport, DriftReport)
        The compensated clip, and the drift before and after.

    Example
    -------
    >>> from toolkit.canonical import canonical_skeleton
    >>> from toolkit.creation import walk_in_place_tracks
    >>> from toolkit.ops.bake import bake_tracks
    >>> skeleton = canonical_skeleton()
    >>> walk = bake_tracks(skeleton, walk_in_place_tracks(seconds=2.0), fps=25)
    >>> clip, before, after = compensate(skeleton, walk, "foot-lock")
    >>> after.foot_skate_m <= before.foot_skate_m
    True
    """
    if method not in METHODS:
        raise UsageError(f"unknown compensation {method!r}; choose one of {', '.join(METHODS)}")
    world = forward_kinematics(skeleton, animation)  # the clip's pose, once for the report and the offsets
    before = drift_report(skeleton, animation, world=world)
    if method == "none":
        return animation, before, before
    if method == "paper":
        offsets = paper_offsets(skeleton, animation)
    else:
        offsets = _world_to_pelvis_parent(skeleton, animation, foot_lock_offsets(
            skeleton, animation, root_height=root_height, world=world), world)
    result = _with_pelvis_offsets(skeleton, animation, offsets)
    return result, before, drift_report(skeleton, result)
