"""Skin: linear-blend-skinning influences of one mesh on a skeleton."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..conventions import LINEAR_BLEND_SKINNING, SKINNING_METHODS
from ..errors import ValidationError
from ._arrays import frozen_array


@dataclass(frozen=True, eq=False)
class Skin:
    """Per-vertex joint influences, padded to K slots.

    Construction checks shapes, dtypes and finiteness only; whether weights
    sum to 1, are sorted or repeat a joint is the business of
    :func:`toolkit.ops.validate.validate_skin`, so that bad input can be loaded
    and reported on.

    Parameters
    ----------
    joint_indices : array_like of int, shape (V, K)
        Skeleton joint index per influence slot; unused slots hold 0.
    weights : array_like, shape (V, K)
        Weight per slot; unused slots hold 0. LBS needs each row to sum to 1
        (the paper's eq. 2).
    geom_bind : array_like, shape (4, 4), default: identity
        Transform from the mesh's own space to the bind (world) space, applied
        before skinning (UsdSkel's ``geomBindTransform``).
    method : str, default: "linear"
        ``"linear"`` (linear blend skinning, the paper's eq. 1) or ``"dual_quaternion"``
        (UsdSkel's ``dualQuaternion``); see :mod:`toolkit.ops.skinning`.
    """

    joint_indices: np.ndarray
    weights: np.ndarray
    geom_bind: np.ndarray = None  # type: ignore[assignment]
    method: str = LINEAR_BLEND_SKINNING

    def __post_init__(self) -> None:
        idx = np.asarray(self.joint_indices)
        w = np.asarray(self.weights, dtype=np.float64)
        if idx.ndim == 1:
            idx = idx[:, None]
        if w.ndim == 1:
            w = w[:, None]
        if idx.ndim != 2 or not np.issubdtype(idx.dtype, np.integer):
            raise ValidationError(f"joint_indices must be integers of shape (V, K), got "
                                  f"{idx.shape} of {idx.dtype}")
        if w.shape != idx.shape:
            raise ValidationError(f"weights shape {w.shape} differs from joint_indices shape {idx.shape}")
        if idx.shape[1] == 0:
            raise ValidationError("a skin needs at least one influence slot (K >= 1)")
        bind = np.eye(4) if self.geom_bind is None else np.asarray(self.geom_bind, dtype=np.float64)
        if bind.shape != (4, 4) or not np.all(np.isfinite(bind)):
            raise ValidationError(f"geom_bind must be a finite 4x4 matrix, got shape {bind.shape}")
        object.__setattr__(self, "joint_indices", frozen_array(idx, np.int32))
        object.__setattr__(self, "weights", frozen_array(w))
        object.__setattr__(self, "geom_bind", frozen_array(bind))
        if self.method not in SKINNING_METHODS:
            raise ValidationError(f"skinning method must be one of {', '.join(SKINNING_METHODS)}, "
                                  f"got {self.method!r}")

    @property
    def vertex_count(self) -> int:
        """Number of vertices V."""
        return int(self.weights.shape[0])

    @property
    def influences(self) -> int:
        """Number of influence slots K per vertex."""
        return int(self.weights.shape[1])

    def dense(self, joint_count: int) -> np.ndarray:
        """Weights as a dense (V, J) matrix; repeated joints on a vertex add up."""
        out = np.zeros((self.vertex_count, joint_count))
        rows = np.repeat(np.arange(self.vertex_count), self.influences)
        np.add.at(out, (rows, self.joint_indices.reshape(-1)), self.weights.reshape(-1))
        return out
