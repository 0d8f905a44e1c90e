"""``gimbalkit view`` and ``--view`` as a user runs them (the real command in a subprocess)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from mcap.reader import make_reader

from gimbalkit.view import channels as ch
from gimbalkit.view.layout import layout_json, shipped_layout


def gimbalkit(*args: str, timeout: float = 180.0):
    return subprocess.run(
        [sys.executable, "-m", "gimbalkit", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )


def test_shipped_layout_is_the_built_one():
    assert shipped_layout() == layout_json()
    doc = json.loads(shipped_layout())
    text = json.dumps(doc)
    for panel in ("ThreeDee", "Plot", "Log", "StateTransitions"):
        assert f'"panelType": "{panel}"' in text
    for topic in (ch.TOPIC_EVENTS, ch.TOPIC_ORIENTATION, ch.TOPIC_JOINTS, ch.TOPIC_SCENE, ch.TOPIC_LOOP):
        assert topic in text


def test_view_layout_writes_the_file(tmp_path):
    r = gimbalkit("view", "--layout", str(tmp_path / "fox.json"))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "fox.json").read_text() == shipped_layout()
    r = gimbalkit("view", "--layout", str(tmp_path))
    assert r.returncode == 0 and (tmp_path / "gimbalkit-layout.json").is_file()


def test_view_errors_are_one_line(tmp_path):
    r = gimbalkit("view", "--layout", str(tmp_path / "missing" / "fox.json"))
    assert r.returncode == 2
    assert "does not exist" in r.stderr and "Traceback" not in r.stderr
    r = gimbalkit("view")
    assert r.returncode == 2 and "--layout" in r.stderr


def test_view_channels_lists_every_topic():
    r = gimbalkit("view", "--channels")
    assert r.returncode == 0
    for topic in ch.TOPICS:
        assert topic in r.stdout


def _csv_log(path, seconds=2.0, rate=200.0):
    from gimbalkit.logs.csv_log import write_csv

    n = int(seconds * rate)
    t = 100.0 + np.arange(n) / rate
    rng = np.random.default_rng(4)
    gyr = 0.2 * np.sin(np.outer(t, [1.0, 0.7, 0.3])) + 0.001 * rng.standard_normal((n, 3))
    acc = np.tile([0.0, 0.0, 9.81], (n, 1)) + 0.02 * rng.standard_normal((n, 3))
    mag = np.tile([20.0, 0.0, -40.0], (n, 1))
    write_csv(path, t, gyr, acc, mag, rate=rate)
    return n


def test_replay_view_max_speed_gives_the_same_estimate(tmp_path):
    log = tmp_path / "log.csv"
    _csv_log(log)
    plain = gimbalkit("replay", str(log), "--out", str(tmp_path / "a.csv"), "--no-progress")
    assert plain.returncode == 0, plain.stderr
    viewed = gimbalkit(
        "replay", str(log), "--out", str(tmp_path / "b.csv"), "--view", "127.0.0.1:0", "--speed", "max"
    )
    assert viewed.returncode == 0, viewed.stderr
    assert re.search(r"live view: ws://127\.0\.0\.1:\d+", viewed.stderr)
    a = np.loadtxt(tmp_path / "a.csv", delimiter=",", skiprows=2)
    b = np.loadtxt(tmp_path / "b.csv", delimiter=",", skiprows=2)
    np.testing.assert_allclose(b, a, atol=1e-8)


def test_replay_bad_speed_is_a_usage_error(tmp_path):
    log = tmp_path / "log.csv"
    _csv_log(log, seconds=0.2)
    r = gimbalkit("replay", str(log), "--view", "127.0.0.1:0", "--speed", "fast")
    assert r.returncode == 2
    assert "--speed" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.slow
def test_demo_view_streams_and_records_the_same_channels(tmp_path):
    report = tmp_path / "r.json"
    log = tmp_path / "d.mcap"
    r = gimbalkit(
        "demo",
        "--duration",
        "3",
        "--no-live",
        "--view",
        "127.0.0.1:0",
        "--log",
        str(log),
        "--report",
        str(report),
    )
    assert r.returncode in (0, 1), r.stderr  # 1: a deadline verdict on a loaded machine
    rep = json.loads(report.read_text())
    view = rep["view"]
    assert view["errors"] == 0
    assert set(view["published"]) == set(ch.TOPICS)
    recorded: dict[str, int] = {}
    with open(tmp_path / "d.view.mcap", "rb") as fh:
        for _, channel, _ in make_reader(fh).iter_messages():
            recorded[channel.topic] = recorded.get(channel.topic, 0) + 1
    assert recorded == {t: n for t, n in view["published"].items() if n}
    assert recorded[ch.TOPIC_CAMERA_TRUE] > 0 and recorded[ch.TOPIC_POINTING_ERROR] > 0
    with open(tmp_path / "d.view.mcap", "rb") as fh:
        joints = [
            json.loads(m.data) for _, c, m in make_reader(fh).iter_messages() if c.topic == ch.TOPIC_JOINTS
        ]
    # The servos' read-back follows the command (the simulated XL430s move; 0.088° ticks).
    follow = [j for j in joints if "present_deg" in j and "command_deg" in j]
    assert follow
    lag = [abs(j["present_deg"]["pan"] - j["command_deg"]["pan"]) for j in follow]
    assert float(np.median(lag)) < 5.0
    assert log.is_file()  # the rig's own log is untouched beside it


@pytest.fixture
def serial_twin(gimbalsim_child):
    """``python -m gimbalsim serial-imu`` on a pseudo-terminal; its path."""
    return gimbalsim_child("serial-imu", "--protocol", "bridge", "--rate", "200")


@pytest.mark.slow
def test_record_view_writes_the_view_log_beside_the_output(serial_twin, tmp_path):
    out = tmp_path / "rec.mcap"
    r = gimbalkit(
        "record", "--source", f"serial:{serial_twin}", "--out", str(out), "--duration", "1", "--view", ":0"
    )
    assert r.returncode == 0, r.stderr
    assert re.search(r"live view: ws://127\.0\.0\.1:\d+", r.stderr)
    topics = set()
    with open(tmp_path / "rec.view.mcap", "rb") as fh:
        for _, channel, _ in make_reader(fh).iter_messages():
            topics.add(channel.topic)
    # An IMU alone: its samples, the estimate and its flags, the world -> imu_link transform.
    assert {
        ch.TOPIC_IMU_RAW,
        ch.TOPIC_IMU_CALIBRATED,
        ch.TOPIC_ORIENTATION,
        ch.TOPIC_FILTER,
        ch.TOPIC_TF,
    } <= topics
    assert ch.TOPIC_JOINTS not in topics


@pytest.mark.slow
def test_run_view_records_commands_against_present_positions(tmp_path, twin_rig):
    cfg = twin_rig()
    log = tmp_path / "run.mcap"
    r = gimbalkit(
        "run", "--config", str(cfg), "--duration", "2", "--no-live", "--log", str(log), "--view", ":0"
    )
    assert r.returncode == 0, r.stderr
    joints, frames = [], set()
    with open(tmp_path / "run.view.mcap", "rb") as fh:
        for _, channel, message in make_reader(fh).iter_messages():
            if channel.topic == ch.TOPIC_JOINTS:
                joints.append(json.loads(message.data))
            elif channel.topic == ch.TOPIC_TF:
                frames.add("tf")
    assert frames and log.is_file()
    present = [j for j in joints if "present_deg" in j and "command_deg" in j]
    assert present, "no joint message carried the servos' read-back"
