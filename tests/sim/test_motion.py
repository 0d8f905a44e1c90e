"""gimbalsim.motion: the ground truth must be self-consistent at any sample rate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gimbalkit import quat
from gimbalsim.motion import (
    EarthField,
    MagneticDisturbance,
    Rest,
    Turn,
    apply_magnetic_disturbances,
    integrate_rate,
    random_motion,
    scripted_motion,
)


def test_earth_field_vector_in_enu():
    f = EarthField(strength=50.0, dip=math.radians(60), declination=0.0).vector()
    np.testing.assert_allclose(f, [0.0, 25.0, -50 * math.sin(math.radians(60))], atol=1e-12)
    f = EarthField(strength=40.0, dip=0.0, declination=math.radians(90)).vector()
    np.testing.assert_allclose(f, [40.0, 0.0, 0.0], atol=1e-12)


def test_integrate_rate_constant_rate_is_exact():
    w = np.array([0.3, -0.2, 0.5])
    t = np.linspace(0, 2.0, 11)
    q = integrate_rate(lambda tt: np.tile(w, (len(tt), 1)), t, [1, 0, 0, 0])
    expect = quat.from_rotvec(w[None, :] * t[:, None])
    np.testing.assert_allclose(np.abs(np.sum(q * expect, axis=1)), 1.0, atol=1e-12)


@pytest.mark.parametrize("rate", [50.0, 200.0, 1000.0])
def test_random_motion_is_the_same_path_at_every_rate(rate):
    ref = random_motion(12.0, 1000.0, seed=4)
    tr = random_motion(12.0, rate, seed=4)
    step = int(1000 / rate)
    err = quat.angle_between(tr.quat, ref.quat[::step])
    assert np.max(err) < 1e-6
    np.testing.assert_allclose(tr.gyr, ref.gyr[::step], atol=1e-12)


def test_random_motion_gyro_integrates_to_the_orientation():
    # Integrating the sampled rate with a simple midpoint rule reproduces quat closely.
    tr = random_motion(10.0, 1000.0, seed=2, rms_rate=1.0)
    q = tr.quat[0]
    for k in range(1, len(tr)):
        q = quat.integrate(q, 0.5 * (tr.gyr[k - 1] + tr.gyr[k]), 1e-3)
    assert math.degrees(quat.angle_between(q, tr.quat[-1])) < 0.05


def test_rests_and_specific_force():
    tr = random_motion(
        20.0, 100.0, seed=1, first_rest=2.0, rest_every=6.0, rest_duration=2.0, translation=0.3
    )
    assert tr.at_rest[tr.t < 1.99].all()  # the first rest
    assert tr.at_rest[(tr.t > 8.01) & (tr.t < 9.99)].all()  # rest after 6 s of motion
    assert not tr.at_rest[(tr.t > 3.0) & (tr.t < 7.5)].any()
    # at rest the accelerometer reads gravity (up) in the sensor frame, norm g
    rest = tr.at_rest
    up = quat.rotate(tr.quat[rest], tr.acc[rest])
    np.testing.assert_allclose(up, np.tile([0, 0, 9.81], (rest.sum(), 1)), atol=1e-9)
    # the field keeps its norm and dip in the world frame
    field = quat.rotate(tr.quat, tr.mag)
    np.testing.assert_allclose(field, np.tile(EarthField().vector(), (len(tr), 1)), atol=1e-9)
    # translation adds linear acceleration while moving
    lin = quat.rotate(tr.quat, tr.acc) - [0, 0, 9.81]
    assert np.max(np.linalg.norm(lin, axis=1)) > 0.1


def test_translation_acceleration_is_the_second_derivative_of_position():
    tr = random_motion(8.0, 1000.0, seed=6, translation=0.5, first_rest=1.0, rest_duration=0.0)
    lin = quat.rotate(tr.quat, tr.acc) - [0, 0, 9.81]
    dd = (tr.pos[2:] - 2 * tr.pos[1:-1] + tr.pos[:-2]) / 1e-6
    # The central difference itself errs by h²/12·p⁗, largest where the envelope ramps.
    err = np.abs(lin[1:-1] - dd)
    assert np.max(err) < 0.05
    assert np.median(err) < 1e-4


def test_scripted_turns_reach_their_angles():
    tr = scripted_motion(
        [
            Rest(1.0),
            Turn((0, 0, 1), math.pi / 2, 2.0),
            Turn((1, 0, 0), math.pi / 2, 1.0, frame="world"),
            Rest(1.0),
        ],
        rate=200.0,
    )
    assert len(tr) == 1000
    # after yaw 90° (x north), a world-east quarter turn tilts north up: sensor x is up
    np.testing.assert_allclose(tr.acc[-1], [9.81, 0, 0], atol=1e-6)
    expect = quat.multiply(
        quat.from_axis_angle([1.0, 0, 0], math.pi / 2), quat.from_axis_angle([0.0, 0, 1], math.pi / 2)
    )
    assert quat.angle_between(tr.quat[-1], expect) < 1e-6
    # peak rate of a raised-cosine turn is 2·angle/duration
    assert np.max(np.abs(tr.gyr[:, 2])) == pytest.approx(math.pi / 2, rel=1e-3)
    assert tr.at_rest[:200].all() and tr.at_rest[-150:].all()


def test_scripted_motion_rejects_bad_segments():
    with pytest.raises(ValueError, match="empty"):
        scripted_motion([], 100.0)
    with pytest.raises(ValueError, match="axis"):
        scripted_motion([Turn((0, 0, 0), 1.0, 1.0)], 100.0)
    with pytest.raises(ValueError, match="frame"):
        scripted_motion([Turn((0, 0, 1), 1.0, 1.0, frame="body")], 100.0)
    with pytest.raises(ValueError, match="rate"):
        random_motion(1.0, 0.0)


def test_magnetic_disturbances_world_and_sensor_frames():
    tr = random_motion(10.0, 100.0, seed=3)
    d = apply_magnetic_disturbances(
        tr,
        [
            MagneticDisturbance(2.0, 4.0, (30.0, 0.0, 0.0), frame="world", ramp=0.2),
            MagneticDisturbance(6.0, 8.0, (0.0, 0.0, 40.0), frame="sensor", ramp=0.2),
        ],
    )
    mid_w = np.abs(tr.t - 3.0) < 0.5
    mid_s = np.abs(tr.t - 7.0) < 0.5
    np.testing.assert_allclose(
        quat.rotate(d.quat[mid_w], d.mag[mid_w] - tr.mag[mid_w]),
        np.tile([30.0, 0, 0], (mid_w.sum(), 1)),
        atol=1e-9,
    )
    np.testing.assert_allclose(
        d.mag[mid_s] - tr.mag[mid_s], np.tile([0, 0, 40.0], (mid_s.sum(), 1)), atol=1e-9
    )
    assert d.mag_disturbed[mid_w].all() and d.mag_disturbed[mid_s].all()
    assert not d.mag_disturbed[tr.t < 1.5].any()
    np.testing.assert_array_equal(d.mag[tr.t < 1.5], tr.mag[tr.t < 1.5])
    assert not tr.mag_disturbed.any()  # the input is not modified
