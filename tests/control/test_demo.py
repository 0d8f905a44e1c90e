"""The demo end to end: real pyserial and dynamixel-sdk against the twins on ptys."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from gimbalkit.logs.mcap_log import load_mcap


def _demo(tmp_path, *extra, duration=4.0, timeout=120):
    report = tmp_path / "report.json"
    cmd = [
        sys.executable,
        "-m",
        "gimbalkit",
        "demo",
        "--duration",
        str(duration),
        "--no-live",
        "--no-realtime",
        "--report",
        str(report),
        *extra,
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "gimbalkit demo report" in r.stdout
    return json.loads(report.read_text())


def test_demo_runs_end_to_end_and_reports(tmp_path):
    log = tmp_path / "demo.mcap"
    rep = _demo(tmp_path, "--log", str(log))
    for key in (
        "cycles",
        "rate_hz",
        "deadline_misses",
        "pointing_error_rms_deg",
        "pointing_error_max_deg",
        "servo_errors",
        "imu_dropped",
    ):
        assert key in rep
    assert rep["end_reason"] == "duration" and rep["safe_state_ok"] is True
    # The chain ran (not at what rate: on a machine six times oversubscribed the loop
    # made 49 cycles of its 800 once; the rate is the demo's own figure, not this test's).
    assert rep["cycles"] > 20 and rep["imu_frames"] > 500
    assert rep["servo_commands"] > 20 and rep["imu_crc_errors"] == 0
    # Accuracy is measured by the demo itself; here only that the chain is sane (a wrong
    # sign or frame anywhere gives tens of degrees).
    assert rep["pointing_error_rms_deg"] < 3.0
    rec = load_mcap(log)
    n = len(rec.recording)
    # Samples whose mapped host time repeats one already logged are dropped on reading
    # (a Recording's times increase strictly), and said so.
    # (how many depends on the load: a causality clamp holds a time, 117 once), counted:
    repeated = [w for w in rec.recording.warnings if "repeated stamps" in w]
    n_repeated = int(repeated[0].split(": ")[-1].split()[0]) if repeated else 0
    assert n + n_repeated == rep["samples"], rec.recording.warnings
    assert rec.joint_command.shape[1] == 2


@pytest.mark.slow
@pytest.mark.parametrize("extra, bound", [((), 1.0), (("--scenario", "zenith-wrap"), 1.0)])
def test_demo_full_scenarios(tmp_path, extra, bound):
    rep = _demo(tmp_path, *extra, duration=20.0, timeout=200)
    assert rep["pointing_error_rms_deg"] < bound


@pytest.mark.slow
def test_euler_baseline_is_worse(tmp_path):
    q = _demo(tmp_path, duration=12.0, timeout=200)
    e = _demo(tmp_path, "--baseline", "euler", duration=12.0, timeout=200)
    assert e["pointing_error_rms_deg"] > 2 * q["pointing_error_rms_deg"]
