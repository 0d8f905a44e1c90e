"""The flagship's orientation error covariance: its model's behaviour and its consistency.

Consistency is the fraction of samples whose normalized error ``δθᵀ P⁻¹ δθ`` lies within
the 95 % χ² bound (3 dof, and 2 for the tilt alone), on simulated truth and on the
committed BROAD excerpt. The compiled twin's equality is in tests/ccore.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gimbalkit import accuracy, filters
from gimbalkit.errors import ConfigError
from gimbalkit.filters._covariance import (
    CHI2_95_2,
    CHI2_95_3,
    HEADING_VARIANCE_CAP,
    CovarianceParams,
    error_vectors,
    normalized_errors,
)
from gimbalkit.filters.robust import RobustFilter
from gimbalkit.logs.broad import read_broad

RATE = 200.0
EXCERPT = (
    Path(__file__).resolve().parents[1]
    / "data"
    / "broad_05_undisturbed_slow_rotation_with_breaks_B_excerpt.mat"
)


@pytest.fixture(scope="module")
def sim():
    """60 s of random motion with rests through a typical MEMS IMU, and the truth."""
    from gimbalsim.imu_model import ImuModel
    from gimbalsim.motion import random_motion

    truth = random_motion(60.0, rate=RATE, seed=11, rms_rate=1.0, max_frequency=0.8, translation=0.2)
    meas = ImuModel.typical_mems(seed=12).measure(truth)
    return (
        np.asarray(meas.gyr, float),
        np.asarray(meas.acc, float),
        np.asarray(meas.mag, float),
        np.asarray(truth.quat, float),
    )


def fractions(q, P, ref, mask, offset=0.0):
    n3, n2 = normalized_errors(q, P, ref, offset)
    return float(np.mean(n3[mask] < CHI2_95_3)), float(np.mean(n2[mask] < CHI2_95_2))


def test_error_vector_definition():
    # q_true = exp(δθ/2) ⊗ q_est: a true attitude 0.1 rad about ENU x from the estimate.
    q_est = np.array([[math.cos(0.3), 0.0, math.sin(0.3), 0.0]])
    dq = np.array([math.cos(0.05), math.sin(0.05), 0.0, 0.0])
    from gimbalkit import quat

    q_true = quat.multiply(dq, q_est[0])[None, :]
    np.testing.assert_allclose(error_vectors(q_est, q_true), [[0.1, 0.0, 0.0]], atol=1e-12)


def test_consistent_on_simulated_truth(sim):
    gyr, acc, mag, ref = sim
    mask = np.arange(len(ref)) >= int(10 * RATE)  # after the start-up
    # The noise model of the simulated sensor (ImuModel.typical_mems): its accelerometer
    # bias (0.05 m/s²) and scale error (0.5 %) tilt by about 0.35° for good, its gyro
    # bias walks ten times faster than BROAD's, so the filter's own bias variance is
    # taken whole; its magnetometer model is exact but for the heading the bias leaves.
    model = CovarianceParams(
        tilt_sigma_floor=math.radians(0.35), bias_scale=1.0, heading_sigma_floor=math.radians(1.0)
    )
    f = RobustFilter(RATE, covariance=model)
    q, P = f.run(gyr, acc, mag, with_covariance=True)
    f3, f2 = fractions(q, P, ref, mask)
    assert 0.85 <= f3 <= 0.99 and 0.85 <= f2 <= 0.99, (f3, f2)
    np.testing.assert_array_equal(P[-1], f.covariance)
    assert np.all(np.linalg.eigvalsh(P) > 0.0)


def test_consistent_on_broad_excerpt():
    rec = read_broad(EXCERPT)
    mask = (rec.movement.reshape(-1) != 0) & np.all(np.isfinite(rec.ref_quat), axis=1)
    q, P = RobustFilter(rec.rate).run(rec.gyr, rec.acc, rec.mag, with_covariance=True)
    f3, f2 = fractions(q, P, rec.ref_quat, mask)
    assert 0.85 <= f3 <= 1.0 and 0.85 <= f2 <= 1.0, (f3, f2)
    q6, P6 = RobustFilter(rec.rate).run(rec.gyr, rec.acc, None, with_covariance=True)
    off = accuracy.heading_offset(q6, rec.ref_quat, mask)
    g3, g2 = fractions(q6, P6, rec.ref_quat, mask, off)
    assert g2 >= 0.85 and g3 >= g2, (g3, g2)


def test_6d_heading_is_unknown(sim):
    gyr, acc, _, _ = sim
    _, P = RobustFilter(RATE).run(gyr[:2000], acc[:2000], with_covariance=True)
    floor = CovarianceParams().heading_sigma_floor ** 2
    np.testing.assert_allclose(P[:, 2, 2], HEADING_VARIANCE_CAP + floor)
    assert np.all(P[-1, :2, :2].diagonal() < math.radians(3.0) ** 2)


def test_heading_variance_grows_while_the_field_is_unused(sim):
    gyr, acc, mag, _ = sim
    n = int(40 * RATE)
    m = mag[:n].copy()
    lo, hi = int(20 * RATE), int(30 * RATE)
    m[lo:hi] = np.nan  # no field for 10 s
    _, P = RobustFilter(RATE).run(gyr[:n], acc[:n], m, with_covariance=True)
    pz = P[:, 2, 2]
    assert np.all(np.diff(pz[lo:hi]) >= 0.0)
    assert pz[hi - 1] > 1.1 * pz[lo - 1]
    assert pz[-1] < pz[hi - 1]  # the field is back: the heading is corrected again


def test_tilt_variance_follows_the_accelerometer_trust():
    # Still (the prior decays), then shaken along x (linear acceleration of 5 m/s² at 2 Hz): the tilt
    # variance rises while the accelerometer measures more than gravity.
    n = int(40 * RATE)
    t = np.arange(n) / RATE
    gyr = np.zeros((n, 3))
    acc = np.tile([0.0, 0.0, 9.81], (n, 1))
    shake = t >= 30.0
    acc[shake, 0] += 5.0 * np.sin(2 * math.pi * 2.0 * t[shake])
    _, P = RobustFilter(RATE).run(gyr, acc, with_covariance=True)
    floor = CovarianceParams().tilt_sigma_floor ** 2  # the persistent part, constant
    still, shaken = P[int(29.9 * RATE), 0, 0] - floor, P[-1, 0, 0] - floor
    assert shaken > 5.0 * still > 0.0


def test_update_tracks_what_run_returns(sim):
    gyr, acc, mag, _ = sim
    n = 600
    f = RobustFilter(RATE)
    t = np.cumsum(np.random.default_rng(3).uniform(0.0, 2.0 / RATE, n))
    _, P = RobustFilter(RATE).run(gyr[:n], acc[:n], mag[:n], t=t, with_covariance=True)
    dts = np.diff(t, prepend=t[0] - 1.0 / RATE)
    for i in range(n):
        f.update(gyr[i], acc[i], mag[i], dt=float(dts[i]))
    np.testing.assert_allclose(f.covariance, P[-1], rtol=1e-12, atol=0.0)


def test_a_run_without_covariance_leaves_the_prior(sim):
    gyr, acc, mag, _ = sim
    f = RobustFilter(RATE)
    f.run(gyr[:500], acc[:500], mag[:500])
    p = CovarianceParams()
    np.testing.assert_allclose(np.diag(f.covariance)[:2], p.tilt_sigma_init**2 + p.tilt_sigma_floor**2)


@pytest.mark.parametrize("name", [n for n in filters.names() if n != "robust"])
def test_classic_filters_refuse_with_a_clear_error(name):
    f = filters.create(name, RATE)
    with pytest.raises(ConfigError, match="no orientation covariance"):
        f.run(np.zeros((3, 3)), np.tile([0.0, 0.0, 9.81], (3, 1)), with_covariance=True)
    with pytest.raises(ConfigError, match="no orientation covariance"):
        _ = f.covariance


def test_bad_covariance_params():
    with pytest.raises(ValueError, match="CovarianceParams.gyro_noise"):
        CovarianceParams(gyro_noise=-1.0)
    with pytest.raises(TypeError, match="CovarianceParams"):
        RobustFilter(RATE, covariance={"gyro_noise": 0.1})


def _turning(rate_rad_s, seconds=60.0):
    """Level, turning about the vertical at a constant rate, in a constant field (ENU, µT)."""
    n = int(seconds * RATE)
    th = rate_rad_s * np.arange(n) / RATE
    m_w = np.array([0.0, 20.0, -40.0])
    c, s = np.cos(th), np.sin(th)
    # Sensor reading R_z(θ)ᵀ m_w of the world field.
    mag = np.stack([c * m_w[0] + s * m_w[1], -s * m_w[0] + c * m_w[1], np.full(n, m_w[2])], axis=1)
    gyr = np.tile([0.0, 0.0, rate_rad_s], (n, 1))
    acc = np.tile([0.0, 0.0, 9.81], (n, 1))
    return gyr, acc, mag


@pytest.mark.parametrize("w", [0.0, 1.0, 3.0])
def test_heading_variance_grows_with_the_rate_while_the_field_corrects(w):
    # The heading noise of the field grows with the rate: r_m gains 2 T_m (mag_rate_sigma |ω|)².
    # P_z's recursion is linear in its noise, so with a constant gain k (after the start-up
    # running mean) the term adds its own steady state k 2 T_m (σ_r ω)² / (ds (2 − k)).
    gyr, acc, mag = _turning(w)
    base = CovarianceParams(mag_rate_sigma=0.0)
    with_rate = CovarianceParams(mag_rate_sigma=0.01)
    _, P0 = RobustFilter(RATE, covariance=base).run(gyr, acc, mag, with_covariance=True)
    _, P1 = RobustFilter(RATE, covariance=with_rate).run(gyr, acc, mag, with_covariance=True)
    ds = 1.0 / RATE
    k = 1.0 - math.exp(-ds / RobustFilter(RATE).params.tau_mag)
    expected = k * 2.0 * with_rate.mag_correlation_time * (0.01 * w) ** 2 / (ds * (2.0 - k))
    got = P1[-1, 2, 2] - P0[-1, 2, 2]
    if w == 0.0:
        assert got == 0.0
    else:
        assert got == pytest.approx(expected, rel=0.02)
        assert P1[-1, 2, 2] > P0[-1, 2, 2]
    np.testing.assert_array_equal(P1[-1, :2, :2], P0[-1, :2, :2])  # the tilt is not affected
