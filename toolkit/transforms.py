"""Rotations and 4x4 transforms, vectorized over any leading shape.

Conventions (see :mod:`toolkit.conventions`): column vectors, matrices
indexed ``[row, column]``, quaternions ``(x, y, z, w)``, Euler angles
``(rx, ry, rz)`` in radians with an order string naming the product left to
right (``"ZYX"``: ``R = Rz @ Ry @ Rx``).

Only numpy is used here, so the model and every IO module can rely on it.
"""
from __future__ import annotations

import numpy as np

from .conventions import EULER_ORDER, EULER_ORDERS
from .errors import UsageError

_AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}


def axis_rotation(axis: str, angle: np.ndarray) -> np.ndarray:
    """Right-handed rotation matrices about one coordinate axis.

    Parameters
    ----------
    axis : {"X", "Y", "Z"}
    angle : array_like, shape (...)
        Angles in radians.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        The paper's eq. 5-7.
    """
    angle = np.asarray(angle, dtype=np.float64)
    c, s = np.cos(angle), np.sin(angle)
    one, zero = np.ones_like(angle), np.zeros_like(angle)
    if axis == "X":
        rows = [[one, zero, zero], [zero, c, -s], [zero, s, c]]
    elif axis == "Y":
        rows = [[c, zero, s], [zero, one, zero], [-s, zero, c]]
    elif axis == "Z":
        rows = [[c, -s, zero], [s, c, zero], [zero, zero, one]]
    else:
        raise UsageError(f"unknown rotation axis {axis!r}; expected 'X', 'Y' or 'Z'")
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def _check_order(order: str) -> str:
    order = order.upper()
    if order not in EULER_ORDERS:
        raise UsageError(f"unknown Euler order {order!r}; expected one of {list(EULER_ORDERS)}")
    return order


def euler_to_matrix(angles: np.ndarray, order: str = EULER_ORDER) -> np.ndarray:
    """Rotation matrices from Euler angles.

    Parameters
    ----------
    angles : array_like, shape (..., 3)
        ``(rx, ry, rz)`` in radians, whatever the order.
    order : str, default: ``"ZYX"``
        Product order, left to right: ``"ZYX"`` gives ``Rz @ Ry @ Rx``
        (X applied first, the paper's eq. 3).

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
    """
    order = _check_order(order)
    angles = np.asarray(angles, dtype=np.float64)
    if angles.shape[-1:] != (3,):
        raise UsageError(f"Euler angles must have shape (..., 3), got {angles.shape}")
    result = None
    for axis in order:
        r = axis_rotation(axis, angles[..., _AXIS_INDEX[axis]])
        result = r if result is None else result @ r
    assert result is not None  # an order has three axes
    return result


def matrix_to_euler(rotation: np.ndarray, order: str = EULER_ORDER) -> np.ndarray:
    """Euler angles ``(rx, ry, rz)`` in radians of rotation matrices.

    Inverse of :func:`euler_to_matrix` for the same ``order``; the middle
    angle is in ``[-pi/2, pi/2]``.

    Parameters
    ----------
    rotation : array_like, shape (..., 3, 3)
    order : str, default: ``"ZYX"``

    Returns
    -------
    numpy.ndarray, shape (..., 3)
    """
    order = _check_order(order)
    m = np.asarray(rotation, dtype=np.float64)
    i, j, k = (_AXIS_INDEX[a] for a in order)
    # R = R_i(a) R_j(b) R_k(c); sign of the permutation (i, j, k).
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    b = np.arcsin(np.clip(sign * m[..., i, k], -1.0, 1.0))
    a = np.arctan2(-sign * m[..., j, k], m[..., k, k])
    c = np.arctan2(-sign * m[..., i, j], m[..., i, i])
    # Gimbal lock: put the whole rotation on the first angle.
    locked = np.abs(np.abs(sign * m[..., i, k]) - 1.0) < 1e-9
    if np.any(locked):
        a_lock = np.arctan2(sign * m[..., k, j], m[..., j, j])
        a = np.where(locked, a_lock, a)
        c = np.where(locked, 0.0, c)
    out = np.empty(m.shape[:-2] + (3,))
    out[..., i] = a
    out[..., j] = b
    out[..., k] = c
    return out


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices of quaternions ``(x, y, z, w)``; normalizes first.

    Parameters
    ----------
    quat : array_like, shape (..., 4)

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
    """
    q = np.asarray(quat, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    rows = [
        [1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)],
        [2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)],
        [2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)],
    ]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def matrix_to_quat(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(x, y, z, w)`` with ``w >= 0`` of rotation matrices.

    Parameters
    ----------
    rotation : array_like, shape (..., 3, 3)
        Orthonormal with determinant +1 (not checked).

    Returns
    -------
    numpy.ndarray, shape (..., 4)
    """
    m = np.asarray(rotation, dtype=np.float64)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    # Four candidate formulas; pick the best-conditioned one per element.
    candidates = np.stack([
        np.stack([1 + m00 - m11 - m22, m[..., 0, 1] + m[..., 1, 0],
                  m[..., 0, 2] + m[..., 2, 0], m[..., 2, 1] - m[..., 1, 2]], -1),
        np.stack([m[..., 0, 1] + m[..., 1, 0], 1 - m00 + m11 - m22,
                  m[..., 1, 2] + m[..., 2, 1], m[..., 0, 2] - m[..., 2, 0]], -1),
        np.stack([m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1],
                  1 - m00 - m11 + m22, m[..., 1, 0] - m[..., 0, 1]], -1),
        np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                  m[..., 1, 0] - m[..., 0, 1], 1 + m00 + m11 + m22], -1),
    ], axis=-2)
    diag = np.stack([m00 - m11 - m22, -m00 + m11 - m22, -m00 - m11 + m22, m00 + m11 + m22], -1)
    best = np.argmax(diag, axis=-1)
    q = np.take_along_axis(candidates, best[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:4] < 0, -q, q)


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of quaternions ``(x, y, z, w)``.

    The rotation of the product applies ``b`` first, then ``a``.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)


def euler_to_quat(angles: np.ndarray, order: str = EULER_ORDER) -> np.ndarray:
    """Quaternions ``(x, y, z, w)`` of Euler angles ``(rx, ry, rz)`` in radians."""
    order = _check_order(order)
    angles = np.asarray(angles, dtype=np.float64)
    result = None
    for axis in order:
        half = angles[..., _AXIS_INDEX[axis]] / 2.0
        q = np.zeros(half.shape + (4,))
        q[..., _AXIS_INDEX[axis]] = np.sin(half)
        q[..., 3] = np.cos(half)
        result = q if result is None else quat_multiply(result, q)
    assert result is not None  # an order has three axes
    return result


def make_sign_continuous(quat: np.ndarray, axis: int = 0) -> np.ndarray:
    """Flip quaternions along ``axis`` so consecutive ones have a non-negative dot product.

    Parameters
    ----------
    quat : array_like, shape (..., 4)
    axis : int, default: 0
        The time axis.

    Returns
    -------
    numpy.ndarray
        Same shape; ``q`` and ``-q`` are the same rotation, so only signs change.
    """
    q = np.moveaxis(np.array(quat, dtype=np.float64), axis, 0)
    if q.shape[0] > 1:
        dots = np.sum(q[1:] * q[:-1], axis=-1)
        flips = np.cumsum(dots < 0, axis=0) % 2
        q[1:] *= np.where(flips[..., None] == 1, -1.0, 1.0)
    return np.moveaxis(q, 0, axis)


def quat_slerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation from ``a`` (t=0) to ``b`` (t=1), shortest arc.

    Parameters
    ----------
    a, b : array_like, shape (..., 4)
    t : array_like, broadcastable to shape (...)
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(dot < 0, -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    near = sin_theta < 1e-8
    safe = np.where(near, 1.0, sin_theta)
    wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(near, t, np.sin(t * theta) / safe)
    q = wa * a + wb * b
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def compose_trs(translation: np.ndarray | None = None, rotation: np.ndarray | None = None,
                scale: np.ndarray | None = None) -> np.ndarray:
    """4x4 matrices ``T @ R @ S`` from translations, quaternions and scales.

    Parameters
    ----------
    translation : array_like, shape (..., 3), optional
    rotation : array_like, shape (..., 4), optional
        Quaternions ``(x, y, z, w)``.
    scale : array_like, shape (..., 3), optional

    Returns
    -------
    numpy.ndarray, shape (..., 4, 4)
    """
    parts = [np.asarray(a) for a in (translation, rotation, scale) if a is not None]
    lead = np.broadcast_shapes(*(p.shape[:-1] for p in parts)) if parts else ()
    m = np.zeros(lead + (4, 4))
    m[..., 3, 3] = 1.0
    rot = np.broadcast_to(np.eye(3), lead + (3, 3)) if rotation is None else quat_to_matrix(rotation)
    if scale is not None:
        rot = rot * np.asarray(scale, dtype=np.float64)[..., None, :]
    m[..., :3, :3] = rot
    if translation is not None:
        m[..., :3, 3] = translation
    return m


#: Largest deviation of ``R^T R`` from the identity that :func:`decompose_trs` takes as a rotation as it is
#: (its quaternion then differs from the polar decomposition's by about this much).
ORTHONORMAL_TOLERANCE = 1e-12


def decompose_trs(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Translations, quaternions ``(x, y, z, w)`` and scales of ``T @ R @ S`` matrices.

    Shear is discarded; a negative determinant puts the reflection on the X scale.

    Parameters
    ----------
    matrix : array_like, shape (..., 4, 4)

    Returns
    -------
    translation (..., 3), rotation (..., 4), scale (..., 3)
    """
    m = np.asarray(matrix, dtype=np.float64)
    translation = m[..., :3, 3].copy()
    linear = m[..., :3, :3]
    scale = np.linalg.norm(linear, axis=-2)
    det = np.linalg.det(linear)
    scale[..., 0] = np.where(det < 0, -scale[..., 0], scale[..., 0])
    safe = np.where(np.abs(scale) < 1e-12, 1.0, scale)
    rotation = linear / safe[..., None, :]
    # Re-orthonormalize (removes shear and rounding) through the polar decomposition, where it is
    # not orthonormal already: most matrices come from rotations and scales, and a batch of
    # 3x3 SVDs was most of the time of reading 250 frames x 56 joints of USD animation.
    gram = np.einsum("...ki,...kj->...ij", rotation, rotation)
    skewed = ~(np.abs(gram - np.eye(3)).max(axis=(-2, -1)) <= ORTHONORMAL_TOLERANCE)
    if skewed.any():
        u, _, vt = np.linalg.svd(rotation[skewed])
        rotation = rotation.copy()
        rotation[skewed] = u @ vt
    return translation, matrix_to_quat(rotation), scale


def invert_affine(matrix: np.ndarray) -> np.ndarray:
    """Inverse of 4x4 affine matrices (general inverse of the 3x3 part)."""
    m = np.asarray(matrix, dtype=np.float64)
    inv = np.zeros_like(m)
    linear_inv = np.linalg.inv(m[..., :3, :3])
    inv[..., :3, :3] = linear_inv
    inv[..., :3, 3] = -np.einsum("...ij,...j->...i", linear_inv, m[..., :3, 3])
    inv[..., 3, 3] = 1.0
    return inv


def transform_points(matrix: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply 4x4 matrices to points: ``(M @ [p, 1])[:3]``.

    Parameters
    ----------
    matrix : array_like, shape (..., 4, 4)
    points : array_like, shape (..., 3)
    """
    m = np.asarray(matrix, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    return np.einsum("...ij,...j->...i", m[..., :3, :3], p) + m[..., :3, 3]


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation matrix taking unit direction ``a`` onto ``b``."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    v = np.cross(a, b)
    c = float(np.dot(a, b))
    if c < -1 + 1e-9:  # opposite: turn half a turn about any perpendicular axis
        axis = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(axis) < 1e-6:
            axis = np.cross(a, [0.0, 1.0, 0.0])
        axis /= np.linalg.norm(axis)
        return 2 * np.outer(axis, axis) - np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)
