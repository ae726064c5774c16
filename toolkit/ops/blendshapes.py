"""Blend shapes applied before skinning, as UsdSkel does: ``p' = LBS(p + sum_s offsets_s(w_s))``.

Skinning is linear in the point, so the posed offsets can be added to the skinned rest
points: ``LBS(p + d) = LBS(p) + (sum_j w_j L_j) G d`` with ``L_j`` the linear (3x3) part
of joint j's skinning matrix and ``G`` the linear part of the skin's geomBindTransform.
Only the vertices that some shape moves are touched.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Callable

import numpy as np

from ..model import Animation, BlendShape, Mesh, Skin
from ..model.blendshape import blend_weights


def mesh_blend_weights(mesh: Mesh, animation: Animation | None, frames: int) -> np.ndarray:
    """Weights (F, S) of ``mesh``'s shapes over a clip's frames (defaults where the clip has no channel)."""
    if animation is None:
        return blend_weights(mesh.blend_shapes, frames=frames)
    return blend_weights(mesh.blend_shapes, animation.blend_shape_names, animation.blend_shape_weights)


def shape_offsets(mesh: Mesh, weights: np.ndarray, *, normals: bool = False
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Summed offsets of every shape at ``weights`` (F, S): the vertices touched (N,) and offsets (F, N, 3)."""
    weights = np.atleast_2d(np.asarray(weights, dtype=np.float64))
    frames = weights.shape[0]
    if not mesh.blend_shapes:
        return np.zeros(0, dtype=np.int64), np.zeros((frames, 0, 3))
    touched = np.unique(np.concatenate([s.vertex_indices(mesh.vertex_count) for s in mesh.blend_shapes]))
    out = np.zeros((frames, touched.size, 3))
    for s, shape in enumerate(mesh.blend_shapes):
        w = weights[:, s]
        if not np.any(w):
            continue
        rows = np.searchsorted(touched, shape.vertex_indices(mesh.vertex_count))
        np.add.at(out, (slice(None), rows), shape.offsets_at(w, normals=normals))  # type: ignore[arg-type]  # numpy's stub: no tuple index
    return touched, out


def morphed_points(mesh: Mesh, weights: np.ndarray) -> np.ndarray:
    """Rest points with the shapes applied, (F, V, 3), meters (for meshes without a skin)."""
    weights = np.atleast_2d(weights)
    touched, offsets = shape_offsets(mesh, weights)
    out = np.repeat(mesh.points[None], weights.shape[0], axis=0)
    out[:, touched] += offsets
    return out


def add_skinned_offsets(posed: np.ndarray, mesh: Mesh, skin: Skin, skinning: np.ndarray,
                        weights: np.ndarray, *, chunk_frames: int = 16) -> np.ndarray:
    """Add the blend-shape offsets, carried by the skin, to skinned rest points in place.

    Parameters
    ----------
    posed : numpy.ndarray, shape (F, V, 3)
        ``LBS(p)`` from :func:`toolkit.ops.lbs.skin_points` (float32 or float64).
    mesh, skin : Mesh, Skin
    skinning : array_like, shape (F, J, 4, 4)
        Skinning matrices of the same frames.
    weights : array_like, shape (F, S)
        Shape weights per frame (:func:`mesh_blend_weights`).

    Returns
    -------
    numpy.ndarray
        ``posed``, now ``LBS(p + d)``.
    """
    touched, offsets = shape_offsets(mesh, weights)
    if touched.size == 0 or not np.any(offsets):
        return posed
    bound = offsets @ skin.geom_bind[:3, :3].T                           # (F, N, 3)
    idx = skin.joint_indices[touched]                                    # (N, K)
    w = skin.weights[touched]                                            # (N, K)
    skinning = np.asarray(skinning, dtype=np.float64)
    for start in range(0, posed.shape[0], chunk_frames):
        stop = min(posed.shape[0], start + chunk_frames)
        linear = skinning[start:stop, :, :3, :3]
        blended = np.zeros((stop - start, touched.size, 3, 3))
        for k in range(idx.shape[1]):
            blended += w[None, :, k, None, None] * linear[:, idx[:, k]]
        posed[start:stop, touched] += np.einsum("fnij,fnj->fni", blended, bound[start:stop]).astype(posed.dtype)
    return posed


def split_inbetweens(mesh: Mesh) -> tuple[Mesh, Callable[[np.ndarray], np.ndarray]]:
    """``mesh`` with each shape's inbetweens as shapes of their own, and the map of weights onto them.

    For a format without inbetweens (glTF morph targets). A shape with inbetweens becomes its full
    shape (same name, at weight 1) and one shape per inbetween (``name@weight``); the map takes the
    original weights (F, S) to the new shapes' (F, S'): at weight ``w`` between two knots
    (0, the inbetweens and 1, in weight order) the two knots' shapes get ``1 - u`` and ``u``
    (extrapolated past the ends), so the summed offsets equal :meth:`BlendShape.offsets_at` at every
    weight, normal offsets too. Default weights are carried the same way. A mesh without inbetweens
    comes back as it is, with the identity map.
    """
    if not any(s.inbetweens for s in mesh.blend_shapes):
        return mesh, lambda weights: np.asarray(weights, dtype=np.float64)
    taken = {s.name for s in mesh.blend_shapes}
    shapes: list[BlendShape] = []
    plans: list[tuple[int, np.ndarray | None, np.ndarray | None]] = []  # (column, knots, knot columns)
    for s, shape in enumerate(mesh.blend_shapes):
        if not shape.inbetweens:
            plans.append((len(shapes), None, None))
            shapes.append(shape)
            continue
        columns = [-1]  # the rest (weight 0) is no shape
        for between in shape.inbetweens:
            name = f"{shape.name}@{between.weight:g}"
            while name in taken:
                name += "_"
            taken.add(name)
            columns.append(len(shapes))
            shapes.append(BlendShape(name=name, offsets=between.offsets, indices=shape.indices,
                                     normal_offsets=None if shape.normal_offsets is None else
                                     (between.normal_offsets if between.normal_offsets is not None
                                      else np.zeros_like(shape.offsets))))
        columns.append(len(shapes))
        shapes.append(replace(shape, inbetweens=()))
        knots = np.array([0.0] + [b.weight for b in shape.inbetweens] + [1.0])
        order = np.argsort(knots, kind="stable")
        plans.append((s, knots[order], np.array(columns)[order]))

    def to_split(weights: np.ndarray) -> np.ndarray:
        weights = np.atleast_2d(np.asarray(weights, dtype=np.float64))
        out = np.zeros((weights.shape[0], len(shapes)))
        for s, (column, knots, columns) in enumerate(plans):
            w = weights[:, s]
            if knots is None or columns is None:
                out[:, column] = w
                continue
            segment = np.clip(np.searchsorted(knots, w, side="right") - 1, 0, knots.size - 2)
            w0, w1 = knots[segment], knots[segment + 1]
            with np.errstate(divide="ignore", invalid="ignore"):
                u = np.where(w1 > w0, (w - w0) / (w1 - w0), 0.0)
            frames = np.arange(w.size)
            for side, share in ((columns[segment], 1.0 - u), (columns[segment + 1], u)):
                keep = side >= 0
                np.add.at(out, (frames[keep], side[keep]), share[keep])
        return out

    defaults = to_split(np.array([[s.default_weight for s in mesh.blend_shapes]]))[0]
    shapes = [replace(shape, default_weight=float(d)) for shape, d in zip(shapes, defaults)]
    return replace(mesh, blend_shapes=tuple(shapes)), to_split
