"""Real-bus checks, run only with hardware: ``GIMBALKIT_I2C_URI=i2c:1/mpu6050 pytest -m hardware``.

The sensor must lie still. ``GIMBALKIT_PCA9685_URI=pca9685:1@0x40?channels=0`` adds a
servo sweep (a servo on that channel will move between −10° and +10°).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

pytestmark = pytest.mark.hardware


@pytest.mark.skipif(not os.environ.get("GIMBALKIT_I2C_URI"), reason="set GIMBALKIT_I2C_URI")
def test_real_imu_at_rest():
    from gimbalkit.devices import open_source

    with open_source(os.environ["GIMBALKIT_I2C_URI"]) as src:
        samples = []
        while len(samples) < 100:
            samples += src.read(timeout=1.0)
    acc = np.array([s.acc for s in samples])
    gyr = np.array([s.gyr for s in samples])
    assert abs(np.linalg.norm(acc.mean(axis=0)) - 9.81) < 0.5  # gravity, m/s²
    assert np.all(np.abs(gyr.mean(axis=0)) < 0.1)  # still, rad/s
    print(src.info, src.counters)


@pytest.mark.skipif(not os.environ.get("GIMBALKIT_PCA9685_URI"), reason="set GIMBALKIT_PCA9685_URI")
def test_real_pca9685_sweep():
    import time

    from gimbalkit.devices import open_sink

    with open_sink(os.environ["GIMBALKIT_PCA9685_URI"]) as joints:
        n = len(joints.names)
        for angle in np.radians([-10, 0, 10, 0]):
            joints.write(np.full(n, angle))
            time.sleep(0.5)
        assert np.allclose(joints.read(), 0.0)
