"""Calibration files: round trip, the BNO055 profile, and errors naming file and key."""

from __future__ import annotations

import numpy as np
import pytest

from gimbalkit.calibration import (
    AccelCalibration,
    CalibrationFile,
    GyroCalibration,
    MagCalibration,
    load,
    save,
)
from gimbalkit.errors import ConfigError

UNIT = "soft_iron = [[1,0,0],[0,1,0],[0,0,1]]\n"


def full() -> CalibrationFile:
    soft = np.array([[1.05, 0.02, -0.01], [0.02, 0.97, 0.03], [-0.01, 0.03, 0.99]])
    return CalibrationFile(
        chip="MPU-9250",
        source="i2c:1/mpu9250@0x68",
        mag=MagCalibration(
            np.array([12.5, -3.25, 40.0]),
            soft,
            48.2,
            coverage=0.91,
            residual_pct=0.7,
            samples=3000,
            dip_deg=63.5,
        ),
        accel=AccelCalibration(
            np.array([0.1, -0.05, 0.2]), np.triu(np.full((3, 3), 0.01)) + np.eye(3), residual=0.004
        ),
        gyro=GyroCalibration(
            np.array([0.01, -0.02, 0.003]),
            temp_ref=31.0,
            temp_coeffs=np.array([[1e-4, -2e-4, 3e-5]]),
            samples=10000,
        ),
        bno055_offsets=bytes(range(22)),
    )


def test_round_trip_keeps_every_number(tmp_path):
    path = save(tmp_path / "cal.toml", full())
    back = load(path)
    ref = full()
    assert back.chip == ref.chip and back.source == ref.source and back.created.endswith("Z")
    assert np.array_equal(back.mag.hard_iron, ref.mag.hard_iron)
    assert np.array_equal(back.mag.soft_iron, ref.mag.soft_iron)
    assert back.mag.field_uT == ref.mag.field_uT and back.mag.dip_deg == 63.5
    assert np.array_equal(back.accel.matrix, ref.accel.matrix)
    assert np.array_equal(back.gyro.temp_coeffs, ref.gyro.temp_coeffs) and back.gyro.temp_ref == 31.0
    assert back.bno055_offsets == bytes(range(22))
    raw = np.array([[10.0, 20.0, 30.0]])
    assert np.array_equal(back.apply(mag=raw)[2], ref.mag.apply(raw))


def test_partial_file_passes_other_sensors_through(tmp_path):
    cal = CalibrationFile(gyro=GyroCalibration(np.array([0.1, 0.0, 0.0])))
    back = load(save(tmp_path / "g.toml", cal))
    assert back.mag is None and back.accel is None and back.gyro.temp_ref is None
    g, a, m = back.apply(gyr=np.zeros(3), acc=np.ones(3), mag=np.ones(3))
    assert (
        np.array_equal(g, [-0.1, 0.0, 0.0])
        and np.array_equal(a, np.ones(3))
        and np.array_equal(m, np.ones(3))
    )


@pytest.mark.parametrize(
    "text, match",
    [
        ("format = 2\n", "format: must be 1"),
        (
            "format = 1\n[magnetometer]\nhard_iron_uT = [1, 2]\n" + UNIT + "field_uT = 50\n",
            r"magnetometer.hard_iron_uT: must have shape \(3,\)",
        ),
        (
            "format = 1\n[magnetometer]\nhard_iron_uT = [1, 2, 3]\n"
            "soft_iron = [[1,1,0],[0,1,0],[0,0,1]]\nfield_uT = 50\n",
            "magnetometer.soft_iron: must be symmetric positive definite",
        ),
        ("format = 1\n[bno055]\noffsets = [1, 2]\n", "bno055.offsets: must be 22 integers"),
        ("format = 1\n[magnetomter]\n", "magnetomter: unknown table"),
        ("format = 1\n[gyroscope]\nbias_rad_s = ['a', 0, 0]\n", "gyroscope.bias_rad_s: must be numbers"),
        ("format = = 1\n", "not valid TOML"),
    ],
)
def test_bad_files_name_file_and_key(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match) as err:
        load(path)
    assert str(path) in str(err.value)


def test_missing_and_non_utf8_files(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load(tmp_path / "nope.toml")
    p = tmp_path / "latin1.toml"
    p.write_bytes(b"format = 1\n# \xe9\n")
    with pytest.raises(ConfigError, match="not UTF-8"):
        load(p)
