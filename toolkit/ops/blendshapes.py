"""Blend shapes applied before skinning, as UsdSkel does: ``p' = LBS(p + sum_s offsets_s(w_s))``.

Skinning is linear in the point, so the posed offsets can be added to the skinned rest
points: ``LBS(p + d) = LBS(p) + (sum_j w_j L_j) G d`` with ``L_j`` the linear (3x3) part
of joint j's skinning matrix and ``G`` the linear part of the skin's geomBindTransform.
Only the vertices that some shape moves are touched.
"""
from __future__ import annotations

import numpy as np

from ..model import Animation, Mesh, Skin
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
