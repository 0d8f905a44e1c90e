"""Madgwick, Mahony and the complementary filter: frames, interface contract, tracking."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalkit import accuracy, filters, quat
from gimbalkit.filters._classic import initial_orientation
from gimbalkit.filters.madgwick import gradient

CLASSICS = ("madgwick", "mahony", "complementary")
G = 9.81
#: Earth field, µT, ENU: 50 µT, dip 64° (north and down).
FIELD = np.array([0.0, 50 * math.cos(math.radians(64)), -50 * math.sin(math.radians(64))])


def still(q, n=1):
    """Readings of a still, ideal sensor at orientation q (sensor-to-ENU)."""
    acc = quat.rotate(quat.conjugate(q), np.array([0.0, 0.0, G]))
    mag = quat.rotate(quat.conjugate(q), FIELD)
    return np.zeros((n, 3)), np.tile(acc, (n, 1)), np.tile(mag, (n, 1))


def heading_deg(q):
    return math.degrees(accuracy.heading_angles(q[None, :])[0])


@pytest.mark.parametrize("name", CLASSICS)
def test_flat_and_still_is_identity(name):
    f = filters.create(name, 100.0)
    for _ in range(50):
        q6 = f.update([0, 0, 0], [0, 0, G])
    np.testing.assert_allclose(q6, [1, 0, 0, 0], atol=1e-12)
    f = filters.create(name, 100.0)
    for _ in range(50):
        q9 = f.update([0, 0, 0], [0, 0, G], FIELD)  # x east, y north: the ENU axes
    np.testing.assert_allclose(q9, [1, 0, 0, 0], atol=1e-9)


@pytest.mark.parametrize("name", CLASSICS)
@pytest.mark.parametrize("yaw", [0.0, 90.0, -135.0])
def test_heading_from_the_magnetometer_is_enu(name, yaw):
    # Sensor yawed by `yaw` (counter-clockwise from above): its x axis points yaw° from
    # east towards north. yaw = 90 means the sensor's x faces north.
    q = quat.from_axis_angle(np.array([0.0, 0, 1]), math.radians(yaw))
    gyr, acc, mag = still(q, 200)
    out = filters.create(name, 100.0).run(gyr, acc, mag)
    # Madgwick steps β·dt along the *normalised* gradient, so at the optimum rounding
    # noise makes it chatter by up to β·dt (0.06° here); the others sit still.
    tol = 0.1 if name == "madgwick" else 1e-6
    err = (heading_deg(out[-1]) - yaw + 180.0) % 360.0 - 180.0
    assert abs(err) < tol
    assert accuracy.score(out, np.tile(q, (200, 1))).total_rmse_deg < tol


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(
        lambda v: sum(x * x for x in v) > 1e-3
    )
)
def test_initial_orientation_recovers_any_orientation(v):
    q = np.array(v) / np.linalg.norm(v)
    _, acc, mag = still(q)
    q0 = np.array(initial_orientation(*acc[0], *mag[0]))
    assert accuracy.error_angles(accuracy.error_quaternion(q0, q))[0] < 1e-6
    # 6D: only the tilt is recovered. 1e-5 rad: within 1e-12 of upside down (a tilt of
    # ~1.4e-6 rad from it) the shortest arc is replaced by a plain half turn about x.
    q6 = np.array(initial_orientation(*acc[0]))
    assert accuracy.error_angles(accuracy.error_quaternion(q6, q))[2] < 1e-5


def test_initial_orientation_upside_down_and_zero():
    q = np.array(initial_orientation(0.0, 0.0, -G))
    np.testing.assert_allclose(quat.rotate(q, np.array([0.0, 0, -1])), [0, 0, 1], atol=1e-12)
    assert initial_orientation(0.0, 0.0, 0.0) is None


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(-1, 1, allow_nan=False), min_size=10, max_size=10).filter(
        lambda v: (
            sum(x * x for x in v[:4]) > 1e-2
            and sum(x * x for x in v[4:7]) > 1e-2
            and sum(x * x for x in v[7:]) > 1e-2
        )
    )
)
def test_madgwick_gradient_is_jacobian_transpose_times_objective(v):
    q = np.array(v[:4]) / np.linalg.norm(v[:4])
    a = np.array(v[4:7]) / np.linalg.norm(v[4:7])
    m = np.array(v[7:]) / np.linalg.norm(v[7:])
    # The report holds the reference b fixed while differentiating (eq. 46 rebuilds it
    # each step); b = (0, |h_xy|, h_z) in ENU.
    h = quat.rotate(q, m)
    b = np.array([0.0, math.hypot(h[0], h[1]), h[2]])

    def objective(qq):
        r = _matrix(qq)
        f = np.concatenate((r.T @ [0, 0, 1] - a, r.T @ b - m))
        return 0.5 * f @ f

    eps = 1e-6
    num = np.array([(objective(q + e) - objective(q - e)) / (2 * eps) for e in np.eye(4) * eps])
    np.testing.assert_allclose(gradient(tuple(q), *a, *m), num, atol=1e-6)
    num6 = np.array([(_obj6(q + e, a) - _obj6(q - e, a)) / (2 * eps) for e in np.eye(4) * eps])
    np.testing.assert_allclose(gradient(tuple(q), *a), num6, atol=1e-6)


def _matrix(q):
    # The report's f uses the unnormalised quaternion algebra q* d q; R(q) written out
    # for a unit q and extended polynomially, which is what its Jacobian differentiates.
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _obj6(q, a):
    f = _matrix(q).T @ [0, 0, 1] - a
    return 0.5 * f @ f


@pytest.mark.parametrize("name", CLASSICS)
def test_nan_sample_is_skipped_and_state_kept(name):
    f = filters.create(name, 100.0)
    for _ in range(10):
        f.update([0.1, 0.0, 0.0], [0, 0, G], FIELD)
    before = f.quaternion.copy()
    for bad in (
        ([np.nan, 0, 0], [0, 0, G], FIELD),
        ([0, 0, 0], [0, np.inf, G], FIELD),
        ([0, 0, 0], [0, 0, G], [np.nan, 1, 1]),
    ):
        q = f.update(*bad)
        np.testing.assert_array_equal(q, before)
    gyr = np.zeros((5, 3))
    gyr[2] = np.nan
    out = filters.create(name, 100.0).run(gyr, np.tile([0, 0, G], (5, 1)))
    assert np.all(np.isfinite(out))


@pytest.mark.parametrize("name", CLASSICS)
def test_run_equals_update_loop_and_reset_restarts(name, sim_run):
    _, meas = sim_run
    n = 2000
    f = filters.create(name, meas.rate)
    batch = f.run(meas.gyr[:n], meas.acc[:n], meas.mag[:n])
    g = filters.create(name, meas.rate)
    loop = np.array([g.update(meas.gyr[i], meas.acc[i], meas.mag[i]) for i in range(n)])
    np.testing.assert_array_equal(batch, loop)
    np.testing.assert_allclose(np.linalg.norm(batch, axis=1), 1.0, atol=1e-12)
    f.reset()
    np.testing.assert_array_equal(f.quaternion, [1, 0, 0, 0])
    np.testing.assert_array_equal(f.run(meas.gyr[:n], meas.acc[:n], meas.mag[:n]), batch)


@pytest.mark.parametrize("name", CLASSICS)
def test_gyro_only_motion_integrates_exactly_when_still_references_agree(name):
    # A 90° turn about z at constant rate with consistent acc: the estimate turns with it.
    f = filters.create(name, 200.0)
    f.update([0, 0, 0], [0, 0, G])
    rate = math.radians(90.0)
    for _ in range(200):
        q = f.update([0, 0, rate], [0, 0, G])
    assert heading_deg(q) == pytest.approx(90.0, abs=0.05)


@pytest.mark.parametrize("name", CLASSICS)
def test_bad_parameters_are_named(name):
    with pytest.raises(ValueError, match="known:"):
        filters.create(name, 100.0, no_such_gain=1.0)
    with pytest.raises(ValueError, match="rate"):
        filters.create(name, -1.0)
    with pytest.raises(ValueError, match="dt"):
        filters.create(name, 100.0).update([0, 0, 0], [0, 0, G], dt=-0.01)
    with pytest.raises(ValueError, match="3 numbers"):
        filters.create(name, 100.0).update([0, 0], [0, 0, G])
    with pytest.raises(ValueError, match="mag must have the shape"):
        filters.create(name, 100.0).run(np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((3, 3)))


def test_parameter_validation_messages():
    with pytest.raises(ValueError, match="beta"):
        filters.create("madgwick", 100.0, beta=-1.0)
    with pytest.raises(ValueError, match="k_i"):
        filters.create("mahony", 100.0, k_i=float("nan"))
    with pytest.raises(ValueError, match="tau_acc"):
        filters.create("complementary", 100.0, tau_acc=0.0)


# Tracking bounds on the simulated typical MEMS IMU (noise, 0.3–0.6 °/s constant bias,
# bias random walk, scale errors, quantisation) over 60 s of random motion with rests,
# scored after a 10 s settling time. Measured (seeded, so reproducible): madgwick
# 0.77 / 1.91 / 0.54, mahony 1.49 / 1.93 / 0.76, complementary 2.02 / 2.25 / 1.33; each
# bound leaves ~1.5x margin. 6D heading drifts with the uncompensated z bias (0.3 °/s).
TRACK_BOUNDS = {  # name: (9D total, 6D total after offset removal, 6D inclination), degrees
    "madgwick": (1.2, 3.0, 0.8),
    "mahony": (2.2, 3.0, 1.2),
    "complementary": (3.0, 3.5, 2.0),
}


@pytest.mark.parametrize("name", CLASSICS)
def test_tracks_simulated_motion_within_bounds(name, sim_run):
    truth, meas = sim_run
    settle = truth.t >= 10.0
    b9, b6, bi = TRACK_BOUNDS[name]
    q9 = filters.create(name, meas.rate).run(meas.gyr, meas.acc, meas.mag)
    q6 = filters.create(name, meas.rate).run(meas.gyr, meas.acc)
    s9 = accuracy.score(q9, truth.quat, settle)
    s6 = accuracy.score(q6, truth.quat, settle, remove_heading=True)
    assert s9.total_rmse_deg < b9, s9
    assert s6.total_rmse_deg < b6, s6
    assert s6.inclination_rmse_deg < bi, s6


@pytest.mark.parametrize("name", CLASSICS)
def test_converges_from_a_corrupted_first_sample(name, sim_run):
    # The first sample is taken during a bump: its acc is 25° off and its mag 60° off,
    # so the filter starts far from the truth and must converge.
    truth, meas = sim_run
    acc, mag = meas.acc.copy(), meas.mag.copy()
    bump = quat.from_axis_angle(np.array([1.0, 0.3, 0]), math.radians(25.0))
    acc[0] = quat.rotate(bump, acc[0])
    mag[0] = quat.rotate(quat.from_axis_angle(np.array([0.0, 0, 1]), math.radians(60.0)), mag[0])
    q = filters.create(name, meas.rate).run(meas.gyr, acc, mag)
    err = np.degrees(accuracy.error_angles(accuracy.error_quaternion(q, truth.quat))[0])
    assert err[0] > 20.0
    late = truth.t >= 30.0
    assert accuracy.score(q, truth.quat, late).total_rmse_deg < TRACK_BOUNDS[name][0]


@pytest.mark.parametrize("name", CLASSICS)
def test_ideal_sensor_gives_near_exact_tracking(name, ideal_run):
    # With perfect sensors the only error is each filter's own dynamics: small.
    t = ideal_run
    q = filters.create(name, t.rate).run(t.gyr, t.acc, t.mag)
    s = accuracy.score(q, t.quat)
    assert s.total_rmse_deg < 0.1, s


def test_mahony_integral_term_converges_to_a_constant_gyro_bias():
    from gimbalsim.imu_model import ImuModel, SensorErrors
    from gimbalsim.motion import random_motion

    bias = np.radians([1.0, -0.7, 0.5])
    truth = random_motion(120.0, rate=100.0, seed=8, rms_rate=0.5, max_frequency=0.5)
    meas = ImuModel(gyr=SensorErrors(bias=bias), seed=1).measure(truth)
    # A stronger integral gain than the default so the test converges in 2 minutes.
    f = filters.create("mahony", 100.0, k_p=1.0, k_i=0.05)
    f.run(meas.gyr, meas.acc, meas.mag)
    np.testing.assert_allclose(np.degrees(f.gyro_bias), np.degrees(bias), atol=0.05)


def test_complementary_magnetometer_cannot_tilt_the_estimate():
    from gimbalsim.motion import MagneticDisturbance, apply_magnetic_disturbances, random_motion

    truth = random_motion(30.0, rate=200.0, seed=9, rms_rate=0.8)
    bad = apply_magnetic_disturbances(
        truth, [MagneticDisturbance(5.0, 25.0, (60.0, -40.0, 30.0), frame="sensor")]
    )
    q_clean = filters.create("complementary", 200.0).run(truth.gyr, truth.acc, truth.mag)
    q_bad = filters.create("complementary", 200.0).run(bad.gyr, bad.acc, bad.mag)
    incl_clean = accuracy.score(q_clean, truth.quat).inclination_rmse_deg
    s_bad = accuracy.score(q_bad, truth.quat)
    assert s_bad.heading_rmse_deg > 5.0  # the disturbance does corrupt heading...
    assert s_bad.inclination_rmse_deg < incl_clean + 0.01  # ...but never inclination


def test_registry_lists_the_classics():
    for name in CLASSICS:
        assert name in filters.names()
        assert filters.filter_class(name).name == name
