"""Which solved frames to keep as keyframes.

``--keyframes`` modes: ``all``, ``every:N``, or ``auto[:DEGREES]`` (default 1 degree): the
fewest keyframes such that, slerping between them, at most 5 % of each span's joint
rotations are further than ``DEGREES`` from the solved ones (so the 95th percentile over
the clip is within it) and none further than 3 x ``DEGREES`` (and the pelvis within that
angle times the canonical leg length, 0.90 m, of its solved position). ``auto`` needs
every frame solved first: :func:`select_keyframes` takes the solved rotations, not the
views. (The capture pipeline smooths jittery keypoints before ``auto`` keys them, see
:func:`toolkit.capture.pipeline.capture_views`.)
"""
from __future__ import annotations

import numpy as np

from ..errors import UsageError, ValidationError
from ..transforms import matrix_to_quat, make_sign_continuous, quat_slerp

#: Default tolerance of ``--keyframes auto`` (degrees).
AUTO_TOLERANCE_DEG = 1.0
#: Length (m) turning the angular tolerance into one for the pelvis path: the canonical leg.
PELVIS_LEVER_M = 0.90
#: Share of the joint rotations in each span allowed beyond the tolerance (so its 95th percentile is within it).
SHARE_BEYOND = 0.05
#: No joint rotation beyond this many times the tolerance.
CAP = 3.0


def parse_keyframe_mode(mode: str) -> tuple[str, float]:
    """``("all", 0)``, ``("every", N)`` or ``("auto", DEGREES)`` from a ``--keyframes`` value."""
    try:
        if mode == "all":
            return "all", 0.0
        if mode.startswith("every:"):
            step = int(mode.split(":", 1)[1])
            if step < 1:
                raise ValueError
            return "every", float(step)
        if mode == "auto" or mode.startswith("auto:"):
            degrees = float(mode.split(":", 1)[1]) if ":" in mode else AUTO_TOLERANCE_DEG
            if not (np.isfinite(degrees) and degrees > 0):
                raise ValueError
            return "auto", degrees
    except ValueError:
        pass
    raise UsageError(f"--keyframes must be auto[:DEGREES] (DEGREES > 0), all or every:N (N >= 1), not {mode!r}")


def keyframes_within(rotations: np.ndarray, offsets: np.ndarray | None, degrees: float,
                     meters: float | None = None, *, share: float = SHARE_BEYOND, cap: float = CAP) -> np.ndarray:
    """The fewest frames such that interpolating between them reproduces every frame within a tolerance.

    Parameters
    ----------
    rotations : array_like, shape (F, J, 3, 3)
        Solved local rotations at every frame.
    offsets : array_like, shape (F, 3), optional
        Solved pelvis offsets (meters), interpolated linearly.
    degrees : float
        The tolerance (degrees) between a slerped and a solved rotation.
    share : float
        Share of a span's joint rotations (frames from its first key to before its last)
        allowed beyond ``degrees``; 0: every joint at every frame within it.
    cap : float
        No joint rotation beyond ``cap * degrees``.
    meters : float, optional
        Largest distance of the interpolated pelvis; default ``radians(degrees) * 0.90``.

    Returns
    -------
    numpy.ndarray of int
        Increasing frame indices, the first and the last frame included. Greedy: each
        span reaches as far as it can (the fewest keys when a span that holds also holds
        inside it).
    """
    count = rotations.shape[0]
    if count <= 2:
        return np.arange(count)
    quats = make_sign_continuous(matrix_to_quat(np.asarray(rotations, dtype=np.float64)), axis=0)
    limit = np.cos(np.radians(degrees) / 2)
    hard = np.cos(min(np.radians(cap * degrees) / 2, np.pi / 2))
    meters = np.radians(degrees) * PELVIS_LEVER_M if meters is None else meters
    offsets = None if offsets is None else np.asarray(offsets, dtype=np.float64)

    def holds(a: int, b: int) -> bool:
        inner = np.arange(a + 1, b)
        t = ((inner - a) / (b - a))[:, None]
        q = quat_slerp(np.broadcast_to(quats[a], quats[inner].shape), np.broadcast_to(quats[b], quats[inner].shape),
                       np.broadcast_to(t, quats[inner].shape[:-1]))
        cos = np.abs(np.sum(q * quats[inner], axis=-1))
        # Frames a .. b-1 (the key itself is exact): at most ``share`` of their joint rotations beyond the
        # tolerance, none beyond ``cap`` times it.
        if np.count_nonzero(cos < limit) > share * (b - a) * quats.shape[1] or np.any(cos < hard):
            return False
        if offsets is not None:
            path = offsets[a] + t * (offsets[b] - offsets[a])
            if np.any(np.linalg.norm(path - offsets[inner], axis=-1) > meters):
                return False
        return True

    keys = [0]
    while keys[-1] < count - 1:
        a, b = keys[-1], keys[-1] + 1
        while b + 1 < count and holds(a, b + 1):
            b += 1
        keys.append(b)
    return np.asarray(keys)


def select_keyframes(count: int, mode: str = "auto", rotations: np.ndarray | None = None,
                     offsets: np.ndarray | None = None) -> np.ndarray:
    """Frame indices to keep for ``mode`` (see the module docstring); ``auto`` needs ``rotations`` (F, J, 3, 3)."""
    kind, value = parse_keyframe_mode(mode)
    if kind == "all" or count <= 2:
        return np.arange(count)
    if kind == "every":
        return np.unique(np.append(np.arange(0, count, int(value)), count - 1))
    if rotations is None:
        raise ValidationError("--keyframes auto needs the rotations solved at every frame")
    return keyframes_within(rotations, offsets, value)
