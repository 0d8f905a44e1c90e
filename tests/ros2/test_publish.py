"""A rig run and a bare source on the graph: topics, contents against the samples, TF, config."""

from __future__ import annotations

import math

import numpy as np
import pytest

zenoh = pytest.importorskip("zenoh")
rosbags_typesys = pytest.importorskip("rosbags.typesys")

from gimbalkit.config import parse_config  # noqa: E402
from gimbalkit.control.rig import Rig  # noqa: E402
from gimbalkit.errors import ConfigError  # noqa: E402
from gimbalkit.filters._covariance import HEADING_VARIANCE_CAP, CovarianceParams  # noqa: E402
from gimbalkit.quat import from_axis_angle_s, mul_s  # noqa: E402
from gimbalkit.ros2 import graph  # noqa: E402
from gimbalkit.ros2.rig import rig_on_graph  # noqa: E402
from gimbalkit.ros2.settings import parse_ros2  # noqa: E402

gimbalsim_smbus = pytest.importorskip("gimbalsim.smbus")
TS = rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_JAZZY)


def _cfg(router):
    return parse_config(
        {
            "source": {"uri": "i2c:1/mpu6050@0x68?rate=200"},
            "servos": {"uri": "pca9685:1@0x40?channels=0,1&park_us=1500"},
            "kinematics": {"pan": {"min_deg": -60, "max_deg": 60}, "tilt": {"min_deg": -45, "max_deg": 45}},
            "ros2": {
                "enabled": True,
                "domain_id": 3,
                "connect": [router],
                "rates": {"joint_states": 0, "tf": 0},
            },
        }
    )


def _subscribe(client, key, got):
    return client.declare_subscriber(key, got)


def test_rig_run_publishes_every_topic(router, client, collector):
    cfg = _cfg(router)
    got = {name: collector() for name in ("imu/data_raw", "imu/data", "joint_states", "tf")}
    types = {
        "imu/data_raw": graph.IMU,
        "imu/data": graph.IMU,
        "joint_states": graph.JOINT_STATE,
        "tf": graph.TF_MESSAGE,
    }
    subs = [_subscribe(client, graph.data_key(3, f"/gimbal/{t}", types[t]), got[t]) for t in got]
    tokens = collector()
    lsub = client.liveliness().declare_subscriber("@ros2_lv/3/**", tokens, history=True)
    bus = gimbalsim_smbus.FakeSMBus(devices=[gimbalsim_smbus.MPU6050Model(), gimbalsim_smbus.PCA9685Model()])
    try:
        with Rig.from_config(cfg, bus=bus) as rig, rig_on_graph(rig) as observers:
            assert len(observers) == 1  # targets are off by default
            # the publishers are declared: wait until the router has the subscribers matched
            tokens.wait(5, pred=lambda it: sum("/MP/" in str(s.key_expr) for s in it) >= 5)
            tap = rig.source
            (publish,) = tap.listeners  # the bridge's one listener: its SamplePublisher
            publisher = publish.__self__
            samples: list = []
            tap.listeners.append(samples.append)
            report = rig.run(duration=1.0, observers=observers)
            raw_pub = publisher.raw
        assert report["samples"] > 50
        items = got["imu/data_raw"].wait(raw_pub.published)
        assert len(items) == raw_pub.published == report["samples"]
        seqs = [graph.parse_attachment(s.attachment.to_bytes())[0] for s in items]
        assert seqs == list(range(1, len(items) + 1))
        m = TS.deserialize_cdr(items[-1].payload.to_bytes(), "sensor_msgs/msg/Imu")
        assert m.header.frame_id == "imu_link" and m.orientation_covariance[0] == -1.0
        assert len(samples) == len(items)
        for s, sample in zip(items, samples):
            m = TS.deserialize_cdr(s.payload.to_bytes(), "sensor_msgs/msg/Imu")
            a, w = m.linear_acceleration, m.angular_velocity
            assert (a.x, a.y, a.z) == tuple(sample.acc) and (w.x, w.y, w.z) == tuple(sample.gyr)
            assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == publisher.clock.ns(sample.t)
        js = got["joint_states"].wait(1)
        tf = got["tf"].wait(len(js))
        j = TS.deserialize_cdr(js[-1].payload.to_bytes(), "sensor_msgs/msg/JointState")
        assert list(j.name) == ["pan", "tilt"] and len(j.position) == 2
        # the tf published in the same cycle as the last joint state: same stamp
        t = TS.deserialize_cdr(tf[len(js) - 1].payload.to_bytes(), "tf2_msgs/msg/TFMessage")
        chain = {(x.header.frame_id, x.child_frame_id): x for x in t.transforms}
        assert set(chain) == {
            ("base_link", "imu_link"),
            ("base_link", "pan_link"),
            ("pan_link", "tilt_link"),
            ("tilt_link", "camera_link"),
        }
        assert all(x.header.stamp == j.header.stamp for x in t.transforms)
        pan, tilt = j.position
        r = chain[("base_link", "pan_link")].transform.rotation
        want = from_axis_angle_s((0.0, 0.0, 1.0), pan)
        assert (r.w, r.x, r.y, r.z) == pytest.approx(want, abs=1e-12)
        r2 = chain[("pan_link", "tilt_link")].transform.rotation
        q_bc = mul_s(want, (r2.w, r2.x, r2.y, r2.z))
        assert q_bc == pytest.approx(cfg.rig_model().camera_in_base(pan, tilt), abs=1e-12)
        est = TS.deserialize_cdr(got["imu/data"].wait(1)[-1].payload.to_bytes(), "sensor_msgs/msg/Imu")
        q = est.orientation
        assert math.isclose(q.x**2 + q.y**2 + q.z**2 + q.w**2, 1.0, rel_tol=1e-9)
        # The flagship's error covariance (rad², about ENU x, y, z), decoded by rosbags: a
        # symmetric positive definite matrix; the MPU-6050 has no magnetometer, so the
        # heading is "unknown" (π²/3 and the floor) and the tilt is degrees at most.
        cov = np.asarray(est.orientation_covariance, dtype=float).reshape(3, 3)
        np.testing.assert_array_equal(cov, cov.T)
        assert np.all(np.linalg.eigvalsh(cov) > 0.0)
        floor = CovarianceParams().heading_sigma_floor ** 2
        assert cov[2, 2] == pytest.approx(HEADING_VARIANCE_CAP + floor)
        assert cov[0, 0] < math.radians(6.0) ** 2
    finally:
        for s in subs:
            s.undeclare()
        lsub.undeclare()


def test_ros2_table_validation():
    s = parse_ros2({})
    assert not s.enabled and not s.targets and s.session.connect == ("tcp/localhost:7447",)
    assert s.session.namespace == "/gimbal" and s.session.mode == "peer"
    with pytest.raises(ConfigError, match="ros2.mode"):
        parse_ros2({"mode": "router"})
    with pytest.raises(ConfigError, match="ros2.rates.nope"):
        parse_ros2({"rates": {"nope": 1}})
    with pytest.raises(ConfigError, match="ros2.bogus"):
        parse_ros2({"bogus": 1})
    with pytest.raises(ConfigError, match="domain"):
        parse_ros2({"domain_id": 999})
    with pytest.raises(ConfigError, match="ros2.enabled"):
        parse_ros2({"enabled": "yes"})
