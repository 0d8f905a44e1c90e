"""Every ROS bag replayable: a BROAD trial written into bags with rosbags replays like the .mat."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

rosbags = pytest.importorskip("rosbags")
from rosbags.rosbag1 import Writer as Writer1  # noqa: E402
from rosbags.rosbag2 import StoragePlugin  # noqa: E402
from rosbags.rosbag2 import Writer as Writer2  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from gimbalkit import filters  # noqa: E402
from gimbalkit.commands.replay import estimate  # noqa: E402
from gimbalkit.logs.mcap_log import McapRecorder  # noqa: E402
from gimbalkit.logs.recording import RecordingError, read_recording  # noqa: E402

MAT = Path(__file__).parents[1] / "data" / "broad_05_undisturbed_slow_rotation_with_breaks_B_excerpt.mat"
T0_NS = 1_700_000_000_000_000_000


def _messages(ts, rec, frame="imu_link"):
    T = ts.types
    for i in range(len(rec)):
        t_ns = T0_NS + int(round(rec.t[i] * 1e9))
        sec, nsec = divmod(t_ns, 1_000_000_000)
        stamp = T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec)
        if "seq" in T["std_msgs/msg/Header"].__dataclass_fields__:
            header = T["std_msgs/msg/Header"](seq=i, stamp=stamp, frame_id=frame)
        else:
            header = T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)
        v3 = T["geometry_msgs/msg/Vector3"]
        imu = T["sensor_msgs/msg/Imu"](
            header=header,
            orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
            orientation_covariance=np.array([-1.0] + [0.0] * 8),
            angular_velocity=v3(x=rec.gyr[i, 0], y=rec.gyr[i, 1], z=rec.gyr[i, 2]),
            angular_velocity_covariance=np.zeros(9),
            linear_acceleration=v3(x=rec.acc[i, 0], y=rec.acc[i, 1], z=rec.acc[i, 2]),
            linear_acceleration_covariance=np.zeros(9),
        )
        m = rec.mag[i] * 1e-6
        mag = T["sensor_msgs/msg/MagneticField"](
            header=header, magnetic_field=v3(x=m[0], y=m[1], z=m[2]), magnetic_field_covariance=np.zeros(9)
        )
        yield t_ns, imu, mag


def _bag2(path, plugin, rec, extra_imu=False):
    ts = get_typestore(Stores.ROS2_JAZZY)
    with Writer2(path, version=9, storage_plugin=plugin) as w:
        ci = w.add_connection("/gimbal/imu/data_raw", "sensor_msgs/msg/Imu", typestore=ts)
        cm = w.add_connection("/gimbal/imu/mag", "sensor_msgs/msg/MagneticField", typestore=ts)
        cx = w.add_connection("/other/imu", "sensor_msgs/msg/Imu", typestore=ts) if extra_imu else None
        for t_ns, imu, mag in _messages(ts, rec):
            w.write(ci, t_ns, bytes(ts.serialize_cdr(imu, "sensor_msgs/msg/Imu")))
            w.write(cm, t_ns, bytes(ts.serialize_cdr(mag, "sensor_msgs/msg/MagneticField")))
            if cx is not None:
                w.write(cx, t_ns, bytes(ts.serialize_cdr(imu, "sensor_msgs/msg/Imu")))
    return path


def _bag1(path, rec):
    ts = get_typestore(Stores.ROS1_NOETIC)
    with Writer1(path) as w:
        ci = w.add_connection("/imu/data_raw", "sensor_msgs/msg/Imu", typestore=ts)
        cm = w.add_connection("/imu/mag", "sensor_msgs/msg/MagneticField", typestore=ts)
        for t_ns, imu, mag in _messages(ts, rec):
            w.write(ci, t_ns, bytes(ts.serialize_ros1(imu, "sensor_msgs/msg/Imu")))
            w.write(cm, t_ns, bytes(ts.serialize_ros1(mag, "sensor_msgs/msg/MagneticField")))
    return path


@pytest.fixture(scope="module")
def mat():
    rec = read_recording(MAT)
    q = estimate(filters.create(filters.DEFAULT, rec.rate), rec)
    return rec, q


def _check_same(rec_bag, mat):
    rec, q = mat
    assert len(rec_bag) == len(rec)
    assert rec_bag.rate == pytest.approx(rec.rate, rel=1e-6)
    np.testing.assert_array_equal(rec_bag.gyr, rec.gyr)
    np.testing.assert_allclose(rec_bag.mag, rec.mag, rtol=1e-12)
    np.testing.assert_allclose(rec_bag.t, rec.t, atol=1e-9)
    qb = estimate(filters.create(filters.DEFAULT, rec_bag.rate), rec_bag)
    # same orientation up to sign: |<q, qb>| = 1
    dots = np.abs(np.sum(q * qb, axis=1))
    assert np.all(np.isfinite(dots))
    assert 2 * np.degrees(np.arccos(np.clip(dots, 0, 1))).max() < 1e-4


@pytest.mark.parametrize("plugin", [StoragePlugin.SQLITE3, StoragePlugin.MCAP])
def test_bag_directory_and_its_storage_file_replay_like_the_mat(tmp_path, mat, plugin):
    bag = _bag2(tmp_path / "trial", plugin, mat[0])
    _check_same(read_recording(bag), mat)
    (storage,) = [p for p in bag.iterdir() if p.suffix in (".db3", ".mcap")]
    single = tmp_path / f"single{storage.suffix}"
    storage.rename(single)  # a storage file alone, no metadata.yaml beside it
    if single.suffix == ".mcap":
        from gimbalkit.logs.rosbag import is_gimbalkit_mcap

        assert not is_gimbalkit_mcap(single)  # routed to rosbags, not gimbalkit's MCAP reader
    _check_same(read_recording(single), mat)


def test_ros1_bag_replays_like_the_mat(tmp_path, mat):
    _check_same(read_recording(_bag1(tmp_path / "trial.bag", mat[0])), mat)


def test_several_imu_topics_need_a_choice(tmp_path, mat):
    from gimbalkit.logs.rosbag import read_rosbag

    bag = _bag2(tmp_path / "two", StoragePlugin.MCAP, mat[0], extra_imu=True)
    with pytest.raises(RecordingError, match="several Imu topics.*--topic"):
        read_recording(bag)
    rec = read_rosbag(bag, topic="/gimbal/imu/data_raw")
    assert rec.mag is not None and "/gimbal/imu/mag" in rec.info
    rec = read_rosbag(bag, topic="/other/imu")
    assert "/other/imu" in rec.info
    with pytest.raises(RecordingError, match="no Imu topic '/nope'"):
        read_rosbag(bag, topic="/nope")


def test_gimbalkit_mcap_still_goes_to_its_own_reader(tmp_path):
    from gimbalkit.devices.sample import Sample
    from gimbalkit.logs.rosbag import is_gimbalkit_mcap

    path = tmp_path / "run.mcap"
    r = McapRecorder(path)
    for i in range(20):
        r.record_sample(Sample(1.0 + i / 100, np.array([0.1, 0.0, 0.0]), np.array([0.0, 0.0, 9.8])))
    r.close()
    assert is_gimbalkit_mcap(path)
    rec = read_recording(path)
    assert len(rec) == 20 and rec.gyr[0, 0] == 0.1


def test_not_a_bag(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(RecordingError, match="not a readable ROS bag"):
        read_recording(tmp_path / "empty")
    (tmp_path / "x.db3").write_bytes(b"garbage")
    with pytest.raises(RecordingError, match="not a readable ROS bag"):
        read_recording(tmp_path / "x.db3")


def test_replay_command_topic_option(tmp_path, mat):
    from gimbalkit.cli import main

    bag = _bag2(tmp_path / "two", StoragePlugin.SQLITE3, mat[0], extra_imu=True)
    assert main(["replay", str(bag), "--no-progress", "--out", str(tmp_path / "a.csv")]) == 2
    out = tmp_path / "est.csv"
    assert (
        main(["replay", str(bag), "--topic", "/gimbal/imu/data_raw", "--no-progress", "--out", str(out)]) == 0
    )
    lines = [line for line in out.read_text().splitlines() if not line.startswith("#")]
    rows = np.loadtxt(lines[1:], delimiter=",")  # past the "# t_start_s" line and the header
    assert rows.shape == (len(mat[0]), 5)
    np.testing.assert_allclose(np.abs(np.sum(rows[:, 1:] * mat[1], axis=1)), 1.0, atol=1e-6)


def test_log_source_reads_a_bag_directory(tmp_path, mat):
    from gimbalkit.devices import open_source

    bag = _bag2(tmp_path / "trial", StoragePlugin.MCAP, mat[0])
    with open_source(f"log:{bag}?speed=max") as src:
        samples = list(src)
    assert len(samples) == len(mat[0])
    np.testing.assert_allclose(samples[-1].mag, mat[0].mag[-1], rtol=1e-12)
    assert np.array_equal(samples[10].gyr, mat[0].gyr[10])


def test_a_malformed_message_is_a_recording_error(tmp_path):
    ts = get_typestore(Stores.ROS2_JAZZY)
    bag = tmp_path / "bad"
    with Writer2(bag, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/imu", "sensor_msgs/msg/Imu", typestore=ts)
        w.write(c, 1, b"\x00\x01\x00\x00\x01")  # a truncated Imu
    with pytest.raises(RecordingError, match="malformed"):
        read_recording(bag)
