"""Which solved frames to keep as keyframes.

``--keyframes`` modes: ``all``, ``every:N``, or ``auto[:DEGREES]`` (default 1 degree): the
fewest keyframes such that, slerping between them, each joint's rotation is within
``DEGREES`` of the solved one at 95 % of the clip's frames (world rotations, the local ones
composed down the skeleton, as the bones are seen, when the joints' parents are given, as
the capture pipeline gives them; so every joint's 95th percentile, and that of any set of
them, is within it), no joint's local rotation further than 3 x
``DEGREES`` or 3 x its own median change from frame to frame (jitter no slerp can follow),
and the pelvis within ``DEGREES`` times the canonical leg length, 0.90 m, of its solved
position. ``auto`` needs every frame solved first: :func:`select_keyframes` takes the
solved rotations, not the views; it compares against the very solve ``all`` keeps (noise
included: nothing is smoothed for it, see ``--smooth``).
"""
from __future__ import annotations

import heapq
from typing import Sequence

import numpy as np

from ..errors import UsageError, ValidationError
from ..transforms import make_sign_continuous, matrix_to_quat, quat_slerp, quat_to_matrix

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
                     meters: float | None = None, *, share: float = SHARE_BEYOND, cap: float = CAP,
                     parents: Sequence[int] | None = None) -> np.ndarray:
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
        Share of the clip's frames (the keyframes included: they are exact) at which each
        joint may be beyond ``degrees``, so that every joint's 95th percentile over the clip,
        and that of any set of joints, is within it for ``share`` <= 0.05; 0: every joint at
        every frame within it.
    cap : float
        No joint's local rotation beyond ``cap * degrees``, or beyond ``cap`` times its own
        median difference from the slerp of its two neighbouring frames where that is larger
        (jitter that no slerp follows).
    meters : float, optional
        Largest distance of the interpolated pelvis; default ``radians(degrees) * 0.90``.
    parents : sequence of int, optional
        Each joint's parent among ``rotations`` (-1: none; parents before children). Given,
        the rotations compared are the joints' world rotations (the local ones composed down
        the chain, as the bones are seen); otherwise the local ones.

    Returns
    -------
    numpy.ndarray of int
        Increasing frame indices, the first and the last frame included. Greedy: starting
        from every frame, it drops the keyframe whose loss adds the fewest joint-frames
        beyond ``degrees`` (then the one with the smallest largest error) while every joint
        stays within ``share``, ``cap`` and ``meters``.
    """
    count = rotations.shape[0]
    if count <= 2:
        return np.arange(count)
    rotations = np.asarray(rotations, dtype=np.float64)
    joints = rotations.shape[1]
    quats = make_sign_continuous(matrix_to_quat(rotations), axis=0)
    world = None if parents is None else _compose(rotations, parents)
    meters = np.radians(degrees) * PELVIS_LEVER_M if meters is None else meters
    offsets = None if offsets is None else np.asarray(offsets, dtype=np.float64)

    def slerped(a: np.ndarray, b: np.ndarray, inner: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Frames ``inner`` slerped between keys ``a`` and ``b`` (arrays of frame indices, one per row): the
        quaternions (N, J, 4), their local errors (N, J) in degrees, and whether the pelvis is within its bound (N,)."""
        t = (inner - a) / (b - a)
        q = quat_slerp(quats[a], quats[b], np.broadcast_to(t[:, None], (inner.size, joints)))
        local = np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(q * quats[inner], axis=-1)), 0.0, 1.0)))
        near = np.ones(inner.size, bool)
        if offsets is not None:
            path = offsets[a] + t[:, None] * (offsets[b] - offsets[a])
            near = np.linalg.norm(path - offsets[inner], axis=-1) <= meters
        return q, local, near

    def compared(q: np.ndarray, local: np.ndarray, inner: np.ndarray) -> np.ndarray:
        """The errors (N, J, degrees) the tolerance bounds: world rotations with ``parents``, else the local ones."""
        if world is None:
            return local
        trace = np.einsum("fjik,fjik->fj", _compose(quat_to_matrix(q), parents), world[inner])  # trace(moved^T solved)
        return np.degrees(np.arccos(np.clip((trace - 1) / 2, -1.0, 1.0)))

    # Every frame slerped from its two neighbours at once: the first losses on offer.
    middle = np.arange(1, count - 1)
    first_q, first_local, first_near = slerped(middle - 1, middle + 1, middle)
    first_seen = compared(first_q, first_local, middle)
    # The cap: ``cap`` times the tolerance, or times each joint's own median change from the slerp of its two
    # neighbouring frames, whichever is larger (jittery keypoints make every solved frame jitter by that much).
    hard = np.minimum(cap * np.maximum(degrees, np.median(first_local, axis=0)), 180.0)

    def span(a: int, b: int) -> tuple[np.ndarray, float] | None:
        """Frames between keys ``a`` and ``b``: per joint how many are beyond the tolerance (J,) and the largest
        error (degrees); None if a local rotation is beyond the cap or the pelvis beyond its bound."""
        inner = np.arange(a + 1, b)
        q, local, near = slerped(np.full(inner.size, a), np.full(inner.size, b), inner)
        if not (np.all(local <= hard) and np.all(near)):
            return None
        seen = compared(q, local, inner)
        return np.count_nonzero(seen > degrees, axis=0), float(seen.max())

    budget = int(np.floor(share * count))    # frames beyond the tolerance, per joint
    prev, following = np.arange(-1, count - 1), np.arange(1, count + 1)
    none = np.zeros(joints, dtype=np.int64)
    beyond = {(k, k + 1): none for k in range(count - 1)}    # per span between consecutive keys, per joint
    version = np.zeros(count, dtype=np.int64)
    heap: list[tuple[int, float, int, int]] = []
    pending: dict[int, np.ndarray] = {}

    def push(k: int, n: np.ndarray, worst: float) -> None:
        pending[k] = n
        heapq.heappush(heap, (int(np.sum(n - beyond[prev[k], k] - beyond[k, following[k]])), worst, k,
                              int(version[k])))

    def offer(k: int) -> None:
        version[k] += 1
        found = span(prev[k], following[k])
        if found is not None:
            push(k, *found)

    first_ok = np.all(first_local <= hard, axis=1) & first_near
    for i, k in enumerate(middle):
        if first_ok[i]:
            push(int(k), (first_seen[i] > degrees).astype(np.int64), float(first_seen[i].max()))
    used = none.copy()
    while heap:
        _, _, k, seen = heapq.heappop(heap)
        if seen != version[k]:
            continue
        a, b = prev[k], following[k]
        merged = pending.pop(k)
        added = merged - beyond[a, k] - beyond[k, b]
        if np.any(used + added > budget):
            continue    # offered again if a neighbour goes
        used += added
        del beyond[a, k], beyond[k, b]
        beyond[a, b] = merged
        following[a], prev[b] = b, a
        version[k] = -1
        for neighbour in (a, b):
            if 0 < neighbour < count - 1:
                offer(neighbour)
    return np.flatnonzero(version >= 0)


def _compose(local: np.ndarray, parents: Sequence[int]) -> np.ndarray:
    """World rotations (F, J, 3, 3) from local ones, each joint's parent given (-1: none; parents first)."""
    world = np.empty_like(local)
    for j, p in enumerate(parents):
        world[:, j] = local[:, j] if p < 0 else world[:, p] @ local[:, j]
    return world


def select_keyframes(count: int, mode: str = "auto", rotations: np.ndarray | None = None,
                     offsets: np.ndarray | None = None, parents: Sequence[int] | None = None) -> np.ndarray:
    """Frame indices to keep for ``mode`` (see the module docstring); ``auto`` needs ``rotations`` (F, J, 3, 3)
    (and, to bound the joints' world rotations, their ``parents``, see :func:`keyframes_within`)."""
    kind, value = parse_keyframe_mode(mode)
    if kind == "all" or count <= 2:
        return np.arange(count)
    if kind == "every":
        return np.unique(np.append(np.arange(0, count, int(value)), count - 1))
    if rotations is None:
        raise ValidationError("--keyframes auto needs the rotations solved at every frame")
    return keyframes_within(rotations, offsets, value, parents=parents)
