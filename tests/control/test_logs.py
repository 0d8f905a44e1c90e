"""MCAP and CSV logs: round trips, ROS 2 schemas, truncated-log replay, the log: source."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from gimbalkit.devices import open_source
from gimbalkit.devices.sample import Sample
from gimbalkit.logs.csv_log import read_csv, read_estimates, write_csv
from gimbalkit.logs.mcap_log import MSGDEFS, McapRecorder, load_mcap
from gimbalkit.logs.recording import RecordingError, read_recording


def _samples(n, rate=200.0, mag=True):
    rng = np.random.default_rng(1)
    for i in range(n):
        yield Sample(
            t=50.0 + i / rate,
            gyr=rng.normal(0, 0.1, 3),
            acc=np.array([0.1, 0.2, 9.8]),
            mag=np.array([20.0, 1.0 * i, -40.0]) if mag else None,
            seq=i,
        )


def _record(path, n=2000, mag=True):
    ss = list(_samples(n, mag=mag))
    with McapRecorder(path, metadata={"rate_hz": 200.0, "source": "test"}) as rec:
        for s in ss:
            rec.record_sample(s)
            rec.record_orientation(s.t, (1.0, 0.0, 0.0, 0.0))
            rec.record_joints(s.t, ("pan", "tilt"), (0.1, -0.2))
        rec.record_joints(ss[-1].t, ("pan", "tilt"), (0.11, -0.19), measured=True)
    return ss


def test_mcap_round_trip(tmp_path):
    path = tmp_path / "run.mcap"
    ss = _record(path)
    log = load_mcap(path)
    rec = log.recording
    assert len(rec) == len(ss) and not log.truncated
    assert np.allclose(rec.t, [s.t for s in ss], atol=1e-9)
    assert np.allclose(rec.gyr, [s.gyr for s in ss])
    assert np.allclose(rec.mag, [s.mag for s in ss])  # µT -> tesla -> µT
    assert rec.rate == pytest.approx(200.0)
    assert log.orientation.shape == (len(ss), 4) and log.joint_names == ("pan", "tilt")
    assert np.allclose(log.joint_command[-1], (0.1, -0.2))
    assert log.metadata["source"] == "test"
    # read_recording dispatches on the suffix.
    assert len(read_recording(path)) == len(ss)


def test_mcap_carries_ros2_schemas(tmp_path):
    from mcap.reader import make_reader

    path = tmp_path / "run.mcap"
    _record(path, n=50)
    with path.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    schemas = {s.name: s for s in summary.schemas.values()}
    assert set(schemas) == set(MSGDEFS)
    assert all(s.encoding == "ros2msg" for s in schemas.values())
    topics = {c.topic: c for c in summary.channels.values()}
    assert {"/imu", "/imu/mag", "/orientation", "/joint_command", "/joint_states"} <= set(topics)
    assert all(c.message_encoding == "cdr" for c in topics.values())
    assert "MSG: std_msgs/Header" in schemas["sensor_msgs/msg/Imu"].data.decode()


def test_truncated_mcap_replays_up_to_the_cut(tmp_path):
    path = tmp_path / "run.mcap"
    ss = _record(path, n=4000)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        rec = read_recording(cut)
    assert any("truncated" in str(x.message) for x in w)
    assert "truncated" in rec.warnings[0]
    assert 1000 < len(rec) < len(ss)
    assert np.allclose(rec.gyr, [s.gyr for s in ss[: len(rec)]])  # a prefix, intact
    with pytest.raises(RecordingError, match="no sensor_msgs/msg/Imu"):
        (tmp_path / "tiny.mcap").write_bytes(data[:40])
        read_recording(tmp_path / "tiny.mcap")


def test_recording_never_blocks_when_the_queue_is_full(tmp_path):
    rec = McapRecorder(tmp_path / "q.mcap", max_queue=10)
    rec._thread = object()  # pretend a writer exists but never drains (a stalled disk)
    for s in _samples(100):
        rec.record_sample(s)
    assert rec.dropped == 90
    rec._thread = None
    rec.close()


def test_csv_round_trip_and_layout(tmp_path):
    n = 300
    t = np.arange(n) / 100.0
    gyr = np.random.default_rng(2).normal(size=(n, 3))
    acc = np.tile([0, 0, 9.81], (n, 1))
    ref = np.tile([1.0, 0, 0, 0], (n, 1))
    est = np.tile([0.0, 1, 0, 0], (n, 1))
    path = tmp_path / "log.csv"
    write_csv(path, t, gyr, acc, ref_quat=ref, est_quat=est, rate=100.0, comment="hello")
    head = path.read_text().splitlines()[:4]
    assert head == [
        "# hello",
        "# rate_hz=100",
        "# t_start_s=0",
        "t,gx,gy,gz,ax,ay,az,ref_qw,ref_qx,ref_qy,ref_qz,est_qw,est_qx,est_qy,est_qz",
    ]
    rec = read_csv(path)
    assert np.allclose(rec.gyr, gyr) and rec.mag is None and rec.rate == 100.0
    assert np.allclose(rec.ref_quat, ref)
    assert np.allclose(read_estimates(path), est)


def test_csv_errors_and_cut(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("t,gx,gy\n0,1,2\n")
    with pytest.raises(RecordingError, match="header lacks column.*gz"):
        read_csv(p)
    p.write_text("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n0.01,0,zero,0,0,0,9.8\n0.02,0,0,0,0,0,9.8\n")
    with pytest.raises(RecordingError, match=r"line 3, column 'gy': 'zero'"):
        read_csv(p)
    p.write_text("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n0.01,0,0,0,0,0,9.8\n0.02,0,0,0")
    rec = read_csv(p)
    assert len(rec) == 2 and "cut mid-write" in rec.warnings[0]
    p.write_text("t,gx,gy,gz,ax,ay,az,movement\n0,0,0,0,0,0,9.8,1\n0.01,0,0,0,0,0,9.8,0.5\n")
    with pytest.raises(RecordingError, match=r"'movement' must be 0 or 1; data row 2"):
        read_csv(p)


def test_log_source_replays_at_rate_and_as_fast_as_possible(tmp_path):
    path = tmp_path / "run.mcap"
    _record(path, n=400, mag=False)
    src = open_source(f"log:{path}?speed=max")
    with src:
        got = []
        while True:
            try:
                got += src.read(timeout=0)
            except EOFError:
                break
    assert len(got) == 400 and got[0].mag is None

    from gimbalkit.logs.log_source import LogSource

    now = [0.0]
    with LogSource(path, speed=2.0, clock=lambda: now[0]) as src:
        first = src.read(timeout=0)
        now[0] = 0.5  # 0.5 s at 2x = 1 s of log = 200 more samples
        second = src.read(timeout=0)
    assert len(first) == 1 and len(second) == 200
    assert second[-1].t - first[0].t == pytest.approx(1.0)
    with pytest.raises(ValueError, match="speed"):
        open_source(f"log:{path}?speed=fast")
    assert not math.isnan(got[-1].t)
