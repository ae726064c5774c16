"""Dual-quaternion skinning, beside linear blend skinning (:mod:`toolkit.ops.lbs`, which dispatches on ``Skin.method``).

Dual-quaternion skinning follows UsdSkel's ``dualQuaternion`` method: each skinning
matrix ``M = T R S`` is split (polar decomposition) into a rigid part ``T R``, a dual
quaternion, and a scale/shear ``S``. Per point, the scales are blended linearly
(only when some joint has one), the dual quaternions are blended with their signs
aligned to the most-weighted influence's, normalized, and applied:
``p' = R_b (S_b G p) + t_b`` with ``G`` the skin's geomBindTransform.
"""
from __future__ import annotations

import numpy as np

from ..errors import ValidationError
from ..model import Skin
from ..transforms import matrix_to_quat, quat_multiply


def checked_joint_indices(skin: Skin, joints: int) -> np.ndarray:
    """The skin's joint indices (V, K) as int64, checked against the ``joints`` skinning matrices given."""
    idx = skin.joint_indices.astype(np.int64)
    if idx.size and (idx.min() < 0 or idx.max() >= joints):
        raise ValidationError(f"skin uses joint {int(idx.max())} but only {joints} skinning matrices were given")
    return idx


def _rigid_and_scale(skinning: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rotations (..., 4), translations (..., 3) and scale/shear matrices (..., 3, 3) of skinning matrices."""
    linear = skinning[..., :3, :3]
    u, _, vt = np.linalg.svd(linear)
    rotation = u @ vt
    flip = np.linalg.det(rotation) < 0
    if np.any(flip):  # a mirroring matrix: keep a proper rotation, the reflection goes into the scale
        u[flip, :, -1] *= -1
        rotation = u @ vt
    scale = np.swapaxes(rotation, -1, -2) @ linear
    return matrix_to_quat(rotation), skinning[..., :3, 3], scale


def dual_quaternion_skin_points(points: np.ndarray, skin: Skin, skinning: np.ndarray, *,
                                chunk_vertices: int = 1024) -> np.ndarray:
    """Skin points by dual-quaternion blending, as UsdSkel's ``dualQuaternion`` method does.

    Parameters
    ----------
    points : array_like, shape (V, 3) or (F, V, 3)
        Rest points in the mesh's own space, meters (per frame when blend shapes moved them).
    skin : Skin
    skinning : array_like, shape (J, 4, 4) or (F, J, 4, 4)
        From :func:`toolkit.ops.lbs.skinning_matrices`.

    Returns
    -------
    numpy.ndarray, shape (V, 3) or (F, V, 3)
    """
    skinning = np.asarray(skinning, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    single = skinning.ndim == 3
    if single:
        skinning = skinning[None]
    frames, joints = skinning.shape[:2]
    vertices = skin.vertex_count
    per_frame = points.ndim == 3
    if points.shape[-2:] != (vertices, 3) or (per_frame and points.shape[0] != frames):
        raise ValidationError(f"points must have shape ({vertices}, 3) or ({frames}, {vertices}, 3), "
                              f"got {points.shape}")
    idx = checked_joint_indices(skin, joints)
    g = skin.geom_bind
    bound = points @ g[:3, :3].T + g[:3, 3]
    real, translation, scale = _rigid_and_scale(skinning)                    # (F, J, 4), (F, J, 3), (F, J, 3, 3)
    # The dual part d = 0.5 (t, 0) * q, so that t = 2 (d q*) and p' = q p q* + t.
    dual = 0.5 * quat_multiply(np.concatenate([translation, np.zeros(translation.shape[:-1] + (1,))], -1), real)
    has_scale = not np.allclose(scale, np.eye(3), atol=1e-6)
    weights = skin.weights
    pivot = idx[np.arange(vertices), np.argmax(weights, axis=1)]             # the first largest influence
    out = np.empty((frames, vertices, 3))
    for start in range(0, vertices, chunk_vertices):
        stop = min(vertices, start + chunk_vertices)
        ix, w = idx[start:stop], weights[start:stop]                          # (n, K)
        q = real[:, ix]                                                       # (F, n, K, 4)
        sign = np.where(np.einsum("fnkc,fnc->fnk", q, real[:, pivot[start:stop]]) < 0, -1.0, 1.0)
        sw = sign * w[None]
        q_sum = np.einsum("fnk,fnkc->fnc", sw, q)
        d_sum = np.einsum("fnk,fnkc->fnc", sw, dual[:, ix])
        norm = np.linalg.norm(q_sum, axis=-1, keepdims=True)
        norm = np.where(norm > 0, norm, 1.0)
        q_sum, d_sum = q_sum / norm, d_sum / norm
        p = bound[:, start:stop] if per_frame else np.broadcast_to(bound[start:stop], (frames, stop - start, 3))
        if has_scale:
            blended = np.einsum("nk,fnkij->fnij", w, scale[:, ix])
            p = np.einsum("fnij,fnj->fni", blended, p)
        conj = q_sum * np.array([-1.0, -1.0, -1.0, 1.0])
        rotated = quat_multiply(quat_multiply(q_sum, np.concatenate([p, np.zeros(p.shape[:-1] + (1,))], -1)),
                                conj)[..., :3]
        moved = 2.0 * quat_multiply(d_sum, conj)[..., :3]
        out[:, start:stop] = rotated + moved
    return out[0] if single else out

