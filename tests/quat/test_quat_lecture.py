"""The lecture notes' worked examples on quaternions, one named test each."""

from __future__ import annotations

import numpy as np
import pytest

from gimbalkit import quat

I, J, K = (0, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1)  # noqa: E741 (the quaternion units i, j, k)


def _rx(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_product_formula_scalar_vector_form():
    # (s1, v1)(s2, v2) = (s1 s2 − v1·v2, s1 v2 + s2 v1 + v1 × v2), on the notes' style of
    # small integer example so every entry can be checked by hand.
    s1, v1 = 1.0, np.array([2.0, 3.0, 4.0])
    s2, v2 = 5.0, np.array([6.0, 7.0, 8.0])
    expected = np.concatenate(([s1 * s2 - v1 @ v2], s1 * v2 + s2 * v1 + np.cross(v1, v2)))
    got = quat.multiply(np.r_[s1, v1], np.r_[s2, v2])
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(got, [-60.0, 12.0, 30.0, 24.0])


def test_unit_products_i_j_k():
    # i² = j² = k² = ijk = −1 and ij = k, jk = i, ki = j (Hamilton).
    for u in (I, J, K):
        np.testing.assert_array_equal(quat.multiply(u, u), [-1, 0, 0, 0])
    np.testing.assert_array_equal(quat.multiply(quat.multiply(I, J), K), [-1, 0, 0, 0])
    np.testing.assert_array_equal(quat.multiply(I, J), K)
    np.testing.assert_array_equal(quat.multiply(J, K), I)
    np.testing.assert_array_equal(quat.multiply(K, I), J)


def test_product_is_not_commutative():
    np.testing.assert_array_equal(quat.multiply(I, J), [0, 0, 0, 1])
    np.testing.assert_array_equal(quat.multiply(J, I), [0, 0, 0, -1])
    p, q = [1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]
    pq, qp = quat.multiply(p, q), quat.multiply(q, p)
    # Scalar parts agree, vector parts differ by 2 v1 × v2.
    assert pq[0] == qp[0]
    np.testing.assert_array_equal(pq[1:] - qp[1:], 2 * np.cross(p[1:], q[1:]))
    assert not np.allclose(pq, qp)


def test_identity_is_one_zero_zero_zero():
    np.testing.assert_array_equal(quat.identity(), [1.0, 0.0, 0.0, 0.0])
    q = np.array([0.5, -1.5, 2.0, 3.0])
    np.testing.assert_array_equal(quat.multiply(quat.identity(), q), q)
    np.testing.assert_array_equal(quat.multiply(q, quat.identity()), q)
    assert quat.identity((2, 3)).shape == (2, 3, 4)


def test_inverse_is_conjugate_over_norm_squared():
    q = np.array([1.0, 2.0, 3.0, 4.0])  # |q|² = 30
    np.testing.assert_allclose(quat.inverse(q), np.array([1.0, -2.0, -3.0, -4.0]) / 30.0, rtol=1e-15)
    np.testing.assert_allclose(quat.multiply(q, quat.inverse(q)), quat.identity(), atol=1e-15)
    np.testing.assert_allclose(quat.multiply(quat.inverse(q), q), quat.identity(), atol=1e-15)


def test_conjugate_product_gives_norm_squared():
    # q q̄ = q̄ q = (|q|², 0), and the conjugate of a product reverses it.
    q = np.array([1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(quat.conjugate(q), [1.0, -2.0, -3.0, -4.0])
    np.testing.assert_array_equal(quat.multiply(q, quat.conjugate(q)), [30.0, 0, 0, 0])
    np.testing.assert_array_equal(quat.multiply(quat.conjugate(q), q), [30.0, 0, 0, 0])
    p = np.array([-2.0, 0.5, 1.0, 3.0])
    np.testing.assert_array_equal(
        quat.conjugate(quat.multiply(p, q)),
        quat.multiply(quat.conjugate(q), quat.conjugate(p)),
    )
    assert quat.norm(q) == pytest.approx(np.sqrt(30.0), rel=1e-15)


def test_axis_angle_is_cos_half_sin_half_axis():
    n = np.array([1.0, 2.0, 2.0]) / 3.0
    theta = 2.0 * np.pi / 3.0
    q = quat.from_axis_angle(n, theta)
    np.testing.assert_allclose(q, np.r_[np.cos(theta / 2), np.sin(theta / 2) * n], rtol=1e-15)
    # The angle is 2·acos(s) — the worked example in the notes drops the factor 2.
    axis, angle = quat.to_axis_angle(q)
    assert angle == pytest.approx(2.0 * np.arccos(q[0]), abs=1e-15)
    assert angle == pytest.approx(theta, abs=1e-15)
    np.testing.assert_allclose(axis, n, atol=1e-15)


def test_axis_angle_of_identity_has_a_sensible_axis():
    axis, angle = quat.to_axis_angle(quat.identity())
    np.testing.assert_array_equal(axis, [1.0, 0.0, 0.0])
    assert angle == 0.0


def test_rotation_matrix_of_unit_quaternion():
    q = quat.normalize([0.8, 0.1, -0.4, 0.3])
    w, x, y, z = q
    expected = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    m = quat.to_matrix(q)
    np.testing.assert_allclose(m, expected, atol=1e-15)
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(m) == pytest.approx(1.0, abs=1e-14)
    # And it is the matrix of v ↦ q v q̄.
    v = np.array([0.3, -1.2, 2.5])
    qv = quat.multiply(quat.multiply(q, np.r_[0.0, v]), quat.conjugate(q))
    np.testing.assert_allclose(m @ v, qv[1:], atol=1e-15)
    np.testing.assert_allclose(quat.rotate(q, v), qv[1:], atol=1e-15)


def test_quarter_turn_about_z_takes_x_to_y():
    q = quat.from_axis_angle([0, 0, 1], np.pi / 2)
    np.testing.assert_allclose(quat.rotate(q, [1, 0, 0]), [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(quat.to_matrix(q), _rz(np.pi / 2), atol=1e-15)


@pytest.mark.parametrize("tx, tz", [(0.3, 1.1), (-1.0, 2.5), (0.0, 0.0), (2.0, -0.7)])
def test_gimbal_lock_matrix_depends_only_on_difference(tx, tz):
    # M = Rz(θz) Ry(90°) Rx(θx): adding the same c to θx and θz changes nothing.
    m = _rz(tz) @ _ry(np.pi / 2) @ _rx(tx)
    d = tz - tx
    expected = np.array([[0.0, -np.sin(d), np.cos(d)], [0.0, np.cos(d), np.sin(d)], [-1.0, 0.0, 0.0]])
    np.testing.assert_allclose(m, expected, atol=1e-15)
    for c in (0.4, -1.3):
        np.testing.assert_allclose(_rz(tz + c) @ _ry(np.pi / 2) @ _rx(tx + c), m, atol=1e-15)
    # The quaternion route gives the same matrix.
    qx = quat.from_axis_angle([1, 0, 0], tx)
    qy = quat.from_axis_angle([0, 1, 0], np.pi / 2)
    qz = quat.from_axis_angle([0, 0, 1], tz)
    q = quat.multiply(quat.multiply(qz, qy), qx)
    np.testing.assert_allclose(quat.to_matrix(q), m, atol=1e-15)


@pytest.mark.parametrize("tx, tz", [(0.3, 1.1), (-1.0, 2.5), (0.0, 0.0), (2.0, -0.7)])
def test_gimbal_lock_quaternion_closed_form(tx, tz):
    # q = qz qy qx = (1/√2)(cos(d/2), −sin(d/2), cos(d/2), sin(d/2)), d = θz − θx.
    qx = quat.from_axis_angle([1, 0, 0], tx)
    qy = quat.from_axis_angle([0, 1, 0], np.pi / 2)
    qz = quat.from_axis_angle([0, 0, 1], tz)
    q = quat.multiply(quat.multiply(qz, qy), qx)
    h = 0.5 * (tz - tx)
    expected = np.array([np.cos(h), -np.sin(h), np.cos(h), np.sin(h)]) / np.sqrt(2.0)
    np.testing.assert_allclose(q, expected, atol=1e-15)
    # Same thing spelled as Euler angles: intrinsic ZYX (θz, 90°, θx) = extrinsic xyz.
    np.testing.assert_allclose(quat.from_euler("ZYX", [tz, np.pi / 2, tx]), expected, atol=1e-15)
    np.testing.assert_allclose(quat.from_euler("xyz", [tx, np.pi / 2, tz]), expected, atol=1e-15)


def test_gimbal_lock_to_euler_reports_and_keeps_the_rotation():
    q = quat.from_euler("ZYX", [1.1, np.pi / 2, 0.3])
    with pytest.warns(quat.GimbalLockWarning, match="third angle"):
        angles = quat.to_euler(q, "ZYX")
    # Only θz − θx is defined: it all goes into the first angle, the third is 0.
    np.testing.assert_allclose(angles, [1.1 - 0.3, np.pi / 2, 0.0], atol=1e-15)
    assert quat.angle_between(quat.from_euler("ZYX", angles), q) < 1e-15
