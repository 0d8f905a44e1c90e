"""gimbalkit publish (a bare source as a driver node) and gimbalkit demo --ros2, as a user runs them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

zenoh = pytest.importorskip("zenoh")

from gimbalkit.logs.recording import read_recording  # noqa: E402
from gimbalkit.ros2 import cdr, graph  # noqa: E402

MAT = Path(__file__).parents[1] / "data" / "broad_05_undisturbed_slow_rotation_with_breaks_B_excerpt.mat"


def test_publish_command_sends_the_source_samples(router, client, collector):
    rec = read_recording(MAT)
    got = collector()
    sub = client.declare_subscriber(graph.data_key(5, "/rig1/imu/data_raw", graph.IMU), got)
    mags = collector()
    msub = client.declare_subscriber(graph.data_key(5, "/rig1/imu/mag", graph.MAGNETIC_FIELD), mags)
    try:
        cmd = [sys.executable, "-m", "gimbalkit", "publish", "--source", f"log:{MAT}?speed=4"]
        cmd += ["--namespace", "/rig1", "--domain", "5", "--connect", router, "--duration", "3"]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        assert "published" in r.stderr
        items = got.wait(1)
        assert len(items) > 100
        seqs = [graph.parse_attachment(s.attachment.to_bytes())[0] for s in items]
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))  # none lost once matched
        for s, k in zip(items, seqs):
            m = cdr.decode_imu(s.payload.to_bytes())
            assert m.angular_velocity == tuple(rec.gyr[k - 1]) and m.frame_id == "imu_link"
            assert m.orientation_covariance[0] == -1.0
        m = cdr.decode_magnetic_field(mags.wait(1)[-1].payload.to_bytes())
        k = graph.parse_attachment(mags.items[-1].attachment.to_bytes())[0]
        np.testing.assert_allclose(np.array(m.magnetic_field) * 1e6, rec.mag[k - 1], rtol=1e-12)
    finally:
        sub.undeclare()
        msub.undeclare()


def test_publish_command_errors_are_one_line():
    r = subprocess.run(
        [sys.executable, "-m", "gimbalkit", "publish", "--source", "log:/nonexistent.mat", "--duration", "1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr and "nonexistent" in r.stderr
    r = subprocess.run(
        [sys.executable, "-m", "gimbalkit", "publish", "--source", "log:x.mat", "--domain", "400"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "domain" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.slow
def test_demo_publishes_the_rig_and_its_pointing_error(router, client, collector, tmp_path):
    got = {t: collector() for t in ("pointing_error", "joint_states", "tf", "imu/data")}
    types = {
        "pointing_error": graph.FLOAT64,
        "joint_states": graph.JOINT_STATE,
        "tf": graph.TF_MESSAGE,
        "imu/data": graph.IMU,
    }
    subs = [client.declare_subscriber(graph.data_key(0, f"/gimbal/{t}", types[t]), got[t]) for t in got]
    try:
        cmd = [sys.executable, "-m", "gimbalkit", "demo", "--duration", "5", "--no-live", "--no-realtime"]
        r = subprocess.run(cmd + ["--ros2", router], capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stdout + r.stderr
        errs = [cdr.decode_float64(s.payload.to_bytes()) for s in got["pointing_error"].wait(10)]
        assert len(errs) >= 10 and max(errs[-5:]) < 0.1  # rad: the demo points within a few degrees
        assert got["joint_states"].wait(1) and got["tf"].wait(1)
        q = cdr.decode_imu(got["imu/data"].wait(1)[-1].payload.to_bytes()).orientation
        assert sum(c * c for c in q) == pytest.approx(1.0, abs=1e-9)
    finally:
        for s in subs:
            s.undeclare()
