"""fit_accelerometer, still_intervals, fit_gyro_bias and allan_deviation on known truth."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalkit.calibration import (
    InsufficientCoverage,
    allan_deviation,
    fit_accelerometer,
    fit_gyro_bias,
    still_intervals,
)

from .conftest import random_rotations

G = 9.80665


def pose_stream(
    rng, n_poses, rate=100.0, hold_s=2.0, move_s=1.0, matrix=None, offset=None, noise=0.01, spread=False
):
    """Raw acc/gyr of a sensor held still in ``n_poses`` random orientations, shaken between.

    ``spread``: the 14 poses of the multi-position procedure instead (gravity towards the
    six faces and the eight corners of a cube), the cube turned at random; uniformly
    random poses may cluster and leave the offset ill-conditioned.
    """
    if spread:
        faces = np.vstack([np.eye(3), -np.eye(3)])
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) / math.sqrt(3)
        dirs = np.vstack([faces, corners])[:n_poses] @ random_rotations(rng, 1)[0].T
        up = G * dirs
    else:
        up = np.einsum("nji,j->ni", random_rotations(rng, n_poses), np.array([0.0, 0.0, G]))
    true_poses = up
    m = np.eye(3) if matrix is None else matrix
    o = np.zeros(3) if offset is None else offset
    raw_of = np.linalg.inv(m)
    acc, gyr, truth = [], [], []
    for k in range(n_poses):
        hold = int(hold_s * rate)
        a = np.tile(raw_of @ up[k] + o, (hold, 1)) + rng.normal(scale=noise, size=(hold, 3))
        acc.append(a)
        gyr.append(rng.normal(scale=0.002, size=(hold, 3)))
        truth.append(np.ones(hold, dtype=bool))
        mv = int(move_s * rate)
        t = np.arange(mv) / rate
        shake = 3.0 * np.sin(2 * math.pi * 2.0 * t)[:, None] * np.array([1.0, -0.5, 0.3])
        acc.append(np.tile(raw_of @ up[k] + o, (mv, 1)) + shake)
        gyr.append(np.tile([1.0, 0.5, -0.7], (mv, 1)))
        truth.append(np.zeros(mv, dtype=bool))
    return np.vstack(acc), np.vstack(gyr), np.concatenate(truth), true_poses


def test_still_intervals_find_the_holds():
    rng = np.random.default_rng(0)
    acc, gyr, truth, _ = pose_stream(rng, 6)
    iv = still_intervals(acc, 100.0, gyr)
    assert len(iv) == 6
    for start, stop in iv:
        assert truth[start:stop].all() and stop - start >= 100


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_recovers_offset_scale_and_misalignment(seed):
    rng = np.random.default_rng(seed)
    matrix = np.triu(rng.uniform(-0.02, 0.02, size=(3, 3))) + np.diag(rng.uniform(0.95, 1.05, size=3))
    offset = rng.uniform(-0.4, 0.4, size=3)
    acc, gyr, _, _ = pose_stream(rng, 14, matrix=matrix, offset=offset, spread=True)
    cal = fit_accelerometer(acc, rate=100.0, gyr=gyr)
    assert len(cal.poses) >= 9
    assert np.allclose(cal.offset, offset, atol=0.01)
    assert np.allclose(cal.matrix, matrix, atol=0.003)
    assert cal.residual < 0.01
    assert np.allclose(np.linalg.norm(cal.apply(cal.poses), axis=1), G, atol=0.02)


def test_too_few_poses_is_a_clear_error():
    rng = np.random.default_rng(1)
    acc, gyr, _, _ = pose_stream(rng, 5)
    with pytest.raises(InsufficientCoverage, match="found 5 distinct still poses.*need at least 9"):
        fit_accelerometer(acc, rate=100.0, gyr=gyr)


def test_same_pose_repeated_counts_once():
    rng = np.random.default_rng(2)
    one = pose_stream(np.random.default_rng(7), 1)
    acc = np.vstack([one[0]] * 12)
    gyr = np.vstack([one[1]] * 12)
    with pytest.raises(InsufficientCoverage, match="found 1 distinct"):
        fit_accelerometer(acc, rate=100.0, gyr=gyr)
    assert rng is not None


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"rate": 0.0}, "rate must be a positive"),
        ({"rate": 100.0, "gyr": np.zeros((3, 3))}, "gyr has 3 rows but acc has"),
        ({"rate": 100.0, "gravity": -1.0}, "gravity must be"),
    ],
)
def test_accel_bad_arguments_are_named(kw, match):
    with pytest.raises(ValueError, match=match):
        fit_accelerometer(np.zeros((500, 3)) + [0, 0, G], **kw)


def test_gyro_bias_constant_and_noise():
    rng = np.random.default_rng(3)
    bias = np.array([0.01, -0.02, 0.005])
    g = bias + rng.normal(scale=0.003, size=(20000, 3))
    cal = fit_gyro_bias(g, rate=200.0)
    assert np.allclose(cal.bias, bias, atol=1e-4)
    assert np.allclose(cal.noise, 0.003, rtol=0.05)
    assert np.allclose(cal.bias_at(None), bias, atol=1e-4) and np.allclose(cal.bias_at(40.0), cal.bias)


def test_gyro_bias_against_temperature():
    rng = np.random.default_rng(4)
    temp = np.linspace(20.0, 45.0, 30000)
    slope = np.array([2e-4, -1e-4, 5e-5])
    g = (
        np.array([0.01, 0.0, -0.01])
        + (temp[:, None] - 30.0) * slope
        + rng.normal(scale=0.002, size=(30000, 3))
    )
    cal = fit_gyro_bias(g, rate=100.0, temp=temp)
    assert np.allclose(cal.temp_coeffs[0], slope, atol=5e-6)
    assert np.allclose(cal.bias_at(30.0), [0.01, 0.0, -0.01], atol=1e-4)
    assert cal.bias_at(np.array([25.0, 35.0])).shape == (2, 3)
    assert np.allclose(cal.apply(g, temp).mean(axis=0), 0.0, atol=1e-4)


def test_gyro_bias_refuses_motion_and_narrow_temperature():
    rng = np.random.default_rng(5)
    g = rng.normal(scale=0.002, size=(5000, 3))
    g[1000:1500, 2] = 1.0
    with pytest.raises(ValueError, match="moved"):
        fit_gyro_bias(g, rate=100.0)
    with pytest.raises(ValueError, match="temp spans 0.50 °C"):
        fit_gyro_bias(g[:900], rate=100.0, temp=np.linspace(30.0, 30.5, 900))


def test_allan_deviation_of_white_noise_gives_its_random_walk():
    rng = np.random.default_rng(6)
    rate, sigma = 100.0, 0.01  # white rate noise: N = sigma / sqrt(rate)
    g = rng.normal(scale=sigma, size=(200000, 3))
    ad = allan_deviation(g, rate)
    assert np.allclose(ad.angle_random_walk, sigma / math.sqrt(rate), rtol=0.05)
    # slope -1/2 across the curve
    slope = np.polyfit(np.log(ad.tau[:20]), np.log(ad.adev[:20, 0]), 1)[0]
    assert abs(slope + 0.5) < 0.05
    assert ad.tau[0] == pytest.approx(0.01) and ad.adev.shape == (len(ad.tau), 3)


def test_allan_refuses_gaps():
    g = np.zeros((100, 3))
    g[5] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        allan_deviation(g, 100.0)
