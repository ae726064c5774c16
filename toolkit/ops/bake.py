"""Bake Euler tracks onto a skeleton: the paper's section 5, steps b-d."""
from __future__ import annotations

import numpy as np

from ..canonical import suggest_joint_names
from ..errors import ValidationError
from ..model import Animation, Skeleton
from ..model.tracks import EulerTracks
from ..transforms import decompose_trs, euler_to_quat, quat_multiply
from .resample import frame_times, sample_linear, sample_quaternions


def bake_tracks(skeleton: Skeleton, tracks: EulerTracks, *, fps: float | None = None,
                name: str = "motion") -> Animation:
    """An :class:`Animation` on ``skeleton`` from keyframed Euler tracks.

    Frames are at ``t = j / v`` for ``j = round(v t_first) .. round(v t_last)``
    (v = ``fps``, default the tracks' own). Between keys, each joint's rotation
    ``R = Rz Ry Rx`` (in the tracks' order) is interpolated by quaternion slerp,
    translations linearly. A joint's local rotation is its rest rotation times
    the track rotation (rotation about the rest, parent-aligned axes: eq. 3 on
    the canonical skeleton); translation channels are offsets from the rest
    position. Joints without tracks stay at rest. ``shape:NAME`` columns become the clip's
    blend-shape weights (linear between keys).

    Parameters
    ----------
    skeleton : Skeleton
        Joint names must include the tracks' joints.
    tracks : EulerTracks
    fps : float, optional
    name : str, default: ``"motion"``

    Returns
    -------
    Animation
        ``fps`` samples per second, ``round(v (t_last - t_first)) + 1`` frames.

    Example
    -------
    >>> from toolkit.canonical import canonical_skeleton
    >>> from toolkit.creation import wave_tracks
    >>> clip = bake_tracks(canonical_skeleton(), wave_tracks(seconds=2.0), fps=25, name="wave")
    >>> clip.name, clip.frame_count, clip.fps
    ('wave', 51, 25.0)
    """
    rate = float(fps or tracks.fps)
    times = frame_times(float(tracks.times[0]), float(tracks.times[-1]), rate)
    rest_t, rest_r, rest_s = decompose_trs(skeleton.rest_local)
    frames, joints = times.size, skeleton.joint_count
    rotations = np.broadcast_to(rest_r, (frames, joints, 4)).copy()
    translations = np.broadcast_to(rest_t, (frames, joints, 3)).copy()
    for joint in tracks.joints:
        if joint not in skeleton.names:
            near = suggest_joint_names(joint, skeleton.names)
            hint = f"; nearest: {', '.join(near)}" if near else ""
            raise ValidationError(f"the tracks drive joint {joint!r}, which the skeleton does not have{hint}")
        j = skeleton.index(joint)
        keys = euler_to_quat(tracks.angles(joint), tracks.order_of(joint))
        rotations[:, j] = quat_multiply(rest_r[j], sample_quaternions(tracks.times, keys, times))
        offsets = tracks.offsets(joint)
        if offsets is not None:
            translations[:, j] = rest_t[j] + sample_linear(tracks.times, offsets, times)
    shapes = tracks.shapes
    return Animation(name=name, fps=rate, times=times, rotations=rotations, translations=translations,
                     scales=np.broadcast_to(rest_s, (frames, joints, 3)), blend_shape_names=shapes,
                     blend_shape_weights=sample_linear(tracks.times, tracks.shape_weights(), times) if shapes else None,
                     metadata={"source": tracks.metadata.get("source"), "order": tracks.order})


#: How far a figure's rest joint may sit from the canonical one (meters) and still take tracks as they are.
CANONICAL_REST_TOLERANCE = 1e-3


def has_canonical_rest(skeleton: Skeleton) -> bool:
    """Whether ``skeleton`` is the canonical skeleton in its T-pose: the same joints, rest axes the
    world axes, every joint within 1 mm of its canonical place."""
    from ..canonical import canonical_skeleton

    canonical = canonical_skeleton()
    if tuple(skeleton.names) != tuple(canonical.names):
        return False
    rest_r = decompose_trs(skeleton.rest_local)[1]
    if not np.allclose(np.abs(rest_r[:, 3]), 1.0, atol=1e-9):
        return False
    return bool(np.abs(skeleton.rest_positions() - canonical.rest_positions()).max() < CANONICAL_REST_TOLERANCE)


def bake_motion(skeleton: Skeleton, tracks: EulerTracks, *, fps: float | None = None, name: str = "motion",
                relative_to: str = "canonical") -> tuple[Animation, dict | None]:
    """Tracks as a motion of any figure: the same limb directions as on the canonical figure.

    A track's rotations are relative to the canonical T-pose (``relative_to="canonical"``,
    what ``toolkit track`` writes and the bundled motions are): they are baked onto the
    canonical skeleton, then carried onto ``skeleton`` by the rest-pose retarget
    (:func:`toolkit.ops.retarget.retarget`, bone directions), so an A-pose figure, or one
    with another spine curve, points its limbs where the canonical figure does; the pelvis
    displacement from rest is scaled by the ratio of leg lengths (the figure's over the
    canonical 0.90 m). On the canonical skeleton itself this is :func:`bake_tracks`.
    ``relative_to="figure"`` (a Poser pose, whose dials turn the figure's own rest) bakes
    the rotations on top of the figure's rest directly.

    Returns
    -------
    (Animation, dict or None)
        The clip on ``skeleton``, and the retarget report (``None`` when there was no retarget).
    """
    if relative_to not in ("canonical", "figure"):
        raise ValidationError(f"relative_to must be 'canonical' or 'figure', not {relative_to!r}")
    if relative_to == "figure" or has_canonical_rest(skeleton):
        return bake_tracks(skeleton, tracks, fps=fps, name=name), None
    from dataclasses import replace

    from ..canonical import ROOT_JOINT, canonical_skeleton
    from .retarget import retarget

    canonical = canonical_skeleton()
    for joint in tracks.joints:
        if joint not in skeleton.names:
            near = suggest_joint_names(joint, skeleton.names)
            hint = f"; nearest: {', '.join(near)}" if near else ""
            raise ValidationError(f"the tracks drive joint {joint!r}, which the skeleton does not have{hint}")
    # The root (BODY) has no bone direction to carry over (the canonical one points up to the pelvis, a
    # Poser figure's down): it stays out of the retarget, and its own channels, a whole-figure move, go on after.
    body = [c for c, column in enumerate(tracks.columns) if column.rpartition(".")[0] == ROOT_JOINT]
    rest = replace(tracks, columns=tuple(c for k, c in enumerate(tracks.columns) if k not in body),
                   values=np.delete(tracks.values, body, axis=1)) if body else tracks
    clip = bake_tracks(canonical, rest, fps=fps, name=name)
    mapping = {n: n for n in canonical.names if n in skeleton.names and n != ROOT_JOINT}
    moved, report = retarget(canonical, clip, skeleton, mapping=mapping, root_from_rest=True)
    rotations, translations = moved.rotations.copy(), moved.translations.copy()
    if body and ROOT_JOINT in skeleton.names:
        root = bake_tracks(skeleton, replace(tracks, columns=tuple(tracks.columns[c] for c in body),
                                             values=tracks.values[:, body]), fps=fps)
        j = skeleton.index(ROOT_JOINT)
        rotations[:, j], translations[:, j] = root.rotations[:, j], root.translations[:, j]
    moved = Animation(name=name, fps=moved.fps, times=moved.times, rotations=rotations,
                      translations=translations, scales=moved.scales, blend_shape_names=clip.blend_shape_names,
                      blend_shape_weights=clip.blend_shape_weights,
                      metadata={**clip.metadata, "relative_to": "canonical"})
    return moved, report.as_dict()
