"""The live view as a Foxglove client sees it: the handshake, the channels, the frames.

The client is plain ``websockets`` (``foxglove_client.py``), not the SDK; the rig is the
simulator on a simulated clock, so every check is on message stamps and loop counters,
none on wall-clock timing.
"""

from __future__ import annotations

import math

import pytest

from gimbalkit.quat import angle_between_s, mul_s, rotate_s
from gimbalkit.view import channels as ch
from gimbalkit.view.messages import joint_rotations

DURATION = 3.0


def _flush(rig, client, topic, n):
    rig.view.publisher.flush()
    assert client.wait_for(lambda c: len(c.of(topic)) >= n), (
        f"{topic}: {len(client.of(topic))} of {n} arrived"
    )


def _q(pb) -> tuple:
    return (pb.w, pb.x, pb.y, pb.z)


def test_handshake_and_advertised_channels(viewed_rig):
    rig = viewed_rig()
    c = rig.client()
    try:
        assert c.subprotocol == "foxglove.sdk.v1"
        assert c.server_info["op"] == "serverInfo"
        assert c.server_info["name"] == "gimbalkit"
        assert set(c.channels) == set(ch.TOPICS)
        for topic, chan in c.channels.items():
            if topic in ch.TYPED:
                assert (chan["encoding"], chan["schemaName"]) == ("protobuf", f"foxglove.{ch.TYPED[topic]}")
                assert chan["schemaEncoding"] == "protobuf"
            else:
                assert chan["encoding"] == "json"
                assert chan["schemaEncoding"] == "jsonschema"
                assert chan["schemaName"] == ch.JSON_SCHEMAS[topic]["title"]
    finally:
        c.stop()


def test_transforms_match_the_kinematics_at_the_same_stamp(viewed_rig):
    rig = viewed_rig()
    c = rig.client([ch.TOPIC_TF, ch.TOPIC_CAMERA_POSE])
    try:
        rig.loop.run(duration=DURATION)
        _flush(rig, c, ch.TOPIC_TF, int(DURATION * 50) - 2)
        tfs = c.decoded(ch.TOPIC_TF)
        checked = 0
        for log_time, msg in tfs:
            by_child = {t.child_frame_id: t for t in msg.transforms}
            stamp = by_child["base_link"].timestamp
            assert stamp.seconds * 10**9 + stamp.nanos == log_time
            if log_time not in rig.cycles:
                continue  # a cycle that held (no command)
            q, pan, tilt = rig.cycles[log_time]
            assert by_child["base_link"].parent_frame_id == "world"
            assert angle_between_s(_q(by_child["base_link"].rotation), rig.rig.base_in_world(q)) < 1e-9
            rot = joint_rotations(rig.rig, pan, tilt)
            for child, parent, key in (
                ("imu_link", "base_link", "imu"),
                ("pan_link", "base_link", "pan"),
                ("tilt_link", "pan_link", "tilt"),
                ("camera_link", "tilt_link", "camera"),
            ):
                assert by_child[child].parent_frame_id == parent
                assert angle_between_s(_q(by_child[child].rotation), rot[key]) < 1e-9
            # The chain composes to the kinematics: base -> tilt is camera_in_base, and the
            # camera link's x axis is the camera's forward axis.
            q_b_tilt = mul_s(_q(by_child["pan_link"].rotation), _q(by_child["tilt_link"].rotation))
            assert angle_between_s(q_b_tilt, rig.rig.camera_in_base(pan, tilt)) < 1e-9
            x_axis = rotate_s(mul_s(q_b_tilt, _q(by_child["camera_link"].rotation)), (1.0, 0.0, 0.0))
            assert max(abs(a - b) for a, b in zip(x_axis, rig.rig.forward_in_base(pan, tilt))) < 1e-9
            assert "camera_true" in by_child
            checked += 1
        assert checked >= int(DURATION * 50) - 5
    finally:
        c.stop()


def test_orientation_is_the_filters_output(viewed_rig):
    rig = viewed_rig()
    c = rig.client([ch.TOPIC_ORIENTATION])
    try:
        rig.loop.run(duration=DURATION)
        _flush(rig, c, ch.TOPIC_ORIENTATION, int(DURATION * 100) - 2)
        got = c.decoded(ch.TOPIC_ORIENTATION)
        matched = 0
        for log_time, msg in got:
            assert msg["t"] == pytest.approx(log_time / 1e9, abs=1e-6)
            if log_time in rig.cycles:
                q = rig.cycles[log_time][0]
                assert (msg["q"]["w"], msg["q"]["x"], msg["q"]["y"], msg["q"]["z"]) == q
                matched += 1
        assert matched >= int(DURATION * 100) - 5
        # The last one is the loop's final estimate.
        assert c.decoded(ch.TOPIC_ORIENTATION)[-1][1]["q"]["w"] == pytest.approx(
            float(rig.loop.q[0]), abs=0.01
        )
    finally:
        c.stop()


@pytest.mark.parametrize(
    "topic", [ch.TOPIC_TF, ch.TOPIC_ORIENTATION, ch.TOPIC_FILTER, ch.TOPIC_LOOP, ch.TOPIC_IMU_RAW]
)
def test_channel_rates_from_message_stamps(viewed_rig, topic):
    rig = viewed_rig()
    c = rig.client([topic])
    try:
        rig.loop.run(duration=DURATION)
        hz = ch.RATES_HZ[topic]
        _flush(rig, c, topic, int(DURATION * hz) - 3)
        stamps = [m.log_time for m in c.of(topic)]
        assert stamps == sorted(stamps)
        gaps = [(b - a) / 1e9 for a, b in zip(stamps, stamps[1:])]
        assert min(gaps) >= 1.0 / hz - 3e-3  # never faster than the channel's rate (a cycle's slack)
        rate = (len(stamps) - 1) / ((stamps[-1] - stamps[0]) / 1e9)
        assert rate == pytest.approx(hz, rel=0.05)
    finally:
        c.stop()


def test_every_channel_carries_decodable_messages(viewed_rig):
    rig = viewed_rig()
    c = rig.client()
    try:
        rig.loop.run(duration=1.0)
        _flush(rig, c, ch.TOPIC_SCENE, 9)
        assert c.wait_for(lambda cl: all(cl.of(t) for t in ch.TOPICS))
        for topic in ch.TOPICS:
            for _, msg in c.decoded(topic):
                assert msg is not None
        imu = c.decoded(ch.TOPIC_IMU_RAW)[-1][1]
        assert math.hypot(imu["acc"]["x"], imu["acc"]["y"], imu["acc"]["z"]) == pytest.approx(9.8, abs=1.0)
        joints = c.decoded(ch.TOPIC_JOINTS)[-1][1]
        assert set(joints) >= {"command_deg", "present_deg", "servo_errors", "holding"}
        state = c.decoded(ch.TOPIC_FILTER)[-1][1]
        assert set(state) >= {"gyro_bias", "at_rest", "mag_disturbed"}
        assert c.decoded(ch.TOPIC_POINTING_ERROR)[-1][1]["error_deg"] == 0.5
        events = [m.message for _, m in c.decoded(ch.TOPIC_EVENTS)]
        assert any("view attached" in e for e in events)
        scene = c.decoded(ch.TOPIC_SCENE)[-1][1]
        assert {e.id for e in scene.entities} >= {"pointing_ray", "target", "commanded", "base"}
    finally:
        c.stop()


def test_replay_stream_feeds_the_estimate(tmp_path):
    import numpy as np
    from foxglove_client import FoxgloveClient
    from subscriptions import Subscriptions

    from gimbalkit import filters
    from gimbalkit.logs.recording import Recording
    from gimbalkit.view.messages import StampClock
    from gimbalkit.view.session import ViewSession, stream_recording

    n, rate = 400, 200.0
    t = 50.0 + np.arange(n) / rate
    gyr = 0.3 * np.sin(np.outer(t, [1.0, 0.5, 0.2]))
    acc = np.tile([0.0, 0.0, 9.81], (n, 1))
    rec = Recording(name="synthetic", rate=rate, t=t, gyr=gyr, acc=acc, mag=None)
    stamps = StampClock(t_now=float(t[0]))
    subs = Subscriptions()
    with ViewSession(("127.0.0.1", 0), stamps=stamps, backlog=100_000, listener=subs) as view:
        c = FoxgloveClient(view.url, [ch.TOPIC_ORIENTATION, ch.TOPIC_TF, ch.TOPIC_IMU_RAW]).start()
        try:
            assert subs.wait(3)
            feed = view.sample_feed()
            q = stream_recording(feed, filters.create(filters.DEFAULT, rate), rec, speed=float("inf"))
            view.publisher.flush()
            assert c.wait_for(lambda cl: len(cl.of(ch.TOPIC_ORIENTATION)) >= n // 2)
            by_ns = {stamps.ns(float(tt)): row for tt, row in zip(t, q)}
            got = c.decoded(ch.TOPIC_ORIENTATION)
            assert len(got) == n // 2  # 200 Hz decimated to 100 Hz
            for log_time, msg in got:
                row = by_ns[log_time]
                assert (msg["q"]["w"], msg["q"]["x"], msg["q"]["y"], msg["q"]["z"]) == tuple(
                    float(v) for v in row
                )
            tf = c.decoded(ch.TOPIC_TF)[-1][1].transforms
            assert [(x.parent_frame_id, x.child_frame_id) for x in tf] == [("world", "imu_link")]
        finally:
            c.stop()
