import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from toolkit.conventions import EULER_ORDERS
from toolkit.errors import UsageError
from toolkit.transforms import (axis_rotation, compose_trs, decompose_trs, euler_to_matrix,
                                euler_to_quat, invert_affine, make_sign_continuous,
                                matrix_to_euler, matrix_to_quat, quat_multiply, quat_slerp,
                                quat_to_matrix, transform_points)

angles3 = arrays(np.float64, (3,), elements=st.floats(-3.1, 3.1))


def test_axis_rotations_are_right_handed():
    quarter = np.pi / 2
    assert np.allclose(axis_rotation("X", quarter) @ [0, 1, 0], [0, 0, 1])
    assert np.allclose(axis_rotation("Y", quarter) @ [0, 0, 1], [1, 0, 0])
    assert np.allclose(axis_rotation("Z", quarter) @ [1, 0, 0], [0, 1, 0])


@pytest.mark.parametrize("order", EULER_ORDERS)
def test_euler_matches_scipy_intrinsic(order, rng):
    angles = rng.uniform(-3, 3, (50, 3))
    scipy_angles = angles[:, ["XYZ".index(a) for a in order]]
    expected = Rotation.from_euler(order, scipy_angles).as_matrix()
    assert np.allclose(euler_to_matrix(angles, order), expected, atol=1e-12)
    assert np.allclose(quat_to_matrix(euler_to_quat(angles, order)), expected, atol=1e-12)


def test_default_order_is_paper_eq3():
    rx, ry, rz = 0.3, -0.7, 1.1
    paper = axis_rotation("Z", rz) @ axis_rotation("Y", ry) @ axis_rotation("X", rx)
    assert np.allclose(euler_to_matrix([rx, ry, rz]), paper)
    assert np.allclose(euler_to_matrix([rx, ry, rz]),
                       Rotation.from_euler("ZYX", [rz, ry, rx]).as_matrix())


@pytest.mark.parametrize("order", EULER_ORDERS)
@given(angles=angles3)
def test_matrix_to_euler_inverts(order, angles):
    m = euler_to_matrix(angles, order)
    assert np.allclose(euler_to_matrix(matrix_to_euler(m, order), order), m, atol=1e-9)


def test_gimbal_lock_still_inverts():
    m = euler_to_matrix([0.4, np.pi / 2, 0.2], "ZYX")
    assert np.allclose(euler_to_matrix(matrix_to_euler(m, "ZYX"), "ZYX"), m, atol=1e-9)


def test_quaternion_roundtrip_and_scipy_order(rng):
    q = Rotation.random(200, random_state=3).as_quat()  # scipy is (x, y, z, w) too
    assert np.allclose(quat_to_matrix(q), Rotation.from_quat(q).as_matrix(), atol=1e-12)
    back = matrix_to_quat(quat_to_matrix(q))
    assert np.all(back[:, 3] >= 0)
    assert np.allclose(np.abs(np.sum(back * q, axis=1)), 1.0, atol=1e-12)


def test_quat_multiply_composes_b_then_a(rng):
    a, b = Rotation.random(2, random_state=5).as_quat()
    assert np.allclose(quat_to_matrix(quat_multiply(a, b)), quat_to_matrix(a) @ quat_to_matrix(b))


def test_sign_continuity_flips_only_signs():
    q = np.array([[0, 0, 0, 1], [0, 0, 0.1, -0.995], [0, 0, 0.2, 0.98]], dtype=float)
    fixed = make_sign_continuous(q)
    assert np.all(np.sum(fixed[1:] * fixed[:-1], axis=1) >= 0)
    assert np.allclose(np.abs(fixed), np.abs(q))


def test_slerp_endpoints_and_midpoint():
    a = euler_to_quat([0, 0, 0])
    b = euler_to_quat([0, 0, np.pi / 2])
    assert np.allclose(quat_slerp(a, b, 0.0), a)
    assert np.allclose(quat_slerp(a, -b, 1.0) * np.sign(quat_slerp(a, -b, 1.0)[3]), b)
    mid = quat_slerp(a, b, 0.5)
    assert np.allclose(quat_to_matrix(mid), euler_to_matrix([0, 0, np.pi / 4]))


def test_trs_roundtrip_and_inverse(rng):
    t = rng.normal(size=(20, 3))
    r = Rotation.random(20, random_state=7).as_quat()
    s = rng.uniform(0.5, 2.0, (20, 3))
    m = compose_trs(t, r, s)
    t2, r2, s2 = decompose_trs(m)
    assert np.allclose(t2, t) and np.allclose(s2, s)
    assert np.allclose(np.abs(np.sum(r2 * r, axis=1)), 1.0)
    assert np.allclose(invert_affine(m) @ m, np.eye(4), atol=1e-12)
    p = rng.normal(size=(20, 3))
    assert np.allclose(transform_points(invert_affine(m), transform_points(m, p)), p)


def test_bad_order_is_a_usage_error():
    with pytest.raises(UsageError, match="unknown Euler order 'ZZY'"):
        euler_to_matrix([0, 0, 0], "ZZY")


def _decompose_by_svd(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """decompose_trs as it was: every matrix through the polar decomposition."""
    from toolkit.transforms import matrix_to_quat

    linear = m[..., :3, :3]
    scale = np.linalg.norm(linear, axis=-2)
    scale[..., 0] = np.where(np.linalg.det(linear) < 0, -scale[..., 0], scale[..., 0])
    rotation = linear / np.where(np.abs(scale) < 1e-12, 1.0, scale)[..., None, :]
    u, _, vt = np.linalg.svd(rotation)
    return m[..., :3, 3], matrix_to_quat(u @ vt), scale


@given(st.integers(0, 2**32 - 1), st.booleans())
def test_decompose_skips_the_svd_only_where_it_changes_nothing(seed, shear):
    rng = np.random.default_rng(seed)
    rotations = Rotation.random(64, random_state=seed).as_matrix()
    scales = rng.uniform(0.01, 100.0, (64, 3)) * rng.choice([-1.0, 1.0], (64, 1))
    m = np.tile(np.eye(4), (64, 1, 1))
    m[:, :3, :3] = rotations * scales[:, None, :]
    m[:, :3, 3] = rng.normal(size=(64, 3))
    if shear:
        m[::3, 0, 1] += rng.uniform(0.01, 0.5, len(m[::3]))   # every third matrix sheared
    t, q, s = decompose_trs(m)
    t0, q0, s0 = _decompose_by_svd(m)
    assert np.array_equal(t, t0) and np.array_equal(s, s0)
    aligned = q0 * np.sign(np.sum(q * q0, axis=-1))[:, None]
    assert np.abs(q - aligned).max() < 1e-11                              # the same rotation
    if shear:
        assert np.array_equal(q[::3], q0[::3])                            # sheared ones: the polar one exactly
