"""The flagship filter (:mod:`gimbalkit.filters.robust`): frames, bias, disturbances, state."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalkit import filters, quat
from gimbalkit.filters.robust import RobustFilter, RobustParams

RATE = 200.0
G = 9.81
#: Central-European field in ENU, µT: 50 µT, dip 64° (points north and down).
FIELD = np.array([0.0, 50.0 * math.cos(math.radians(64)), -50.0 * math.sin(math.radians(64))])


def _rot(q, v):
    """R(q) v for one unit quaternion q = [w, x, y, z]."""
    return quat.rotate(q, v)


def _sensor(q, v):
    """A world vector seen in the sensor frame: R(q)ᵀ v."""
    return quat.rotate(quat.conjugate(q), v)


def _errors(q_est, q_ref):
    """(total, heading, inclination) error angles in degrees, per BROAD's README."""
    q_est = np.atleast_2d(q_est)
    q_ref = np.atleast_2d(q_ref)
    e = quat.multiply(q_est, quat.conjugate(q_ref))
    w, z = e[:, 0], e[:, 3]
    tot = np.degrees(2 * np.arccos(np.clip(np.abs(w), 0, 1)))
    head = np.degrees(2 * np.arctan(np.abs(z / w)))
    inc = np.degrees(2 * np.arccos(np.clip(np.sqrt(w * w + z * z), 0, 1)))
    return tot, head, inc


def _still(q, n, bias=(0.0, 0.0, 0.0)):
    """n samples of a sensor held still at orientation q: (gyr, acc, mag)."""
    acc = np.tile(_sensor(q, [0.0, 0.0, G]), (n, 1))
    mag = np.tile(_sensor(q, FIELD), (n, 1))
    gyr = np.tile(np.asarray(bias, float), (n, 1))
    return gyr, acc, mag


unit_quats = (
    st.tuples(*[st.floats(-1, 1) for _ in range(4)])
    .filter(lambda v: sum(c * c for c in v) > 0.1)
    .map(lambda v: np.array(v) / np.linalg.norm(v))
)


# ----------------------------------------------------------------------- frames
def test_flat_and_still_gives_identity():
    f = filters.create("robust", RATE)
    q = f.run(*_still([1, 0, 0, 0], 400)[:2])
    np.testing.assert_allclose(q[0], [1, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(q[-1], [1, 0, 0, 0], atol=1e-9)


def test_north_facing_gives_zero_heading_in_enu():
    # Sensor level with its y axis pointing north: the ENU orientation is the identity;
    # in 9D the heading comes from the field, so it must be exactly zero.
    f = filters.create("robust", RATE)
    gyr, acc, mag = _still([1, 0, 0, 0], 400)
    q = f.run(gyr, acc, mag)
    np.testing.assert_allclose(q, np.tile([1, 0, 0, 0], (400, 1)), atol=1e-9)
    # Facing east (sensor y along ENU x): heading -90° about Up.
    q_east = np.array([math.cos(-math.pi / 4), 0, 0, math.sin(-math.pi / 4)])
    f.reset()
    q = f.run(*_still(q_east, 10))
    assert min(np.linalg.norm(q[-1] - q_east), np.linalg.norm(q[-1] + q_east)) < 1e-9


@settings(max_examples=40, deadline=None)
@given(unit_quats)
def test_first_sample_initialises_any_orientation(q_true):
    f = RobustFilter(RATE)
    gyr, acc, mag = _still(q_true, 1)
    q = f.update(gyr[0], acc[0], mag[0])
    assert abs(np.linalg.norm(q) - 1.0) < 1e-12
    assert abs(abs(np.dot(q, q_true)) - 1.0) < 1e-9


# --------------------------------------------------------------------- tracking
def test_tracks_simulated_motion_with_typical_mems_errors(sim_run):
    truth, imu = sim_run
    f = filters.create(filters.DEFAULT, imu.rate)
    q9 = f.run(imu.gyr, imu.acc, imu.mag)
    tot, head, inc = _errors(q9[::10], truth.quat[::10])
    # After the first rest the estimate must stay close to the truth.
    settled = truth.t[::10] > 5.0
    assert np.sqrt(np.mean(inc[settled] ** 2)) < 1.0
    assert np.sqrt(np.mean(tot[settled] ** 2)) < 2.5
    # 6D keeps the inclination as well, heading is free.
    q6 = RobustFilter(imu.rate).run(imu.gyr, imu.acc)
    _, _, inc6 = _errors(q6[::10], truth.quat[::10])
    assert np.sqrt(np.mean(inc6[settled] ** 2)) < 1.0


def test_linear_acceleration_does_not_tilt_the_estimate():
    # Still and level, but shaken east-west with 3 m/s² at 1 Hz: a filter trusting the
    # raw accelerometer would tilt by up to 17°.
    n = int(20 * RATE)
    t = np.arange(n) / RATE
    acc = np.zeros((n, 3))
    acc[:, 0] = 3.0 * np.sin(2 * np.pi * 1.0 * t)
    acc[:, 2] = G
    q = RobustFilter(RATE).run(np.zeros((n, 3)), acc)
    _, _, inc = _errors(q, np.tile([1, 0, 0, 0], (n, 1)))
    assert inc.max() < 1.5
    assert inc[-int(5 * RATE) :].max() < 0.5


# ------------------------------------------------------------------------- bias
def test_recovers_constant_gyro_bias_of_one_degree_per_second_at_rest():
    from gimbalsim.imu_model import ImuModel
    from gimbalsim.motion import Rest, Turn, scripted_motion

    bias = np.radians([1.0, -1.0, 1.0]) / math.sqrt(3.0) * math.sqrt(3.0)  # 1 °/s per axis
    truth = scripted_motion([Rest(6.0), Turn(axis=(1, 0, 0), angle=1.0, duration=2.0), Rest(4.0)], rate=RATE)
    imu = ImuModel.typical_mems(seed=5, gyr_bias=tuple(bias)).measure(truth)
    f = RobustFilter(RATE, bias_clip=math.radians(5.0))
    n_rest = int(6.0 * RATE)
    f.run(imu.gyr[:n_rest], imu.acc[:n_rest], imu.mag[:n_rest])
    assert f.at_rest
    true_bias = imu.gyr_bias[n_rest - 1]
    assert np.max(np.abs(f.gyro_bias - true_bias)) < math.radians(0.05)
    # Moving does not destroy it; the second rest confirms it.
    f.run(imu.gyr[n_rest:], imu.acc[n_rest:], imu.mag[n_rest:])
    assert np.max(np.abs(f.gyro_bias - imu.gyr_bias[-1])) < math.radians(0.05)


def test_bias_estimate_improves_while_moving_without_rest():
    # Smooth tumbling that never rests: only the motion observation (tilt corrections
    # through the horizontal rows of R) can reveal the bias.
    from gimbalsim.motion import random_motion

    truth = random_motion(
        150.0, rate=50.0, seed=11, rms_rate=0.6, max_frequency=0.3, first_rest=0.0, rest_duration=0.0
    )
    bias = np.radians([0.5, -0.4, 0.3])
    f = RobustFilter(50.0, rest_min_time=1e9)
    f.run(truth.gyr + bias, truth.acc)
    assert np.linalg.norm(f.gyro_bias - bias) < 0.4 * np.linalg.norm(bias)
    assert not f.at_rest


@settings(max_examples=8, deadline=None)
@given(st.tuples(*[st.floats(-0.008, 0.008) for _ in range(3)]))
def test_gyro_scale_factor_error_is_estimated_while_moving(scale):
    # A gyro that reads (1 + s) ω (MEMS: a few tenths of a percent): turning tilts every
    # sensor axis through the horizontal, where the tilt correction observes s ω.
    truth = _tumbling()
    s = np.array(scale)
    f = RobustFilter(100.0, rest_min_time=1e9)
    f.run(truth.gyr * (1.0 + s), truth.acc)
    assert np.all(np.abs(f.gyro_scale - s) < 0.002 + 0.2 * np.abs(s)), (f.gyro_scale, s)
    assert np.all(f.gyro_scale_sigma < 0.01)
    # ... and switched off, the scale stays 1.
    g = RobustFilter(100.0, rest_min_time=1e9, gyro_scale_sigma=0.0)
    g.run(truth.gyr * (1.0 + s), truth.acc)
    assert np.all(g.gyro_scale == 0.0)


def _tumbling():
    """150 s of tumbling at 100 Hz that never rests (shared by the scale tests)."""
    from gimbalsim.motion import random_motion

    global _TUMBLING
    if _TUMBLING is None:
        _TUMBLING = random_motion(
            150.0, rate=100.0, seed=11, rms_rate=1.5, max_frequency=0.3, first_rest=0.0, rest_duration=0.0
        )
    return _TUMBLING


_TUMBLING = None


def test_half_a_percent_scale_error_no_longer_drifts_the_heading():
    # 0.5 % on every axis: over 150 s of tumbling the 6D heading drifts by 1.1° with the
    # scale held at 1 and by 0.15° with it estimated.
    truth = _tumbling()
    s = np.array([0.005, -0.005, 0.005])
    drift = []
    for sigma in (0.0, 0.01):
        f = RobustFilter(100.0, rest_min_time=1e9, gyro_scale_sigma=sigma)
        q6 = f.run(truth.gyr * (1.0 + s), truth.acc)
        e = quat.multiply(q6, quat.conjugate(truth.quat))
        h = np.unwrap(2.0 * np.arctan2(e[:, 3], e[:, 0]))  # signed heading error, rad
        drift.append(abs(np.mean(h[-1000:]) - np.mean(h[:1000])))
    assert drift[0] > math.radians(0.5) and drift[1] < 0.3 * drift[0], np.degrees(drift)


def test_rest_detection_follows_motion():
    f = RobustFilter(RATE)
    gyr, acc, mag = _still([1, 0, 0, 0], int(3 * RATE))
    f.run(gyr, acc, mag)
    assert f.at_rest
    f.update([0.5, 0.0, 0.0], acc[0], mag[0])
    assert not f.at_rest


# ---------------------------------------------------------- magnetic disturbance
def test_magnetic_disturbance_is_flagged_and_does_not_corrupt_the_estimate():
    from gimbalsim.imu_model import ImuModel
    from gimbalsim.motion import MagneticDisturbance, apply_magnetic_disturbances, random_motion

    truth = random_motion(70.0, rate=100.0, seed=7, rms_rate=0.8, max_frequency=0.5)
    # A magnet near the path from 30 s to 45 s: +25 µT east and up (changes norm, dip and
    # apparent north).
    dist = MagneticDisturbance(start=30.0, stop=45.0, field=(25.0, 0.0, 15.0), frame="world")
    disturbed = apply_magnetic_disturbances(truth, [dist])
    imu = ImuModel.typical_mems(seed=2).measure(disturbed)
    clean = ImuModel.typical_mems(seed=2).measure(truth)

    f = RobustFilter(truth.rate)
    flags = np.zeros(len(truth), bool)
    q = np.empty((len(truth), 4))
    for i in range(len(truth)):
        q[i] = f.update(imu.gyr[i], imu.acc[i], imu.mag[i])
        flags[i] = f.mag_disturbed
    t = truth.t
    inside = (t > 31.0) & (t < 44.0)
    before = (t > 10.0) & (t < 29.0)
    assert flags[inside].mean() > 0.9
    assert flags[before].mean() < 0.05
    tot, head, inc = _errors(q[::5], truth.quat[::5])
    ref = RobustFilter(truth.rate).run(clean.gyr, clean.acc, clean.mag)
    _, head_clean, inc_clean = _errors(ref[::5], truth.quat[::5])
    ins = inside[::5]
    # Inclination is untouched by the magnetometer...
    assert np.max(np.abs(inc[ins] - inc_clean[ins])) < 1e-9
    # ...and heading is held by the gyro while the field is rejected (it drifts only as
    # fast as the bias estimate's error, while the raw field would swing it by ~25°).
    assert head[ins].max() < 5.0
    assert np.sqrt(np.mean(head[ins] ** 2)) < np.sqrt(np.mean(head_clean[ins] ** 2)) + 2.0


def test_lasting_field_change_is_adopted_after_the_timeout():
    # The field changes for good (the rig moved next to steel): after rejecting it the
    # filter must learn the new field as its reference and follow it again.
    from gimbalsim.motion import MagneticDisturbance, apply_magnetic_disturbances, random_motion

    truth = random_motion(120.0, rate=50.0, seed=4, rms_rate=0.6, max_frequency=0.4, rest_duration=0.0)
    new = apply_magnetic_disturbances(truth, [MagneticDisturbance(20.0, 1e9, (0.0, 0.0, -12.0))])
    f = RobustFilter(truth.rate)
    flags = []
    for i in range(len(truth)):
        f.update(new.gyr[i], new.acc[i], new.mag[i])
        flags.append(f.mag_disturbed)
    flags = np.array(flags)
    t = truth.t
    assert flags[(t > 21) & (t < 30)].mean() > 0.9
    assert not flags[t > 100].any()


def test_magnet_attached_to_the_sensor_is_compensated():
    # A hard-iron offset of 30 µT appears at 20 s and stays (a magnet on the board): the
    # filter flags it, learns the offset while the sensor turns and keeps the heading.
    from gimbalsim.imu_model import ImuModel
    from gimbalsim.motion import MagneticDisturbance, apply_magnetic_disturbances, random_motion

    truth = random_motion(100.0, rate=50.0, seed=21, rms_rate=1.0, max_frequency=0.5, rest_duration=0.0)
    offset = np.array([-3.0, 4.0, 30.0])
    dist = apply_magnetic_disturbances(truth, [MagneticDisturbance(20.0, 1e9, tuple(offset), frame="sensor")])
    imu = ImuModel.typical_mems(seed=3).measure(dist)
    f = RobustFilter(truth.rate)
    q = np.empty((len(truth), 4))
    flags = np.zeros(len(truth), bool)
    for i in range(len(truth)):
        q[i] = f.update(imu.gyr[i], imu.acc[i], imu.mag[i])
        flags[i] = f.mag_disturbed
    _, head, _ = _errors(q, truth.quat)
    t = truth.t
    assert flags[t > 21].mean() > 0.95
    assert np.linalg.norm(f.hard_iron - offset) < 2.0
    assert np.sqrt(np.mean(head[t > 20] ** 2)) < 3.0
    # Clearly better than holding the heading on the gyro alone (compensation off).
    g = RobustFilter(truth.rate, mag_max_rejection_time=1e9, mag_hard_iron_min_time=1e9)
    q_g = g.run(imu.gyr, imu.acc, imu.mag)
    _, head_g, _ = _errors(q_g, truth.quat)
    assert np.sqrt(np.mean(head[t > 60] ** 2)) < 0.6 * np.sqrt(np.mean(head_g[t > 60] ** 2))


def test_rejection_times_out_and_the_field_is_used_again_at_reduced_gain():
    # A disturbance that turns apparent north by about 24°, changes the norm by 15 % and
    # outlasts the rejection timeout, with adoption of a new reference switched off: the
    # gyro holds the heading during the first mag_max_rejection_time seconds, then the
    # filter gives in and follows the (only available) field.
    from gimbalsim.motion import MagneticDisturbance, apply_magnetic_disturbances, random_motion

    truth = random_motion(110.0, rate=50.0, seed=9, rms_rate=0.5, max_frequency=0.4, rest_duration=0.0)
    h = FIELD[1]
    dist = apply_magnetic_disturbances(truth, [MagneticDisturbance(15.0, 1e9, (0.45 * h, 0.0, 10.0))])
    f = RobustFilter(truth.rate, mag_new_time=1e9, mag_max_rejection_time=30.0)
    q = np.empty((len(truth), 4))
    for i in range(len(truth)):
        q[i] = f.update(dist.gyr[i], dist.acc[i], dist.mag[i])
    _, head, _ = _errors(q, truth.quat)
    t = truth.t
    assert head[(t > 16) & (t < 44)].max() < 2.0  # rejected: gyro-only heading
    assert head[t > 100].min() > 15.0  # timed out: following the field (atan 0.45 = 24°)
    assert f.mag_disturbed


# ------------------------------------------------------------------- interface
def _turning_with_a_held_magnetometer(rate_dps=180.0, seconds=30.0, every=2):
    """A flat sensor turning about the vertical at ``rate_dps`` whose magnetometer converts
    on every ``every``-th sample and repeats its last row in between: (truth, gyr, acc, mag)."""
    n = int(seconds * RATE)
    w = math.radians(rate_dps)
    t = np.arange(n) / RATE
    truth = quat.from_rotvec(np.outer(w * t, [0.0, 0.0, 1.0]))
    gyr = np.tile([0.0, 0.0, w], (n, 1))
    acc = np.tile([0.0, 0.0, G], (n, 1))
    fresh = _sensor(truth, np.broadcast_to(FIELD, (n, 3)))
    mag = fresh[(np.arange(n) // every) * every]
    return truth, gyr, acc, mag


def test_a_repeated_magnetometer_row_is_placed_with_the_orientation_it_was_measured_at():
    # Half the rows repeat the one before (a magnetometer at half the IMU's rate). Taken
    # as new, a repeated row is half a period late on average: at 180 °/s about the
    # vertical that biases the heading by 180 °/s * 2.5 ms = 0.45°; placed with the
    # orientation of when it came, the heading has no bias.
    # (This field is not late: mag_delay 0.)
    truth, gyr, acc, mag = _turning_with_a_held_magnetometer()
    last = slice(-int(10 * RATE), None)
    _, head, _ = _errors(RobustFilter(RATE, mag_delay=0.0).run(gyr, acc, mag)[last], truth[last])
    assert np.max(head) < 0.02
    # The same rows, each repeat moved by 1 pT (so no longer equal): the old bias shows.
    nudged = mag.copy()
    nudged[1::2] += 1e-6
    _, head, _ = _errors(RobustFilter(RATE, mag_delay=0.0).run(gyr, acc, nudged)[last], truth[last])
    assert 0.4 < np.mean(head) < 0.5


@pytest.mark.parametrize("delay", [0.004, 0.011])
def test_a_late_magnetometer_is_placed_with_the_orientation_it_was_measured_at(delay):
    # Every row measured `delay` before the gyro sample it comes with: at 180 °/s about
    # the vertical the heading lags by 180 °/s * delay (0.72°, 1.98°) unless mag_delay
    # says so; then it has no bias.
    n, w = int(30 * RATE), math.radians(180.0)
    t = np.arange(n) / RATE
    truth = quat.from_rotvec(np.outer(w * t, [0.0, 0.0, 1.0]))
    gyr = np.tile([0.0, 0.0, w], (n, 1))
    acc = np.tile([0.0, 0.0, G], (n, 1))
    then = quat.from_rotvec(np.outer(w * (t - delay), [0.0, 0.0, 1.0]))
    late = _sensor(then, np.broadcast_to(FIELD, (n, 3)))
    last = slice(-int(10 * RATE), None)
    _, head, _ = _errors(RobustFilter(RATE, mag_delay=delay).run(gyr, acc, late)[last], truth[last])
    assert np.max(head) < 0.02
    _, head, _ = _errors(RobustFilter(RATE, mag_delay=0.0).run(gyr, acc, late)[last], truth[last])
    assert abs(np.mean(head) - math.degrees(w * delay)) < 0.02


def test_nan_sample_is_skipped_and_state_kept():
    gyr, acc, mag = _still([1, 0, 0, 0], 50, bias=(0.01, 0.0, 0.0))
    a = RobustFilter(RATE)
    b = RobustFilter(RATE)
    for i in range(25):
        a.update(gyr[i], acc[i], mag[i])
        b.update(gyr[i], acc[i], mag[i])
    q_before = a.quaternion
    q_nan = a.update([np.nan, 0, 0], acc[25], mag[25])
    np.testing.assert_array_equal(q_nan, q_before)
    a.update(gyr[25], [0, np.nan, 9.8], mag[25])
    np.testing.assert_array_equal(a.quaternion, q_before)
    for i in range(25, 50):
        qa = a.update(gyr[i], acc[i], mag[i])
        qb = b.update(gyr[i], acc[i], mag[i])
    np.testing.assert_array_equal(qa, qb)
    assert np.all(np.isfinite(qa))


def test_nan_magnetometer_falls_back_to_6d_for_that_sample():
    gyr, acc, mag = _still([1, 0, 0, 0], 20)
    f = RobustFilter(RATE)
    f.run(gyr, acc, mag)
    q = f.update(gyr[0], acc[0], [np.nan, 1.0, 2.0])
    assert np.all(np.isfinite(q))
    np.testing.assert_allclose(q, [1, 0, 0, 0], atol=1e-9)


def test_6d_and_9d(sim_run):
    truth, imu = sim_run
    n = int(20 * imu.rate)
    f9 = RobustFilter(imu.rate)
    q9 = f9.run(imu.gyr[:n], imu.acc[:n], imu.mag[:n])
    q6 = RobustFilter(imu.rate).run(imu.gyr[:n], imu.acc[:n])
    # The magnetometer only rotates about the vertical: identical inclination...
    _, _, inc9 = _errors(q9, truth.quat[:n])
    _, _, inc6 = _errors(q6, truth.quat[:n])
    np.testing.assert_allclose(inc9, inc6, atol=1e-9)
    np.testing.assert_allclose(f9.quaternion_6d, q6[-1], atol=1e-12)
    both9, both6 = RobustFilter(imu.rate).run_both(imu.gyr[:n], imu.acc[:n], imu.mag[:n])
    np.testing.assert_array_equal(both9, q9)
    np.testing.assert_allclose(both6, q6, atol=1e-12)
    # ...and in 9D an absolute heading, in 6D a heading relative to the start (the truth
    # starts at a random heading).
    _, head9, _ = _errors(q9, truth.quat[:n])
    _, head6, _ = _errors(q6, truth.quat[:n])
    assert head9[-1] < 3.0
    assert head6[-1] > 10.0 or head9[-1] < head6[-1]
    assert not RobustFilter(imu.rate).mag_disturbed


def test_run_equals_update_loop(sim_run):
    _, imu = sim_run
    n = 600
    q_run = RobustFilter(imu.rate).run(imu.gyr[:n], imu.acc[:n], imu.mag[:n])
    f = RobustFilter(imu.rate)
    q_loop = np.array([f.update(imu.gyr[i], imu.acc[i], imu.mag[i]) for i in range(n)])
    np.testing.assert_array_equal(q_run, q_loop)


def test_reset_forgets_everything(sim_run):
    _, imu = sim_run
    n = 800
    f = RobustFilter(imu.rate)
    first = f.run(imu.gyr[:n], imu.acc[:n], imu.mag[:n])
    assert np.any(f.gyro_bias != 0)
    f.reset()
    np.testing.assert_array_equal(f.quaternion, [1, 0, 0, 0])
    np.testing.assert_array_equal(f.gyro_bias, [0, 0, 0])
    assert not f.at_rest and not f.mag_disturbed
    np.testing.assert_array_equal(f.run(imu.gyr[:n], imu.acc[:n], imu.mag[:n]), first)


def test_output_is_unit_norm_and_valid_from_first_sample(sim_run):
    _, imu = sim_run
    q = RobustFilter(imu.rate).run(imu.gyr[:500], imu.acc[:500], imu.mag[:500])
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)


def test_explicit_dt_matches_nominal_rate():
    gyr = np.tile([0.0, 0.0, 0.5], (100, 1))
    acc = np.tile([0.0, 0.0, G], (100, 1))
    a = RobustFilter(100.0)
    b = RobustFilter(50.0)
    for i in range(100):
        qa = a.update(gyr[i], acc[i], dt=0.01)
        qb = b.update(gyr[i], acc[i], dt=0.01)
    # The first sample initialises; 99 steps of 0.01 s at 0.5 rad/s about Up follow.
    assert abs(2 * math.atan2(qa[3], qa[0]) - 0.495) < 1e-9
    assert abs(2 * math.atan2(qb[3], qb[0]) - 0.495) < 1e-9


def test_parameters():
    f = filters.create("robust", RATE, tau_acc=5.0)
    assert f.params.tau_acc == 5.0
    assert "robust" in filters.names() and filters.DEFAULT == "robust"
    with pytest.raises(TypeError, match="tau_ac"):
        RobustFilter(RATE, tau_ac=5.0)
    with pytest.raises(ValueError, match="tau_mag"):
        RobustParams(tau_mag=-1.0)
    with pytest.raises(ValueError, match="rate"):
        RobustFilter(0.0)
    with pytest.raises(ValueError, match="acc"):
        RobustFilter(RATE).run(np.zeros((3, 3)), np.zeros((2, 3)))


# ------------------------------------------------------------------------ BROAD
@pytest.mark.slow
def test_beats_vqf_online_on_broad(broad_dir):
    """The issue's bar on the 20 real BROAD trials, scored as the dataset's README says."""
    from gimbalkit import accuracy
    from gimbalkit.logs.broad import read_broad

    s9, s6, inc = [], [], []
    for path in sorted(broad_dir.glob("*.mat")):
        rec = read_broad(path)
        q9 = RobustFilter(rec.rate).run(rec.gyr, rec.acc, rec.mag)
        q6 = RobustFilter(rec.rate).run(rec.gyr, rec.acc)
        a = accuracy.score(q9, rec.ref_quat, rec.movement)
        b = accuracy.score(q6, rec.ref_quat, rec.movement, remove_heading=True)
        s9.append(a.total_rmse_deg)
        s6.append(b.total_rmse_deg)
        inc.append(b.inclination_rmse_deg)
    assert len(s9) == 20
    assert np.mean(s9) <= 2.33
    assert np.mean(s6) <= 2.54
    assert np.mean(inc) <= 0.72
