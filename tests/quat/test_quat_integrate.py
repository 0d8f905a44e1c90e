"""integrate: the exact exponential-map step, and unit norm over a million steps."""

from __future__ import annotations

import numpy as np
import pytest

from gimbalkit import quat


def test_one_step_is_right_multiplication_by_exp():
    q = quat.from_euler("ZYX", [0.3, 0.2, -0.1])
    omega = np.array([0.5, -1.0, 2.0])
    dt = 0.01
    step = quat.exp(np.r_[0.0, 0.5 * dt * omega])
    np.testing.assert_allclose(quat.integrate(q, omega, dt), quat.multiply(q, step), atol=1e-16)


def test_constant_body_rate_matches_closed_form():
    # A constant body rate ω for time T is the rotation exp(ω T / 2) applied on the right,
    # whatever the step: the exponential map has no discretisation error.
    q0 = quat.from_euler("ZYX", [1.0, -0.5, 0.25])
    omega = np.array([0.3, -0.7, 1.1])
    q = q0
    for _ in range(1000):
        q = quat.integrate(q, omega, 0.002)
    expected = quat.multiply(q0, quat.from_rotvec(omega * 2.0))
    assert quat.angle_between(q, expected) < 1e-12


def test_body_rate_is_in_the_sensor_frame():
    # Yawed 90° (sensor x points North), a roll rate about sensor x turns sensor y
    # about world North.
    q = quat.from_axis_angle([0, 0, 1], np.pi / 2)
    q = quat.integrate(q, [np.pi / 2, 0.0, 0.0], 1.0)
    np.testing.assert_allclose(quat.rotate(q, [0, 1, 0]), [0, 0, 1], atol=1e-15)


def test_zero_rate_and_broadcasting():
    q = quat.from_euler("ZYX", np.random.default_rng(2).uniform(-1, 1, (6, 3)))
    np.testing.assert_allclose(quat.integrate(q, [0.0, 0.0, 0.0], 0.01), q, atol=1e-16)
    assert quat.integrate(q, np.ones((6, 3)), np.full(6, 0.01)).shape == (6, 4)
    assert quat.integrate(quat.identity(), np.ones((5, 3)), 0.01).shape == (5, 4)


def test_scalar_path_keeps_unit_norm_over_a_million_steps():
    q = (1.0, 0.0, 0.0, 0.0)
    rng = np.random.default_rng(3)
    rates = rng.normal(scale=2.0, size=(1000, 3)).tolist()
    dt = 1e-3
    worst = 0.0
    for k in range(1_000_000):
        wx, wy, wz = rates[k % 1000]
        q = quat.integrate_s(q, wx, wy, wz, dt)
        if k % 1000 == 999:
            worst = max(worst, abs(quat.norm_s(q) - 1.0))
    assert worst < 1e-15


def test_scalar_path_matches_closed_form_over_a_million_steps():
    omega = (0.2, -0.4, 0.9)
    q = (1.0, 0.0, 0.0, 0.0)
    for _ in range(1_000_000):
        q = quat.integrate_s(q, *omega, 1e-4)
    # ω · 100 s: the exact answer is exp(ω T / 2).
    expected = quat.from_rotvec(np.array(omega) * 100.0)
    assert quat.angle_between(np.array(q), expected) < 1e-9


@pytest.mark.slow
def test_array_path_keeps_unit_norm_over_a_million_steps():
    rng = np.random.default_rng(4)
    q = quat.identity(4)
    omega = rng.normal(scale=2.0, size=(4, 3))
    for _ in range(1_000_000):
        q = quat.integrate(q, omega, 1e-3)
    np.testing.assert_allclose(quat.norm(q), 1.0, atol=1e-15)


def test_bad_input_names_the_argument():
    with pytest.raises(ValueError, match="omega must have shape"):
        quat.integrate(quat.identity(), [1.0, 2.0], 0.1)
    with pytest.raises(ValueError, match="dt must be finite"):
        quat.integrate(quat.identity(), [1.0, 2.0, 3.0], np.inf)
    with pytest.raises(ValueError, match="q must be finite"):
        quat.integrate([np.nan, 0, 0, 0], [1.0, 2.0, 3.0], 0.1)
