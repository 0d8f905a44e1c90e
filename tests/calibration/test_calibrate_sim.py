"""``gimbalkit calibrate`` end to end: the simulated serial IMU on a pseudo-terminal with a known
distortion (``python -m gimbalsim serial-imu``), the real pyserial stack, the command in its own
process; the written file recovers the distortion within the noise-limited tolerances below.

Tolerances: the sim's magnetometer is quantised at 0.15 µT and its accelerometer carries
400 µg/√Hz of noise at 100 Hz (about 0.03 m/s² per sample), so over a 50 s dance the hard
iron comes back within 0.5 µT, the soft-iron shape within 1 %, the accelerometer offset
within 0.02 m/s² and its matrix within 0.5 %; the gyro's bias within 0.01 °/s (its LSB is
0.06 °/s, dithered by noise and the warm-up) and its temperature slope, over a 22 °C
warm-up, within 8 % (over 200 simulated recordings of this kind the worst was 4.7 %).
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from gimbalkit import calibration

pytestmark = pytest.mark.slow

SOFT = np.array([[1.10, 0.03, 0.0], [0.03, 0.95, -0.02], [0.0, -0.02, 1.0]])
HARD = np.array([20.0, -10.0, 5.0])
ACC_M = np.array([[1.02, 0.01, -0.005], [0.0, 0.98, 0.008], [0.0, 0.0, 1.01]])
ACC_O = np.array([0.3, -0.2, 0.15])
GYRO_BIAS_DPS = np.array([0.5, -0.3, 0.2])
GYRO_COEFF_DPS_C = np.array([0.02, 0.01, -0.01])


@pytest.fixture
def serial_imu(gimbalsim_child):
    """``serial_imu(*args)``: start ``python -m gimbalsim serial-imu ARGS``, return its port."""

    def start(*args):
        return gimbalsim_child("serial-imu", "--rate", "100", *args)

    return start


def _calibrate(kind, port, out, duration):
    r = subprocess.run(
        [sys.executable, "-m", "gimbalkit", "calibrate", kind, "--source", f"serial:{port}"]
        + ["--out", str(out), "--duration", str(duration)],
        capture_output=True,
        text=True,
        timeout=duration + 120,
    )
    assert "Traceback" not in r.stderr
    return r


def test_mag_recovers_hard_and_soft_iron(serial_imu, tmp_path):
    soft6 = ",".join(str(v) for v in (*np.diag(SOFT), SOFT[0, 1], SOFT[0, 2], SOFT[1, 2]))
    port = serial_imu("--mag", "--motion", "tumble", "--mag-hard-iron", "20,-10,5", "--mag-soft-iron", soft6)
    out = tmp_path / "cal.toml"
    r = _calibrate("mag", port, out, 50)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "coverage" in r.stdout and "verdict        GOOD" in r.stdout
    cal = calibration.load(out)
    assert cal.chip == "MPU-6050" and cal.source == f"serial:{port}"
    np.testing.assert_allclose(cal.mag.hard_iron, HARD, atol=0.5)
    p = cal.mag.soft_iron @ SOFT
    assert np.max(np.abs(p / np.mean(np.diag(p)) - np.eye(3))) < 0.01
    assert cal.mag.coverage >= 0.85


def test_accel_recovers_offset_and_matrix(serial_imu, tmp_path):
    port = serial_imu(
        "--motion",
        "tumble",
        "--acc-offset",
        "0.3,-0.2,0.15",
        "--acc-matrix",
        ",".join(map(str, ACC_M.ravel())),
    )
    out = tmp_path / "cal.toml"
    # 56 s: the dance loops forwards then backwards from the simulator's start, so a late
    # start (a busy machine) still sees at least 12 of its 15 poses.
    r = _calibrate("accel", port, out, 56)
    assert r.returncode == 0, r.stdout + r.stderr
    cal = calibration.load(out)
    np.testing.assert_allclose(cal.accel.offset, ACC_O, atol=0.02)
    np.testing.assert_allclose(cal.accel.matrix @ ACC_M, np.eye(3), atol=0.005)


def test_gyro_recovers_bias_against_temperature(serial_imu, tmp_path):
    port = serial_imu(
        "--motion", "still", "--gyro-bias", "0.5,-0.3,0.2", "--gyro-temp-coeff", "0.02,0.01,-0.01",
        "--temp", "20", "--temp-rise", "1.5",
    )  # fmt: skip
    out = tmp_path / "cal.toml"
    r = _calibrate("gyro", port, out, 15)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "angle RW" in r.stdout
    g = calibration.load(out).gyro
    assert g.temp_ref is not None
    truth = GYRO_BIAS_DPS + GYRO_COEFF_DPS_C * (g.temp_ref - 25.0)
    np.testing.assert_allclose(np.degrees(g.bias), truth, atol=0.01)
    np.testing.assert_allclose(np.degrees(g.temp_coeffs[0]), GYRO_COEFF_DPS_C, rtol=0.08)


def test_a_missing_port_is_an_error_not_a_traceback(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "gimbalkit", "calibrate", "gyro", "--source", "serial:/dev/nonexistent-tty"]
        + ["--out", str(tmp_path / "c.toml")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "error" in r.stderr and "Traceback" not in r.stderr
