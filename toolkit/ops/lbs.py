"""Linear blend skinning, the paper's eq. 1: ``V = sum_i w_i M_{i,k} M_{i,0}^-1 V0``."""
from __future__ import annotations

import numpy as np
from scipy import sparse

from ..errors import ValidationError
from ..model import Animation, Asset, Mesh, Skeleton, Skin
from ..transforms import invert_affine
from .fk import forward_kinematics

#: Upper bound on the temporary blended-matrix block, bytes.
_CHUNK_BYTES = 128 * 1024 * 1024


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


def weight_matrix(skin: Skin, joint_count: int) -> sparse.csr_matrix:
    """The skin's weights as a sparse (V, J) matrix; a joint repeated on a vertex adds up."""
    rows = np.repeat(np.arange(skin.vertex_count), skin.influences)
    w = sparse.csr_matrix((skin.weights.reshape(-1), (rows, skin.joint_indices.reshape(-1))),
                          shape=(skin.vertex_count, joint_count))
    w.sum_duplicates()
    return w


def skin_points(points: np.ndarray, skin: Skin, skinning: np.ndarray) -> np.ndarray:
    """Skin rest points with per-joint skinning matrices.

    Each point is first taken to bind space by ``skin.geom_bind``, then moved
    by the weighted sum of its joints' skinning matrices (eq. 1). Weights are
    used as given: rows that do not sum to 1 shrink or grow the mesh, as the
    paper warns; validate or normalize first.

    Parameters
    ----------
    points : array_like, shape (V, 3)
        Rest points in the mesh's own space, meters.
    skin : Skin
    skinning : array_like, shape (J, 4, 4) or (F, J, 4, 4)
        From :func:`skinning_matrices`.

    Returns
    -------
    numpy.ndarray, shape (V, 3) or (F, V, 3)
    """
    points = np.asarray(points, dtype=np.float64)
    skinning = np.asarray(skinning, dtype=np.float64)
    single = skinning.ndim == 3
    if single:
        skinning = skinning[None]
    frames, joints = skinning.shape[:2]
    if points.shape != (skin.vertex_count, 3):
        raise ValidationError(f"points must have shape ({skin.vertex_count}, 3), got {points.shape}")
    if skin.joint_indices.size and skin.joint_indices.max() >= joints:
        raise ValidationError(f"skin uses joint {int(skin.joint_indices.max())} but only {joints} "
                              f"skinning matrices were given")
    bound = points @ skin.geom_bind[:3, :3].T + skin.geom_bind[:3, 3]
    homogeneous = np.hstack([bound, np.ones((bound.shape[0], 1))])
    w = weight_matrix(skin, joints)
    # Blend the 3x4 upper rows of the matrices per vertex: (V, J) @ (J, 12 * chunk).
    rows = np.ascontiguousarray(np.moveaxis(skinning[:, :, :3, :], 0, 1)).reshape(joints, -1)
    chunk = max(1, _CHUNK_BYTES // max(1, skin.vertex_count * 12 * 8))
    out = np.empty((frames, skin.vertex_count, 3))
    for start in range(0, frames, chunk):
        stop = min(frames, start + chunk)
        blended = (w @ rows[:, start * 12:stop * 12]).reshape(skin.vertex_count, stop - start, 3, 4)
        out[start:stop] = np.einsum("vfij,vj->fvi", blended, homogeneous)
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
    world = forward_kinematics(skeleton, animation)
    return skin_points(mesh.points, skin, skinning_matrices(skeleton, world))


def skin_asset(asset: Asset, clip: int | None = 0) -> list[np.ndarray | None]:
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
    """
    if asset.skeleton is None:
        return [None for _ in asset.meshes]
    animation = asset.animations[clip] if clip is not None and asset.animations else None
    skinning = skinning_matrices(asset.skeleton, forward_kinematics(asset.skeleton, animation))
    return [None if skin is None else skin_points(mesh.points, skin, skinning)
            for mesh, skin in zip(asset.meshes, asset.skins)]
