"""Linear blend skinning, the paper's eq. 1: ``V = sum_i w_i M_{i,k} M_{i,0}^-1 V0``."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import ValidationError
from ..model import Animation, Asset, Mesh, Skeleton, Skin
from ..transforms import invert_affine
from ..conventions import DUAL_QUATERNION_SKINNING
from .blendshapes import add_skinned_offsets, mesh_blend_weights, morphed_points
from .fk import forward_kinematics
from .skinning import dual_quaternion_skin_points

if TYPE_CHECKING:  # pragma: no cover
    from scipy import sparse

def skinning_matrices(skeleton: Skeleton, world: np.ndarray) -> np.ndarray:
    """``world @ inverse(bind_world)`` per joint: the paper's ``M_{i,k} M_{i,0}^-1``.

    Parameters
    ----------
    skeleton : Skeleton
    world : array_like, shape (..., J, 4, 4)
        Posed world transforms (from :func:`toolkit.ops.fk.forward_kinematics`).

    Returns
    -------
    numpy.ndarray, shape (..., J, 4, 4)
    """
    return np.asarray(world, dtype=np.float64) @ invert_affine(skeleton.bind_world)


def weight_matrix(skin: Skin, joint_count: int) -> "sparse.csr_matrix":
    """The skin's weights as a sparse (V, J) matrix; a joint repeated on a vertex adds up."""
    from scipy import sparse

    rows = np.repeat(np.arange(skin.vertex_count), skin.influences)
    w = sparse.csr_matrix((skin.weights.reshape(-1), (rows, skin.joint_indices.reshape(-1))),
                          shape=(skin.vertex_count, joint_count))
    w.sum_duplicates()
    return w


def skin_points(points: np.ndarray, skin: Skin, skinning: np.ndarray, *, dtype: type = np.float64,
                chunk_vertices: int = 4096) -> np.ndarray:
    """Skin rest points with per-joint skinning matrices.

    Each point is first taken to bind space by ``skin.geom_bind``, then moved
    by the weighted sum of its joints' skinning matrices (eq. 1). Weights are
    used as given: rows that do not sum to 1 shrink or grow the mesh, as the
    paper warns; validate or normalize first.

    All frames are skinned by one matrix product per chunk of vertices:
    ``out[v, (f, i)] = sum_(j, c) A[v, (j, c)] S[(j, c), (f, i)]`` with
    ``A[v, (j, c)] = w_vj p_vc`` (the weighted homogeneous point, 4 per joint) and
    ``S`` the skinning matrices' rows. Temporary memory is bounded by
    ``chunk_vertices``, not by frames times vertices.

    Parameters
    ----------
    points : array_like, shape (V, 3)
        Rest points in the mesh's own space, meters.
    skin : Skin
    skinning : array_like, shape (J, 4, 4) or (F, J, 4, 4)
        From :func:`skinning_matrices`.
    dtype : numpy dtype, default: float64
        Precision of the product; float32 is about twice as fast (export precision).
    chunk_vertices : int, default: 4096

    Returns
    -------
    numpy.ndarray, shape (V, 3) or (F, V, 3)
        A frame-major view of a vertex-major buffer.
    """
    points = np.asarray(points, dtype=np.float64)
    skinning = np.asarray(skinning, dtype=np.float64)
    single = skinning.ndim == 3
    if single:
        skinning = skinning[None]
    frames, joints = skinning.shape[:2]
    vertices = skin.vertex_count
    if points.shape != (vertices, 3):
        raise ValidationError(f"points must have shape ({vertices}, 3), got {points.shape}")
    idx = skin.joint_indices.astype(np.int64)
    if idx.size and (idx.min() < 0 or idx.max() >= joints):
        raise ValidationError(f"skin uses joint {int(idx.max())} but only {joints} skinning matrices were given")
    bound = points @ skin.geom_bind[:3, :3].T + skin.geom_bind[:3, 3]
    homogeneous = np.hstack([bound, np.ones((vertices, 1))])
    # S[(j, c), (f, i)] = skinning[f, j, i, c] for the three upper rows i.
    rows: np.ndarray = np.ascontiguousarray(skinning[:, :, :3, :].transpose(1, 3, 0, 2).reshape(joints * 4, frames * 3),
                                dtype=dtype)
    out: np.ndarray = np.empty((vertices, frames, 3), dtype=dtype)
    weights = skin.weights
    width = joints * 4
    for start in range(0, vertices, chunk_vertices):
        stop = min(vertices, start + chunk_vertices)
        n = stop - start
        local = np.arange(n)[:, None, None]
        cols = idx[start:stop, :, None] * 4 + np.arange(4)[None, None, :]           # (n, K, 4)
        values = weights[start:stop, :, None] * homogeneous[start:stop, None, :]   # (n, K, 4)
        flat = (local * width + cols).reshape(-1)
        a = np.bincount(flat, weights=values.reshape(-1), minlength=n * width).reshape(n, width)
        np.matmul(a.astype(dtype, copy=False), rows, out=out[start:stop].reshape(n, frames * 3))
    result = out.transpose(1, 0, 2)
    return result[0] if single else result


def skin_points_reference(points: np.ndarray, skin: Skin, skinning: np.ndarray) -> np.ndarray:
    """Eq. 1 written out per influence (slow, float64): the oracle the fast path is tested against."""
    points = np.asarray(points, dtype=np.float64)
    skinning = np.asarray(skinning, dtype=np.float64)
    single = skinning.ndim == 3
    if single:
        skinning = skinning[None]
    bound = points @ skin.geom_bind[:3, :3].T + skin.geom_bind[:3, 3]
    out = np.zeros((skinning.shape[0], skin.vertex_count, 3))
    for k in range(skin.influences):
        m = skinning[:, skin.joint_indices[:, k]]                                     # (F, V, 4, 4)
        moved = np.einsum("fvij,vj->fvi", m[..., :3, :3], bound) + m[..., :3, 3]
        out += skin.weights[None, :, k, None] * moved
    return out[0] if single else out


def skin_mesh(skeleton: Skeleton, mesh: Mesh, skin: Skin,
              animation: Animation | None = None) -> np.ndarray:
    """Posed points of a skinned mesh at every frame of ``animation``.

    Parameters
    ----------
    skeleton : Skeleton
    mesh : Mesh
    skin : Skin
    animation : Animation, optional
        ``None`` poses the skeleton at rest (which equals the bind pose when
        the skeleton was bound at rest).

    Returns
    -------
    numpy.ndarray, shape (F, V, 3)
        World-space points, meters.
    """
    skinning = skinning_matrices(skeleton, forward_kinematics(skeleton, animation))
    if skinning.ndim == 3:
        return skin_points(mesh.points, skin, skinning)
    return pose_points(mesh, skin, skinning, animation)


def skin_asset(asset: Asset, clip: int | None = 0, *, dtype: type = np.float64) -> list[np.ndarray | None]:
    """Posed points of every skinned mesh of ``asset`` at every frame of one clip.

    Parameters
    ----------
    asset : Asset
    clip : int or None, default: 0
        Index into ``asset.animations``; ``None`` (or an asset without
        animation) poses the skeleton at rest.

    Returns
    -------
    list of (numpy.ndarray of shape (F, V, 3) or None)
        One entry per mesh; ``None`` for meshes without a skin.

    Example
    -------
    >>> import toolkit
    >>> asset = toolkit.read("fixtures/humanoid-wave.glb")
    >>> points = toolkit.skin(asset)[0]            # every frame of the first clip
    >>> points.shape == (asset.animations[0].frame_count, asset.meshes[0].vertex_count, 3)
    True
    """
    if asset.skeleton is None:
        return [None for _ in asset.meshes]
    animation = asset.animations[clip] if clip is not None and asset.animations else None
    skinning = skinning_matrices(asset.skeleton, forward_kinematics(asset.skeleton, animation))
    return [None if skin is None else pose_points(mesh, skin, skinning, animation, dtype=dtype)
            for mesh, skin in zip(asset.meshes, asset.skins)]


def pose_points(mesh: Mesh, skin: Skin, skinning: np.ndarray, animation: Animation | None = None, *,
                dtype: type = np.float64) -> np.ndarray:
    """Posed points (F, V, 3) of a skinned mesh: its blend shapes, then the skin's own method.

    Blend shapes move the rest points before skinning, as UsdSkel does (their weights come
    from ``animation``'s channels, else their defaults); ``skin.method`` picks linear blend
    skinning (:func:`skin_points`) or dual quaternions
    (:func:`toolkit.ops.skinning.dual_quaternion_skin_points`).

    Parameters
    ----------
    mesh, skin : Mesh, Skin
    skinning : array_like, shape (F, J, 4, 4)
        From :func:`skinning_matrices`, one per frame of ``animation``.
    animation : Animation, optional
    """
    frames = np.shape(skinning)[0]
    if skin.method == DUAL_QUATERNION_SKINNING:
        points = mesh.points
        if mesh.blend_shapes:
            points = morphed_points(mesh, mesh_blend_weights(mesh, animation, frames))
        return dual_quaternion_skin_points(points, skin, skinning).astype(dtype, copy=False)
    posed = skin_points(mesh.points, skin, skinning, dtype=dtype)
    if not mesh.blend_shapes:
        return posed
    return add_skinned_offsets(posed, mesh, skin, skinning, mesh_blend_weights(mesh, animation, frames))


def bake_points(asset: Asset, *, clip: int = 0, frames: slice | None = None,
                dtype: type = np.float32) -> tuple[np.ndarray, list[np.ndarray | None]]:
    """Skinned points of every mesh at a clip's frames: the point cache of consumers that cannot skin.

    Parameters
    ----------
    asset : Asset
    clip : int, default: 0
    frames : slice, optional
        Which of the clip's frames (default all).
    dtype : default: float32

    Returns
    -------
    (times, points)
        Times (F,) in seconds and, per mesh, an array (F, V, 3) (None for unskinned meshes).
    """
    if not asset.animations or asset.skeleton is None:
        raise ValidationError("nothing to bake: the asset has no animation")
    animation = asset.animations[clip]
    chosen = np.arange(animation.frame_count)[frames if frames is not None else slice(None)]
    if chosen.size == 0:
        raise ValidationError(f"the frame range selects none of the clip's {animation.frame_count} frames")
    from dataclasses import replace

    assert animation.scales is not None and animation.blend_shape_weights is not None  # Animation fills them
    sub = replace(animation, times=animation.times[chosen], rotations=animation.rotations[chosen],
                  translations=animation.translations[chosen], scales=animation.scales[chosen],
                  blend_shape_weights=animation.blend_shape_weights[chosen])
    skinning = skinning_matrices(asset.skeleton, forward_kinematics(asset.skeleton, sub))
    return sub.times, [None if skin is None else
                       pose_points(mesh, skin, skinning, sub, dtype=dtype)
                       for mesh, skin in zip(asset.meshes, asset.skins)]
