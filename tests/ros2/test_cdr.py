"""The CDR encoder/decoder against rosbags (an independent CDR codec), byte for byte."""

from __future__ import annotations

import numpy as np
import pytest

from gimbalkit.ros2 import cdr
from gimbalkit.ros2.graph import TYPES

rosbags_typesys = pytest.importorskip("rosbags.typesys")
TS = rosbags_typesys.get_typestore(rosbags_typesys.Stores.ROS2_JAZZY)
T = TS.types
RNG = np.random.default_rng(7)


def _header(stamp_ns, frame):
    sec, nsec = divmod(stamp_ns, 1_000_000_000)
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame
    )


def _v3(v):
    return T["geometry_msgs/msg/Vector3"](x=v[0], y=v[1], z=v[2])


def _q(v):
    return T["geometry_msgs/msg/Quaternion"](x=v[0], y=v[1], z=v[2], w=v[3])


def _r(n):
    return tuple(float(x) for x in RNG.normal(size=n))


STAMPS = [0, 1_000_000_002, 1_765_000_000_123_456_789]
FRAMES = ["", "imu", "imu_link", "base_link", "ünï"]


@pytest.mark.parametrize("stamp", STAMPS)
@pytest.mark.parametrize("frame", FRAMES)
def test_imu_matches_rosbags(stamp, frame):
    m = cdr.Imu(stamp, frame, _r(4), _r(9), _r(3), _r(9), _r(3), _r(9))
    ref = T["sensor_msgs/msg/Imu"](
        header=_header(stamp, frame),
        orientation=_q(m.orientation),
        orientation_covariance=np.array(m.orientation_covariance),
        angular_velocity=_v3(m.angular_velocity),
        angular_velocity_covariance=np.array(m.angular_velocity_covariance),
        linear_acceleration=_v3(m.linear_acceleration),
        linear_acceleration_covariance=np.array(m.linear_acceleration_covariance),
    )
    want = bytes(TS.serialize_cdr(ref, "sensor_msgs/msg/Imu"))
    assert cdr.encode_imu(m) == want
    assert cdr.decode_imu(want) == m


@pytest.mark.parametrize("frame", FRAMES)
def test_magnetic_field_matches_rosbags(frame):
    m = cdr.MagneticField(STAMPS[2], frame, _r(3), _r(9))
    ref = T["sensor_msgs/msg/MagneticField"](
        header=_header(m.stamp_ns, frame),
        magnetic_field=_v3(m.magnetic_field),
        magnetic_field_covariance=np.array(m.magnetic_field_covariance),
    )
    want = bytes(TS.serialize_cdr(ref, "sensor_msgs/msg/MagneticField"))
    assert cdr.encode_magnetic_field(m) == want
    assert cdr.decode_magnetic_field(want) == m


@pytest.mark.parametrize(
    "names,pos,vel,eff",
    [
        (("pan", "tilt"), _r(2), (), ()),
        (("abcdef",), (), _r(1), ()),
        ((), (), (), ()),
        (("j1", "joint_two", "x"), _r(3), _r(3), _r(3)),
    ],
)
def test_joint_state_matches_rosbags(names, pos, vel, eff):
    m = cdr.JointState(STAMPS[1], "base", names, pos, vel, eff)
    ref = T["sensor_msgs/msg/JointState"](
        header=_header(m.stamp_ns, "base"),
        name=list(names),
        position=np.array(pos, dtype=np.float64),
        velocity=np.array(vel, dtype=np.float64),
        effort=np.array(eff, dtype=np.float64),
    )
    want = bytes(TS.serialize_cdr(ref, "sensor_msgs/msg/JointState"))
    assert cdr.encode_joint_state(m) == want
    assert cdr.decode_joint_state(want) == m


@pytest.mark.parametrize("n", [0, 1, 4])
def test_tf_matches_rosbags(n):
    trs = [
        cdr.Transform(STAMPS[2] + i, "base_link"[: 4 + i], f"child{i}" * (i + 1), _r(3), _r(4))
        for i in range(n)
    ]
    ref = T["tf2_msgs/msg/TFMessage"](
        transforms=[
            T["geometry_msgs/msg/TransformStamped"](
                header=_header(tr.stamp_ns, tr.frame_id),
                child_frame_id=tr.child_frame_id,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=_v3(tr.translation), rotation=_q(tr.rotation)
                ),
            )
            for tr in trs
        ]
    )
    want = bytes(TS.serialize_cdr(ref, "tf2_msgs/msg/TFMessage"))
    assert cdr.encode_tf(trs) == want
    assert cdr.decode_tf(want) == trs


@pytest.mark.parametrize("frame", FRAMES)
def test_stamped_geometry_matches_rosbags(frame):
    xyz = _r(3)
    point = T["geometry_msgs/msg/PointStamped"](
        header=_header(STAMPS[2], frame), point=T["geometry_msgs/msg/Point"](x=xyz[0], y=xyz[1], z=xyz[2])
    )
    vec = T["geometry_msgs/msg/Vector3Stamped"](header=_header(STAMPS[2], frame), vector=_v3(xyz))
    m = cdr.Stamped3(STAMPS[2], frame, xyz)
    for ref, name in ((point, "geometry_msgs/msg/PointStamped"), (vec, "geometry_msgs/msg/Vector3Stamped")):
        want = bytes(TS.serialize_cdr(ref, name))
        assert cdr.encode_stamped3(m) == want
        assert cdr.decode_stamped3(want) == m
    q = cdr.QuaternionStamped(STAMPS[2], frame, _r(4))
    ref = T["geometry_msgs/msg/QuaternionStamped"](header=_header(STAMPS[2], frame), quaternion=_q(q.xyzw))
    want = bytes(TS.serialize_cdr(ref, "geometry_msgs/msg/QuaternionStamped"))
    assert cdr.encode_quaternion_stamped(q) == want
    assert cdr.decode_quaternion_stamped(want) == q


@pytest.mark.parametrize("text", ["", "hello", "look-at", "ü" * 5])
def test_string_and_float64_match_rosbags(text):
    want = bytes(TS.serialize_cdr(T["std_msgs/msg/String"](data=text), "std_msgs/msg/String"))
    assert cdr.encode_string(text) == want
    assert cdr.decode_string(want) == text
    want = bytes(TS.serialize_cdr(T["std_msgs/msg/Float64"](data=0.25), "std_msgs/msg/Float64"))
    assert cdr.encode_float64(0.25) == want
    assert cdr.decode_float64(want) == 0.25


def test_reference_layouts():
    # The documented first bytes of an Imu with frame "imu", stamp (1, 2): 316 bytes.
    m = cdr.Imu(1_000_000_002, "imu", (0, 0, 0, 1), (0,) * 9, (0,) * 3, (0,) * 9, (0,) * 3, (0,) * 9)
    raw = cdr.encode_imu(m)
    assert len(raw) == 316
    assert raw[:20] == bytes.fromhex("00010000 01000000 02000000 04000000 696d7500")
    assert cdr.encode_string("hello") == bytes.fromhex("00010000 06000000 68656c6c6f00")


def test_big_endian_payload_decodes():
    ref = T["geometry_msgs/msg/PointStamped"](
        header=_header(5, "map"), point=T["geometry_msgs/msg/Point"](x=1.0, y=2.0, z=3.0)
    )
    be = bytes(TS.serialize_cdr(ref, "geometry_msgs/msg/PointStamped", little_endian=False))
    assert cdr.decode_stamped3(be) == cdr.Stamped3(5, "map", (1.0, 2.0, 3.0))


@pytest.mark.parametrize(
    "data",
    [b"", b"\x07\x01\x00\x00", cdr.encode_string("hello")[:-3], cdr.encode_string("hello") + b"\x00" * 8],
)
def test_malformed_payloads_raise(data):
    with pytest.raises(cdr.CdrError):
        cdr.decode_string(data)


def test_wrong_lengths_are_value_errors():
    with pytest.raises(ValueError, match="9 values"):
        cdr.encode_magnetic_field(cdr.MagneticField(0, "", (1, 2, 3), (0,) * 8))


@pytest.mark.parametrize("name", sorted(TYPES))
def test_type_hashes_match_rosbags(name):
    assert TYPES[name].rihs01 == TS.hash_rihs01(name)
