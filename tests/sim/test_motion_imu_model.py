"""gimbalsim.imu_model: each error term has the statistics its parameters say."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gimbalsim.imu_model import ImuModel, SensorErrors
from gimbalsim.motion import Rest, random_motion, scripted_motion


@pytest.fixture(scope="module")
def still():
    """60 s at rest, 200 Hz, level."""
    return scripted_motion([Rest(60.0)], rate=200.0)


def test_ideal_model_reproduces_the_truth(still):
    m = ImuModel().measure(still)
    np.testing.assert_array_equal(m.gyr, still.gyr)
    np.testing.assert_array_equal(m.acc, still.acc)
    np.testing.assert_array_equal(m.t, still.t)


def test_white_noise_std_follows_the_density(still):
    density = 0.01  # unit/√Hz
    m = ImuModel(gyr=SensorErrors(noise_density=density), seed=1).measure(still)
    expect = density * math.sqrt(still.rate)
    np.testing.assert_allclose(np.std(m.gyr, axis=0), expect, rtol=0.05)
    np.testing.assert_allclose(np.mean(m.gyr, axis=0), 0.0, atol=4 * expect / math.sqrt(len(still)))


def test_constant_bias_and_bias_random_walk(still):
    m = ImuModel(gyr=SensorErrors(bias=(0.01, -0.02, 0.03)), seed=2).measure(still)
    np.testing.assert_allclose(m.gyr, np.tile([0.01, -0.02, 0.03], (len(still), 1)), atol=1e-15)
    np.testing.assert_allclose(m.gyr_bias[-1], [0.01, -0.02, 0.03])
    # random walk: the bias after T seconds has std K·√T (check over many axes/seeds)
    k = 0.001
    ends = np.concatenate(
        [
            ImuModel(gyr=SensorErrors(bias_random_walk=k), seed=s).measure(still).gyr_bias[-1]
            for s in range(40)
        ]
    )
    assert np.std(ends) == pytest.approx(k * math.sqrt(60.0), rel=0.25)
    # and the reading carries that bias
    m = ImuModel(gyr=SensorErrors(bias_random_walk=k), seed=5).measure(still)
    np.testing.assert_allclose(m.gyr, m.gyr_bias, atol=1e-15)


def test_scale_and_misalignment(still):
    mis = np.array([[0, 0.01, 0], [0, 0, 0], [0.02, 0, 0]])
    m = ImuModel(acc=SensorErrors(scale=(0.0, 0.0, 0.01), misalignment=mis)).measure(still)
    # level: truth (0, 0, g); z reads 1 % high; x picks up nothing from z (m[0,2] = 0)
    np.testing.assert_allclose(m.acc[0], [0.0, 0.0, 9.81 * 1.01], atol=1e-12)
    s = SensorErrors(scale=(0.01, 0, 0), misalignment=mis)
    np.testing.assert_allclose(s.matrix(), np.diag([1.01, 1, 1]) @ (np.eye(3) + mis))


def test_quantisation_and_saturation():
    tr = random_motion(10.0, 200.0, seed=1, rms_rate=3.0)
    lsb = math.radians(0.1)
    full = 2.0
    m = ImuModel(gyr=SensorErrors(resolution=lsb, full_scale=full)).measure(tr)
    np.testing.assert_allclose(m.gyr / lsb, np.round(m.gyr / lsb), atol=1e-9)
    assert np.max(np.abs(m.gyr)) <= full + lsb / 2
    assert np.any(np.abs(tr.gyr) > full)  # the truth does exceed the range
    ok = np.abs(tr.gyr) < full - lsb
    assert np.max(np.abs(m.gyr[ok] - tr.gyr[ok])) <= lsb / 2 + 1e-12


def test_sample_time_jitter():
    tr = random_motion(10.0, 200.0, seed=1)
    m = ImuModel(jitter=1e-4, seed=3).measure(tr)
    dev = m.t - tr.t
    assert np.std(dev) == pytest.approx(1e-4, rel=0.1)
    assert np.all(np.diff(m.t) > 0)
    # values are the truth at the jittered instants (interpolated), not at the grid
    k = 500
    slope = (tr.gyr[k + 1] - tr.gyr[k - 1]) / (2 / tr.rate)
    np.testing.assert_allclose(m.gyr[k], tr.gyr[k] + slope * dev[k], atol=1e-4)


def test_typical_mems_preset_and_validation():
    tr = random_motion(5.0, 100.0, seed=1)
    m = ImuModel.typical_mems(seed=1).measure(tr)
    assert m.gyr.shape == (500, 3) and np.all(np.isfinite(m.mag))
    np.testing.assert_allclose(m.gyr_bias[0], (0.01, -0.008, 0.005))
    with pytest.raises(ValueError, match="misalignment"):
        SensorErrors(misalignment=np.eye(2))
    with pytest.raises(ValueError, match="non-negative"):
        SensorErrors(noise_density=-1.0)
    with pytest.raises(ValueError, match="jitter"):
        ImuModel(jitter=-1.0).measure(tr)
