"""ROS bags as recordings: rosbag2 directories (``metadata.yaml`` + ``.mcap`` / ``.db3``),
single ``.mcap`` and ``.db3`` files, and ROS 1 ``.bag`` files, read through ``rosbags``
(``pip install 'gimbalkit[rosbag]'``).

The IMU topic is found by message type (``sensor_msgs/msg/Imu``), and the magnetometer
by ``sensor_msgs/msg/MagneticField``; when a bag holds several, ``topic=`` (``gimbalkit
replay --topic``) picks one, and the magnetometer whose topic shares the most leading
name parts with it goes along. Sample times are the header stamps (the bag's receive
times when the stamps do not increase), relative to the first; each IMU sample takes the
magnetometer message nearest in time (within ``MAG_WINDOW`` s, else NaN), converted from
tesla to µT. The Imu orientation is not used.

A ``.mcap`` file is routed here unless it carries gimbalkit's own ``gimbalkit`` metadata
record (then :func:`gimbalkit.logs.mcap_log.read_mcap` reads it, with its joint and
orientation channels) — an ``.mcap`` beside a ``metadata.yaml`` is always a rosbag2.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gimbalkit.logs.recording import Recording, RecordingError, check_recording, rate_from_times

IMU_TYPE = "sensor_msgs/msg/Imu"
MAG_TYPE = "sensor_msgs/msg/MagneticField"
#: µT per tesla.
UT_PER_T = 1e6
#: Largest time difference, s, between an IMU sample and the magnetometer message it takes.
MAG_WINDOW = 0.1


def _rosbags():
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise RecordingError(
            "reading ROS bags needs the rosbags package: pip install 'gimbalkit[rosbag]'"
        ) from None
    return AnyReader, get_typestore(Stores.ROS2_JAZZY)


def _shared_parts(a: str, b: str) -> int:
    n = 0
    for x, y in zip(a.strip("/").split("/"), b.strip("/").split("/")):
        if x != y:
            break
        n += 1
    return n


def _pick(conns, kind: str, topic: str | None, path: Path):
    topics = sorted({c.topic for c in conns})
    if topic is not None:
        chosen = [c for c in conns if c.topic == topic]
        if not chosen:
            raise RecordingError(
                f"{path}: no {kind} topic {topic!r}; {kind} topics: {', '.join(topics) or 'none'}"
            )
        return chosen
    if len(topics) > 1:
        raise RecordingError(f"{path}: several {kind} topics ({', '.join(topics)}); pick one with --topic")
    return conns


def _times(stamps: list, received: list) -> np.ndarray:
    st = np.asarray(stamps, dtype=np.int64)
    if len(st) > 1 and np.all(np.diff(st) > 0):
        t_ns = st
    else:
        t_ns = np.asarray(received, dtype=np.int64)
    return t_ns


def _messages(reader, conns, path: Path):
    """The bag's messages; a damaged storage becomes a RecordingError naming the file."""
    try:
        yield from reader.messages(connections=conns)
    except Exception as exc:  # rosbags' storage errors (sqlite, mcap, ROS 1 chunks) have no common base
        raise RecordingError(f"{path}: the bag is damaged: {type(exc).__name__}: {exc}") from None


def _deserialize(reader, raw, conn, path: Path):
    try:
        return reader.deserialize(raw, conn.msgtype)
    except Exception as exc:  # malformed CDR / ROS 1 payloads raise assorted errors
        raise RecordingError(
            f"{path}: a {conn.msgtype} message on {conn.topic} is malformed: {exc}"
        ) from None


def read_rosbag(path, topic: str | None = None) -> Recording:
    """The :class:`Recording` of a ROS 1 or ROS 2 bag.

    Parameters
    ----------
    path : str or os.PathLike
        A rosbag2 directory, a ``.mcap`` / ``.db3`` storage file, or a ROS 1 ``.bag``.
    topic : str, optional
        The ``sensor_msgs/Imu`` topic when the bag has several.

    Raises
    ------
    RecordingError
        Unreadable bag, no IMU topic, an ambiguous one, or a bad ``topic``.
    """
    path = Path(path)
    AnyReader, typestore = _rosbags()
    try:
        reader = AnyReader([path], default_typestore=typestore)
        reader.open()
    except Exception as exc:  # rosbags raises its own error families per storage
        raise RecordingError(f"{path}: not a readable ROS bag: {exc}") from None
    try:
        imu_conns = [c for c in reader.connections if c.msgtype == IMU_TYPE]
        if not imu_conns:
            found = ", ".join(sorted(f"{c.topic} ({c.msgtype})" for c in reader.connections)) or "none"
            raise RecordingError(f"{path}: no {IMU_TYPE} topic in the bag; topics: {found}")
        imu_conns = _pick(imu_conns, "Imu", topic, path)
        imu_topic = imu_conns[0].topic
        mag_conns = [c for c in reader.connections if c.msgtype == MAG_TYPE]
        if mag_conns:
            best = max(_shared_parts(c.topic, imu_topic) for c in mag_conns)
            near = sorted({c.topic for c in mag_conns if _shared_parts(c.topic, imu_topic) == best})
            if len(near) > 1:
                raise RecordingError(
                    f"{path}: several MagneticField topics ({', '.join(near)}) fit {imu_topic}; "
                    "write the one you want into a bag of its own"
                )
            mag_conns = [c for c in mag_conns if c.topic == near[0]]
        gyr, acc, stamps, recv = [], [], [], []
        mag, mstamps, mrecv = [], [], []
        for conn, t_rx, raw in _messages(reader, imu_conns + mag_conns, path):
            msg = _deserialize(reader, raw, conn, path)
            stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            if conn.msgtype == IMU_TYPE:
                w, a = msg.angular_velocity, msg.linear_acceleration
                gyr.append((w.x, w.y, w.z))
                acc.append((a.x, a.y, a.z))
                stamps.append(stamp)
                recv.append(t_rx)
            else:
                f = msg.magnetic_field
                mag.append((f.x * UT_PER_T, f.y * UT_PER_T, f.z * UT_PER_T))
                mstamps.append(stamp)
                mrecv.append(t_rx)
    finally:
        reader.close()
    if not gyr:
        raise RecordingError(f"{path}: topic {imu_topic} has no messages")
    t_ns = _times(stamps, recv)
    t0 = int(t_ns[0])
    t = (t_ns - t0).astype(np.float64) * 1e-9
    mag_arr = None
    if mag:
        mt = (_times(mstamps, mrecv) - t0).astype(np.float64) * 1e-9
        order = np.argsort(mt, kind="stable")
        mt, m = mt[order], np.asarray(mag, dtype=np.float64)[order]
        i = np.clip(np.searchsorted(mt, t), 1, len(mt) - 1) if len(mt) > 1 else np.zeros(len(t), dtype=int)
        if len(mt) > 1:
            i = np.where(np.abs(mt[i - 1] - t) <= np.abs(mt[i] - t), i - 1, i)
        mag_arr = m[i].copy()
        mag_arr[np.abs(mt[i] - t) > MAG_WINDOW] = np.nan
    where = str(path)
    rec = Recording(
        t=t,
        gyr=np.asarray(gyr, dtype=np.float64),
        acc=np.asarray(acc, dtype=np.float64),
        mag=mag_arr,
        rate=rate_from_times(t, where),
        name=path.stem,
        source=where,
        info=f"ROS bag, Imu {imu_topic}" + (f", MagneticField {mag_conns[0].topic}" if mag_conns else ""),
    )
    return check_recording(rec)


def is_gimbalkit_mcap(path: Path) -> bool:
    """Whether an ``.mcap`` file is a gimbalkit log (its ``gimbalkit`` metadata record, written
    before any message) rather than a rosbag2 storage file."""
    if (path.parent / "metadata.yaml").is_file():
        return False
    from mcap.records import Chunk, Message, Metadata
    from mcap.stream_reader import StreamReader

    try:
        with path.open("rb") as fh:
            for n, record in enumerate(StreamReader(fh, skip_magic=False).records):
                if isinstance(record, Metadata) and record.name == "gimbalkit":
                    return True
                if isinstance(record, (Chunk, Message)) or n > 1000:
                    return False
    except Exception:  # a damaged file: let the gimbalkit reader say what is wrong with it
        return True
    return False


def read_mcap_any(path) -> Recording:
    """Reader of ``.mcap`` files: gimbalkit's own logs, or a rosbag2 storage file."""
    path = Path(path)
    if is_gimbalkit_mcap(path):
        from gimbalkit.logs.mcap_log import read_mcap

        return read_mcap(path)
    return read_rosbag(path)


__all__ = [
    "IMU_TYPE",
    "MAG_TYPE",
    "MAG_WINDOW",
    "UT_PER_T",
    "is_gimbalkit_mcap",
    "read_mcap_any",
    "read_rosbag",
]
