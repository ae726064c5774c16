"""Blend shapes (glTF morph targets, UsdSkel BlendShapes, Poser morph targets): offsets of a mesh's points."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ValidationError
from ._arrays import frozen_array


@dataclass(frozen=True, eq=False)
class Inbetween:
    """An intermediate shape reached at ``weight`` (0 < weight < 1 usually) on the way to the full shape.

    Parameters
    ----------
    weight : float
    offsets : array_like, shape (N, 3)
        Point offsets at that weight, meters, for the same points as the shape's.
    normal_offsets : array_like, shape (N, 3), optional
    """

    weight: float
    offsets: np.ndarray
    normal_offsets: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class BlendShape:
    """A named set of point offsets, applied before skinning with a weight (UsdSkel's order).

    ``points + w * offsets`` at weight ``w`` without inbetweens; with inbetweens the offsets
    are interpolated piecewise linearly through ``(0, 0)``, each ``(weight_k, offsets_k)`` and
    ``(1, offsets)`` in weight order (an inbetween may be below 0 or above 1), and extrapolated
    beyond the ends by the nearest segment (UsdSkel's rule).

    Parameters
    ----------
    name : str
        The channel name that animations drive (unique within a mesh).
    offsets : array_like, shape (N, 3)
        Point offsets at weight 1, meters (in the mesh's rest space).
    indices : array_like of int, shape (N,), optional
        The vertices the offsets belong to; ``None`` means every vertex in order (N == V).
    normal_offsets : array_like, shape (N, 3), optional
    inbetweens : tuple of Inbetween
    default_weight : float, default 0
        The weight when no animation drives the shape (a dial's value, glTF ``mesh.weights``).
    """

    name: str
    offsets: np.ndarray
    indices: np.ndarray | None = None
    normal_offsets: np.ndarray | None = None
    inbetweens: tuple[Inbetween, ...] = ()
    default_weight: float = 0.0

    def __post_init__(self) -> None:
        where = f"blend shape {self.name!r}"
        offsets = np.asarray(self.offsets, dtype=np.float64)
        if offsets.ndim != 2 or offsets.shape[1] != 3 or not np.all(np.isfinite(offsets)):
            raise ValidationError(f"offsets must be finite with shape (N, 3), got {offsets.shape}", where=where)
        count = offsets.shape[0]
        object.__setattr__(self, "offsets", frozen_array(offsets))
        if self.indices is not None:
            indices = np.asarray(self.indices)
            if indices.shape != (count,) or not np.issubdtype(indices.dtype, np.integer):
                raise ValidationError(f"indices must be {count} integers, got shape {indices.shape}", where=where)
            if count and indices.min() < 0:
                raise ValidationError("indices must not be negative", where=where)
            object.__setattr__(self, "indices", frozen_array(indices, np.int64))
        if self.normal_offsets is not None:
            normals = np.asarray(self.normal_offsets, dtype=np.float64)
            if normals.shape != (count, 3) or not np.all(np.isfinite(normals)):
                raise ValidationError(f"normal_offsets must be finite with shape ({count}, 3)", where=where)
            object.__setattr__(self, "normal_offsets", frozen_array(normals))
        inbetweens = tuple(sorted(self.inbetweens, key=lambda b: b.weight))
        for b in inbetweens:
            if not np.isfinite(b.weight) or np.asarray(b.offsets).shape != (count, 3):
                raise ValidationError(f"inbetween at weight {b.weight} must have offsets of shape ({count}, 3)",
                                      where=where)
        object.__setattr__(self, "inbetweens", tuple(
            Inbetween(float(b.weight), frozen_array(b.offsets),
                      None if b.normal_offsets is None else frozen_array(b.normal_offsets)) for b in inbetweens))
        if not np.isfinite(self.default_weight):
            raise ValidationError("default_weight must be finite", where=where)
        object.__setattr__(self, "default_weight", float(self.default_weight))

    @property
    def count(self) -> int:
        """Number of offset rows N."""
        return int(self.offsets.shape[0])

    def vertex_indices(self, vertex_count: int) -> np.ndarray:
        """The vertices (N,) the offsets apply to."""
        return np.arange(vertex_count) if self.indices is None else self.indices

    def offsets_at(self, weights: np.ndarray, *, normals: bool = False) -> np.ndarray:
        """Offsets (F, N, 3) at each weight of ``weights`` (F,), through the inbetweens.

        With ``normals=True`` the normal offsets (zeros where the shape has none).
        """
        w = np.asarray(weights, dtype=np.float64).reshape(-1)
        full = self.normal_offsets if normals else self.offsets
        if full is None:
            return np.zeros((w.size, self.count, 3))
        if not self.inbetweens:
            return w[:, None, None] * full
        zero = np.zeros_like(full)
        # The knots in weight order: an inbetween may lie below 0 or above 1 (OpenUSD's blendshapes.usda has
        # them at -0.499 and 1.5), so the rest (0) and the full shape (1) are sorted in among them.
        knots = [0.0] + [b.weight for b in self.inbetweens] + [1.0]
        shapes = [zero] + [(b.normal_offsets if normals else b.offsets) for b in self.inbetweens] + [full]
        order = np.argsort(knots, kind="stable")
        filled = [zero if shapes[k] is None else shapes[k] for k in order]
        knots_arr = np.asarray(knots)[order]
        segment = np.clip(np.searchsorted(knots_arr, w, side="right") - 1, 0, len(knots) - 2)
        w0, w1 = knots_arr[segment], knots_arr[segment + 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(w1 > w0, (w - w0) / (w1 - w0), 0.0)
        stack = np.stack(filled)                                  # (K, N, 3)
        return stack[segment] + u[:, None, None] * (stack[segment + 1] - stack[segment])


def blend_weights(shapes: tuple[BlendShape, ...], names: tuple[str, ...] = (),
                  values: np.ndarray | None = None, frames: int = 1) -> np.ndarray:
    """Weights (F, S) of a mesh's shapes: from an animation's channels by name, else their defaults.

    Parameters
    ----------
    shapes : tuple of BlendShape
    names : tuple of str
        An animation's blend-shape channel names (``Animation.blend_shape_names``).
    values : array_like, shape (F, len(names)), optional
        That animation's weights.
    frames : int
        F when there is no animation.
    """
    if values is not None:
        frames = int(np.asarray(values).shape[0])
    out = np.tile([s.default_weight for s in shapes], (frames, 1)).reshape(frames, len(shapes))
    column = {n: c for c, n in enumerate(names)}
    for s, shape in enumerate(shapes):
        if values is not None and shape.name in column:
            out[:, s] = np.asarray(values)[:, column[shape.name]]
    return out
