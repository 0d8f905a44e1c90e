"""Fixtures for the filter, scoring and replay tests."""

from __future__ import annotations

from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[1] / "data"
#: The committed BROAD excerpt (see tests/data/README.md for its citation and licence).
EXCERPT = DATA / "broad_05_undisturbed_slow_rotation_with_breaks_B_excerpt.mat"


@pytest.fixture
def excerpt() -> Path:
    return EXCERPT


@pytest.fixture(scope="session")
def sim_run():
    """60 s of smooth random motion with rests at 200 Hz, through a typical MEMS IMU.

    Returns (truth Trajectory, ImuSamples); shared by every tracking test so it is
    generated once.
    """
    from gimbalsim.imu_model import ImuModel
    from gimbalsim.motion import random_motion

    truth = random_motion(60.0, rate=200.0, seed=3, rms_rate=1.0, max_frequency=0.8)
    meas = ImuModel.typical_mems(seed=11).measure(truth)
    return truth, meas


@pytest.fixture(scope="session")
def ideal_run():
    """20 s of random motion at 1 kHz read by an ideal IMU (no sensor errors).

    1 kHz because a causal filter that integrates the rate sampled at the end of each
    step lags the truth by about half a step times the change in rate (0.2° at 200 Hz
    for this motion); at 1 kHz that discretisation error is 0.04°.
    """
    from gimbalsim.motion import random_motion

    return random_motion(20.0, rate=1000.0, seed=5, rms_rate=1.0, max_frequency=0.8)
