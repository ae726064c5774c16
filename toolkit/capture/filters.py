"""Temporal filters for keypoint trajectories (F, ...) sampled at a fixed rate."""
from __future__ import annotations

import numpy as np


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


def fill_gaps(values: np.ndarray) -> np.ndarray:
    """Linear interpolation over NaN frames of (F, ...) data, per component; held at both ends."""
    out = values.copy()
    flat = out.reshape(out.shape[0], -1)
    frames = np.arange(out.shape[0])
    for c in range(flat.shape[1]):
        good = np.isfinite(flat[:, c])
        if good.any() and not good.all():
            flat[~good, c] = np.interp(frames[~good], frames[good], flat[good, c])
    return out
