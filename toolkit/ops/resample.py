"""Resampling: keys at any times to frames at ``j / v``; rotations by slerp, translations linearly."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..errors import UsageError
from ..model import Animation
from ..transforms import make_sign_continuous, quat_slerp


def frame_times(start: float, stop: float, fps: float) -> np.ndarray:
    """Frame times ``j / fps`` for ``j = round(fps * start) .. round(fps * stop)`` (the paper's j = round(v t))."""
    if not fps > 0 or not np.isfinite(fps):
        raise UsageError(f"fps must be positive, got {fps}")
    from ..limits import check_frames

    check_frames(start, stop, fps)  # before the frames are allocated
    first, last = int(round(fps * start)), int(round(fps * stop))
    return np.arange(first, last + 1) / fps


def _brackets(key_times: np.ndarray, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = key_times.size
    i = np.clip(np.searchsorted(key_times, times, side="right") - 1, 0, max(n - 2, 0))
    if n == 1:
        return i, np.zeros_like(times)
    span = key_times[i + 1] - key_times[i]
    return i, np.clip((times - key_times[i]) / span, 0.0, 1.0)


def sample_quaternions(key_times: np.ndarray, quats: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Slerp between key quaternions (shortest arc), held before the first and after the last key.

    Parameters
    ----------
    key_times : array_like, shape (K,)
    quats : array_like, shape (K, ..., 4)
    times : array_like, shape (F,)

    Returns
    -------
    numpy.ndarray, shape (F, ..., 4)
        Unit, sign-continuous quaternions.
    """
    key_times = np.asarray(key_times, dtype=np.float64)
    quats = make_sign_continuous(np.asarray(quats, dtype=np.float64), axis=0)
    i, u = _brackets(key_times, np.asarray(times, dtype=np.float64))
    if key_times.size == 1:
        return np.repeat(quats[:1], len(times), axis=0)
    u = u.reshape((-1,) + (1,) * (quats.ndim - 2))
    return make_sign_continuous(quat_slerp(quats[i], quats[i + 1], np.broadcast_to(u, quats[i].shape[:-1])), axis=0)


def sample_linear(key_times: np.ndarray, values: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Linear interpolation of (K, ...) values at ``times``, held at both ends."""
    key_times = np.asarray(key_times, dtype=np.float64)
    values = np.asarray(values, dtype=np.float64)
    i, u = _brackets(key_times, np.asarray(times, dtype=np.float64))
    if key_times.size == 1:
        return np.repeat(values[:1], len(times), axis=0)
    u = u.reshape((-1,) + (1,) * (values.ndim - 1))
    return values[i] + u * (values[i + 1] - values[i])


def sample_animation(animation: Animation, times: np.ndarray) -> Animation:
    """The clip evaluated at arbitrary ``times`` (seconds; held outside its span), slerp for rotations."""
    times = np.atleast_1d(np.asarray(times, dtype=np.float64))
    assert animation.scales is not None and animation.blend_shape_weights is not None  # Animation fills them
    return Animation(name=animation.name, fps=animation.fps, times=times,
                     rotations=sample_quaternions(animation.times, animation.rotations, times),
                     translations=sample_linear(animation.times, animation.translations, times),
                     scales=sample_linear(animation.times, animation.scales, times),
                     blend_shape_names=animation.blend_shape_names,
                     blend_shape_weights=sample_linear(animation.times, animation.blend_shape_weights, times),
                     metadata=dict(animation.metadata))


def resample(animation: Animation, fps: float) -> Animation:
    """The clip sampled at ``fps`` over its own time span (slerp for rotations).

    Result: a clip whose times are ``j / fps`` from ``round(fps t0)`` to ``round(fps t1)``.
    """
    times = frame_times(float(animation.times[0]), float(animation.times[-1]), fps)
    return replace(sample_animation(animation, times), fps=fps)
