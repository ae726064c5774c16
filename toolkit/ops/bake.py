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
