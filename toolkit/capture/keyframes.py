"""Which frames of the views to solve."""
from __future__ import annotations

import numpy as np

from ..errors import ValidationError


def keyframes(front: np.ndarray, side: np.ndarray, mode: str = "auto", *, min_spacing: int = 3) -> np.ndarray:
    """Frame indices to solve: ``all``, ``every:N``, or ``auto`` (local maxima of motion energy, both views).

    The first and last frame are always included.
    """
    count = front.shape[0]
    if mode == "all":
        return np.arange(count)
    if mode.startswith("every:"):
        step = int(mode.split(":", 1)[1])
        if step < 1:
            raise ValidationError(f"--keyframes every:N needs N >= 1, got {step}")
        return np.unique(np.append(np.arange(0, count, step), count - 1))
    if mode != "auto":
        raise ValidationError(f"--keyframes must be auto, all or every:N, not {mode!r}")
    both = np.concatenate([front[..., :2], side[..., :2]], axis=1)
    motion = np.nan_to_num(np.linalg.norm(np.diff(both, axis=0), axis=-1)).sum(axis=1)
    energy = np.concatenate([[0.0], motion])
    picks = [0]
    for f in np.argsort(-energy):
        if all(abs(int(f) - p) >= min_spacing for p in picks):
            picks.append(int(f))
        if len(picks) >= max(2, count // min_spacing):
            break
    return np.unique(np.array(picks + [count - 1]))
