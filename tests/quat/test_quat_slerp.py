"""slerp: shortest arc, constant rate, exact endpoints, broadcasting, coincident inputs."""

from __future__ import annotations

import numpy as np
import pytest

from gimbalkit import quat


@pytest.fixture
def pair():
    return quat.from_euler("ZYX", [0.3, -0.2, 0.1]), quat.from_euler("ZYX", [2.0, 0.5, -1.0])


def test_exact_endpoints(pair):
    a, b = pair
    np.testing.assert_array_equal(quat.slerp(a, b, 0.0), a)
    np.testing.assert_array_equal(quat.slerp(a, b, 1.0), b)


def test_shortest_arc_ignores_the_sign_of_q1(pair):
    a, b = pair
    t = np.linspace(0, 1, 9)
    np.testing.assert_allclose(quat.slerp(a, -b, t), quat.slerp(a, b, t), atol=1e-15)
    # The end of the path is −b when −b is nearer: the same rotation.
    far = -b if a @ b > 0 else b
    np.testing.assert_array_equal(quat.slerp(a, far, 1.0), -far)
    total = quat.angle_between(a, b)
    assert total < np.pi
    assert quat.angle_between(a, quat.slerp(a, far, 0.5)) == pytest.approx(total / 2, abs=1e-14)


def test_constant_angular_velocity(pair):
    a, b = pair
    t = np.linspace(0, 1, 101)
    path = quat.slerp(a, b, t)
    total = quat.angle_between(a, b)
    np.testing.assert_allclose(quat.angle_between(a, path), t * total, atol=1e-14)
    # ... about one fixed axis: every step is the same rotation.
    steps = quat.multiply(quat.conjugate(path[:-1]), path[1:])
    np.testing.assert_allclose(steps, np.broadcast_to(steps[0], steps.shape), atol=1e-14)
    np.testing.assert_allclose(quat.norm(path), 1.0, rtol=1e-15)


def test_t_broadcasts_with_leading_axes(pair):
    a, b = pair
    assert quat.slerp(a, b, 0.5).shape == (4,)
    assert quat.slerp(a, b, np.zeros(7)).shape == (7, 4)
    qa = np.stack([a, b, a])
    qb = np.stack([b, a, b])
    assert quat.slerp(qa, qb, 0.25).shape == (3, 4)
    assert quat.slerp(qa, qb, np.linspace(0, 1, 3)).shape == (3, 4)
    grid = quat.slerp(qa[:, None], qb[:, None], np.linspace(0, 1, 5))
    assert grid.shape == (3, 5, 4)
    np.testing.assert_allclose(grid[1, 2], quat.slerp(b, a, 0.5), atol=1e-15)


@pytest.mark.parametrize("gap", [0.0, 1e-15, 1e-12, 1e-9, 1e-7, 1e-6, 2e-6, 1e-3])
def test_nearly_coincident_inputs_give_no_nan(pair, gap):
    a, _ = pair
    b = quat.multiply(a, quat.from_rotvec([gap, 0.0, 0.0]))
    t = np.linspace(0, 1, 11)
    path = quat.slerp(a, b, t)
    assert np.isfinite(path).all()
    np.testing.assert_allclose(quat.norm(path), 1.0, rtol=1e-15)
    np.testing.assert_allclose(quat.angle_between(a, path), t * quat.angle_between(a, b), atol=1e-15)


def test_opposite_and_half_turn_inputs():
    a = quat.identity()
    b = quat.from_axis_angle([0, 0, 1], np.pi)  # as far apart as rotations get
    mid = quat.slerp(a, b, 0.5)
    assert quat.angle_between(a, mid) == pytest.approx(np.pi / 2, abs=1e-15)
    assert np.isfinite(quat.slerp(a, -a, 0.3)).all()  # −a is a itself


def test_non_unit_inputs_are_normalised(pair):
    a, b = pair
    np.testing.assert_allclose(quat.slerp(3 * a, 0.5 * b, 0.3), quat.slerp(a, b, 0.3), atol=1e-15)


def test_bad_input_names_the_argument(pair):
    a, b = pair
    with pytest.raises(ValueError, match="q0 must be non-zero"):
        quat.slerp(np.zeros(4), b, 0.5)
    with pytest.raises(ValueError, match="q1 must have shape"):
        quat.slerp(a, b[:3], 0.5)
    with pytest.raises(ValueError, match="t must be finite"):
        quat.slerp(a, b, np.nan)


def test_exact_endpoints_in_batches():
    # Rows whose norm is exactly 1 in floating point come back bit for bit.
    a = np.array([[0.6, 0.8, 0.0, 0.0], [0.5, 0.5, 0.5, 0.5], [0.0, 0.0, 0.28, 0.96]])
    b = np.array([[0.0, 0.0, 0.6, -0.8], [-0.5, 0.5, -0.5, 0.5], [0.8, 0.0, 0.6, 0.0]])
    np.testing.assert_array_equal(quat.slerp(a, b, 0.0), a)
    end = quat.slerp(a, b, 1.0)
    sign = np.where(np.einsum("ij,ij->i", a, b) < 0, -1.0, 1.0)[:, None]
    np.testing.assert_array_equal(end, sign * b)
    np.testing.assert_array_equal(quat.slerp(a, b, np.array([[0.0], [1.0]]))[1], end)
