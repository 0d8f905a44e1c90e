"""The MCAP log carries the filter's orientation covariance on ``/imu/data``
(``sensor_msgs/msg/Imu``), read back by rosbags as the independent codec; gimbalkit's own
reader still replays only ``/imu`` as samples."""

from __future__ import annotations

import numpy as np
import pytest

from gimbalkit.devices.sample import Sample
from gimbalkit.filters.robust import RobustFilter
from gimbalkit.logs.mcap_log import TOPIC_IMU, TOPIC_ORIENTATION_IMU, McapRecorder, read_mcap
from gimbalkit.logs.recording import RecordingError

rosbags_highlevel = pytest.importorskip("rosbags.highlevel")
rosbags_typesys = pytest.importorskip("rosbags.typesys")

RATE = 200.0


def test_orientation_covariance_round_trips_through_rosbags(tmp_path):
    rng = np.random.default_rng(2)
    f = RobustFilter(RATE)
    path = tmp_path / "cov.mcap"
    want = []
    with McapRecorder(path) as rec:
        for i in range(400):
            s = Sample(
                t=10.0 + i / RATE, gyr=rng.normal(0, 0.05, 3), acc=np.array([0.2, -0.1, 9.8]), mag=None, seq=i
            )
            q = f.update(s.gyr, s.acc, None)
            rec.record_sample(s)
            rec.record_orientation(s.t, q, f.covariance)
            want.append((q, f.covariance))
    ts = rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_JAZZY)
    got = []
    with rosbags_highlevel.AnyReader([path], default_typestore=ts) as reader:
        conns = [c for c in reader.connections if c.topic == TOPIC_ORIENTATION_IMU]
        assert [c.msgtype for c in conns] == ["sensor_msgs/msg/Imu"]
        for conn, _t, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, conn.msgtype)
            o = m.orientation
            got.append(((o.w, o.x, o.y, o.z), np.asarray(m.orientation_covariance).reshape(3, 3)))
            assert m.angular_velocity_covariance[0] == -1.0  # the rates are on /imu
    assert len(got) == len(want)
    for (q, cov), (gq, gcov) in zip(want, got):
        np.testing.assert_array_equal(gq, q)
        np.testing.assert_array_equal(gcov, cov)
    # gimbalkit's reader: the samples are /imu's only, not the estimates on /imu/data.
    r = read_mcap(path)
    assert len(r) == 400
    assert TOPIC_IMU != TOPIC_ORIENTATION_IMU


def test_without_covariance_no_imu_data_topic(tmp_path):
    path = tmp_path / "plain.mcap"
    with McapRecorder(path) as rec:
        s = Sample(t=1.0, gyr=np.zeros(3), acc=np.array([0.0, 0.0, 9.8]), mag=None, seq=0)
        rec.record_sample(s)
        rec.record_orientation(s.t, (1.0, 0.0, 0.0, 0.0))
    ts = rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_JAZZY)
    with rosbags_highlevel.AnyReader([path], default_typestore=ts) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts.get(TOPIC_ORIENTATION_IMU, 0) == 0


def test_bad_covariance_is_refused(tmp_path):
    with McapRecorder(tmp_path / "bad.mcap") as rec:
        with pytest.raises(RecordingError, match="orientation covariance"):
            rec.record_orientation(0.0, (1.0, 0.0, 0.0, 0.0), [1.0, 2.0])
        with pytest.raises(RecordingError, match="orientation covariance"):
            rec.record_orientation(0.0, (1.0, 0.0, 0.0, 0.0), np.full((3, 3), np.nan))
