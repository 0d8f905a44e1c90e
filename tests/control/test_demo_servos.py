"""``gimbalkit demo --servos`` and ``--servo-model``: the rig on hobby servos and on ideal
servos, end to end (real PCA9685 driver on the fake SMBus; real dynamixel-sdk on the pty)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


def _demo(tmp_path, *extra, duration=4.0):
    report = tmp_path / "report.json"
    cmd = [sys.executable, "-m", "gimbalkit", "demo", "--duration", str(duration), "--no-live"]
    cmd += ["--no-realtime", "--report", str(report), *extra]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads(report.read_text())


@pytest.mark.slow
def test_demo_on_hobby_servos_reports_its_servos(tmp_path):
    rep = _demo(tmp_path, "--servos", "hobby")
    assert rep["servos"] == "hobby" and rep["servo_model"] == "realistic"
    assert rep["servo_part"] == "mg996r" and rep["latency_compensation_ms"] > 10.0
    assert rep["servo_commands"] > 100 and rep["safe_state_ok"] is True
    # Sanity only (a wrong sign or frame gives tens of degrees); the figures are the
    # benchmark's.
    assert rep["pointing_error_rms_deg"] < 3.0 and rep["vibration_range_deg"] is not None


@pytest.mark.slow
def test_demo_ideal_servo_model_is_recorded(tmp_path):
    rep = _demo(tmp_path, "--servo-model", "ideal")
    assert rep["servo_model"] == "ideal" and rep["servos"] == "dynamixel"
    assert rep["rate_feedforward_lead_ms"] == [0.0, 0.0]
    assert rep["pointing_error_rms_deg"] < 3.0
