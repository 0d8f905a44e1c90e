"""``gimbalkit run`` on the twins: the simulators as separate processes, as real devices are."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time


def test_run_for_a_duration(tmp_path, twin_rig):
    cfg = twin_rig(safe_state="torque-off")
    rep = tmp_path / "rep.json"
    log = tmp_path / "run.mcap"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "gimbalkit",
            "run",
            "--config",
            str(cfg),
            "--duration",
            "1.5",
            "--no-live",
            "--report",
            str(rep),
            "--log",
            str(log),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    report = json.loads(rep.read_text())
    assert report["end_reason"] == "duration" and report["safe_state_ok"]
    # Commands reached the servos without an error. How many depends on the scheduler (a
    # count over 100 in the 1.5 s failed once at load 5): the writer takes the newest of
    # the loop's commands, one per cycle at most, and counts those it replaced.
    assert report["servo_commands"] >= 1 and report["servo_errors"] == 0
    assert report["servo_commands"] + report["servo_overwritten"] <= report["cycles"]
    assert log.stat().st_size > 1000


def test_ctrl_c_leaves_the_rig_safe(tmp_path, twin_rig):
    cfg = twin_rig(safe_state="hold")
    rep = tmp_path / "rep.json"
    p = subprocess.Popen(
        [sys.executable, "-m", "gimbalkit", "run", "--config", str(cfg), "--no-live", "--report", str(rep)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60
    # Wait until the loop is cycling (its first status line), then press Ctrl-C; what the
    # run said before is kept for the failure message.
    said = []
    while time.monotonic() < deadline:
        line = p.stderr.readline()
        said.append(line)
        if "rate=" in line or not line:
            break
    assert "rate=" in said[-1], "".join(said)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=30)
    err = "".join(said) + err
    assert p.returncode == 130, out + err
    report = json.loads(rep.read_text())
    assert report["end_reason"] == "interrupted" and report["safe_state_ok"] is True, (report, err)


def test_bad_config_names_the_key(tmp_path):
    cfg = tmp_path / "rig.toml"
    cfg.write_text('[source]\nuri = "serial:/dev/null"\n[servos]\nuri = "servo:x"\n')
    r = subprocess.run(
        [sys.executable, "-m", "gimbalkit", "run", "--config", str(cfg)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "servos.uri" in r.stderr and "dynamixel" in r.stderr
