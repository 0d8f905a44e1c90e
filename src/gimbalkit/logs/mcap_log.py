"""MCAP logs with ROS 2 message types: the native gimbalkit recording format.

A log opens in Foxglove and plays with ``ros2 bag play`` because every channel carries a
standard ROS 2 message type, CDR-encoded, with its full ``ros2msg`` schema embedded
(profile ``ros2``), written through the ``mcap`` and ``mcap-ros2-support`` packages.

Topics
------
``/imu``             ``sensor_msgs/msg/Imu``: angular velocity (rad/s), linear acceleration
                     (m/s²), sensor frame; orientation unknown (covariance[0] = -1, as REP 145
                     asks for raw IMU data).
``/imu/mag``         ``sensor_msgs/msg/MagneticField``: tesla (ROS convention; gimbalkit's
                     µT × 1e-6).
``/orientation``     ``geometry_msgs/msg/QuaternionStamped``: the filter's sensor-to-ENU
                     estimate (frame_id ``enu``).
``/imu/data``        ``sensor_msgs/msg/Imu``: the same estimate with its
                     ``orientation_covariance`` (rad², row-major about the ENU x, y, z axes:
                     the error rotation vector δθ with ``q_true = exp(δθ/2) ⊗ q_est``, see
                     :mod:`gimbalkit.filters._covariance`), written when the filter provides
                     one; its rates and accelerations are on ``/imu`` (here covariance[0] = -1,
                     not provided).
``/joint_command``   ``sensor_msgs/msg/JointState``: commanded servo positions, rad.
``/joint_states``    ``sensor_msgs/msg/JointState``: measured servo positions, rad.
``/gimbalkit/failsafe`` ``std_msgs/msg/String``: one failsafe event per message, its
                     ``data`` the JSON ``{"reason": ..., "action": ...}`` (the time is the
                     message's log time).

Times: message stamps and MCAP log times are nanoseconds; gimbalkit's monotonic sample
times are shifted by the wall-clock offset taken when the recorder starts (stored in the
``gimbalkit`` metadata record as ``clock_offset_ns``), so a log shows real dates in Foxglove
and reads back with the original times.

Recording never slows the loop: :class:`McapRecorder` only appends to a bounded queue; a
background thread encodes and writes; it closes the chunk in progress and flushes the file
at least every ``flush_every`` s (1 s), so a log cut off mid-write (kill -9, a crash) loses
at most the last second. :func:`read_mcap` replays such a log up to the cut and says so in
``Recording.warnings``; ``gimbalkit log repair`` rebuilds a complete, indexed file from it
(:mod:`gimbalkit.logs.mcap_repair`).

Memory: the MCAP writer keeps one chunk index per chunk until it writes the summary at
:meth:`McapRecorder.close` — with 32 kB chunks at 1 kHz that was ~45 MB per hour. Chunks
are now up to 1 MiB and closed once a second, so the index grows by at most one entry per
second (~1 kB/s at any rate, ~4 MB/h); ``rotate_s`` starts a new file every so many
seconds and ``rotate_bytes`` once a file has grown to that size (``run.mcap``,
``run.0001.mcap``, ...), bounding it for runs of any length.

Power loss: a flush hands the bytes to the operating system, which survives the process
(kill -9, a crash) but not the machine losing power: the kernel writes dirty pages back
within its own delay (on Linux ``vm.dirty_expire_centisecs``, 30 s by default).
``fsync=True`` makes every flush and every finished file an ``fsync(2)``, so after a
power cut the log holds every message up to the last flush (``flush_every`` s) and every
file that rotation had finished; the price is one disk sync per flush (on an SD card,
milliseconds to tens of milliseconds, on the writer thread, not the loop's).

The sensor's full-scale ranges, when the recording source knows them, go into the
``gimbalkit`` metadata as ``gyr_range`` (rad/s) and ``acc_range`` (m/s²); :func:`read_mcap`
hands them to the saturation check.
"""

from __future__ import annotations

import collections
import json
import os
import threading
import time
import warnings
from pathlib import Path

import numpy as np

from gimbalkit.logs.recording import Recording, RecordingError, rate_from_times

TOPIC_IMU = "/imu"
TOPIC_MAG = "/imu/mag"
TOPIC_ORIENTATION = "/orientation"
TOPIC_ORIENTATION_IMU = "/imu/data"
TOPIC_JOINT_COMMAND = "/joint_command"
TOPIC_JOINT_STATES = "/joint_states"
TOPIC_FAILSAFE = "/gimbalkit/failsafe"

_SEP = "=" * 80 + "\n"

# ROS 2 message definitions (the interfaces of sensor_msgs, geometry_msgs, std_msgs and
# builtin_interfaces), in the concatenated ros2msg form MCAP's ros2 profile expects:
# the top-level type, then each dependency after a separator line and "MSG: pkg/Type".
_TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
_HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
_QUAT = "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
_VEC3 = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"

MSGDEFS = {
    "sensor_msgs/msg/Imu": (
        "std_msgs/Header header\n"
        "geometry_msgs/Quaternion orientation\n"
        "float64[9] orientation_covariance\n"
        "geometry_msgs/Vector3 angular_velocity\n"
        "float64[9] angular_velocity_covariance\n"
        "geometry_msgs/Vector3 linear_acceleration\n"
        "float64[9] linear_acceleration_covariance\n"
        + _SEP
        + _HEADER
        + _SEP
        + _TIME
        + _SEP
        + _QUAT
        + _SEP
        + _VEC3
    ),
    "sensor_msgs/msg/MagneticField": (
        "std_msgs/Header header\n"
        "geometry_msgs/Vector3 magnetic_field\n"
        "float64[9] magnetic_field_covariance\n" + _SEP + _HEADER + _SEP + _TIME + _SEP + _VEC3
    ),
    "sensor_msgs/msg/JointState": (
        "std_msgs/Header header\n"
        "string[] name\n"
        "float64[] position\n"
        "float64[] velocity\n"
        "float64[] effort\n" + _SEP + _HEADER + _SEP + _TIME
    ),
    "std_msgs/msg/String": "string data\n",
    "geometry_msgs/msg/QuaternionStamped": (
        "std_msgs/Header header\n"
        "geometry_msgs/Quaternion quaternion\n" + _SEP + _HEADER + _SEP + _TIME + _SEP + _QUAT
    ),
}

_TOPIC_TYPES = {
    TOPIC_IMU: "sensor_msgs/msg/Imu",
    TOPIC_MAG: "sensor_msgs/msg/MagneticField",
    TOPIC_ORIENTATION: "geometry_msgs/msg/QuaternionStamped",
    TOPIC_ORIENTATION_IMU: "sensor_msgs/msg/Imu",
    TOPIC_JOINT_COMMAND: "sensor_msgs/msg/JointState",
    TOPIC_JOINT_STATES: "sensor_msgs/msg/JointState",
    TOPIC_FAILSAFE: "std_msgs/msg/String",
}

_ZERO9 = [0.0] * 9
_UNKNOWN9 = [-1.0] + [0.0] * 8  # REP 145: covariance[0] = -1 means "no estimate"


def _stamp(ns: int) -> dict:
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


class McapRecorder:
    """Record samples, orientations and joint commands to MCAP without blocking the caller.

    Parameters
    ----------
    path : str or os.PathLike
        Output file (created or overwritten).
    frame_id : str
        ``frame_id`` of the IMU messages (the sensor frame's name).
    metadata : dict of str, optional
        Extra key/values for the ``gimbalkit`` metadata record (source URI, filter, ...).
    max_queue : int
        Messages buffered before new ones are dropped (and counted in :attr:`dropped`)
        rather than blocking the loop.
    chunk_size : int
        Largest MCAP chunk, bytes (a chunk is also closed every ``flush_every`` s).
    flush_every : float
        s between flushes of the chunk in progress to the file (a cut file loses at
        most this much).
    rotate_s : float or None
        Start a new file every so many seconds (``NAME.0001.mcap``, ...; each complete
        and indexed), so the writer's index stays bounded; None: one file.
    rotate_bytes : int or None
        Start a new file once the current one has reached this many bytes (checked at
        every flush, so a file overshoots by at most one flush interval's data); None:
        no size limit. Both limits may be given; whichever comes first rotates.
    fsync : bool
        ``fsync(2)`` the file at every flush and before closing each file, so the log
        survives a power loss up to the last flush (see the module notes).

    Notes
    -----
    ``record_*`` methods only append to a deque (thread-safe, O(1)); encoding to CDR and
    writing happen in a daemon thread. :meth:`close` drains the queue and finishes the file
    (summary and index); call it on exit (it is idempotent; the context manager does it).
    """

    def __init__(
        self,
        path,
        frame_id: str = "imu",
        metadata: dict | None = None,
        max_queue: int = 100_000,
        chunk_size: int = 1024 * 1024,
        flush_every: float = 1.0,
        rotate_s: float | None = None,
        rotate_bytes: int | None = None,
        fsync: bool = False,
    ):
        if rotate_s is not None and not rotate_s > 0:
            raise ValueError(f"rotate_s={rotate_s!r}: must be > 0 s (or None)")
        if rotate_bytes is not None and not rotate_bytes > 0:
            raise ValueError(f"rotate_bytes={rotate_bytes!r}: must be > 0 (or None)")
        self.path = Path(path)
        self.frame_id = frame_id
        self.max_queue = int(max_queue)
        self.dropped = 0
        self.written = 0
        self.error: BaseException | None = None
        self.chunk_size = int(chunk_size)
        self.flush_every = float(flush_every)
        self.rotate_s = None if rotate_s is None else float(rotate_s)
        self.rotate_bytes = None if rotate_bytes is None else int(rotate_bytes)
        self.fsync = bool(fsync)
        #: Every file written so far (more than one with ``rotate_s``).
        self.paths: list[Path] = []
        # Wall-clock offset of the monotonic clock, so stamps are real dates.
        self.clock_offset_ns = time.time_ns() - time.monotonic_ns()
        self._meta = {
            "format": "gimbalkit-mcap-1",
            "clock_offset_ns": str(self.clock_offset_ns),
            "units": "rad/s, m/s^2, tesla (ROS), rad",
            "world": "ENU",
        }
        self._meta.update({str(k): str(v) for k, v in (metadata or {}).items()})
        self._open_file(self.path)
        self._queue: collections.deque = collections.deque()
        self._wake = threading.Event()
        self._stop = False
        self._closed = False
        # The writer thread starts with the first message, so it is created by (and shares
        # the scheduling of) the thread that records: a real-time loop's writer then cannot
        # hold the interpreter lock while the normal scheduler has it preempted.
        self._thread: threading.Thread | None = None

    def _open_file(self, path: Path) -> None:
        from mcap_ros2.writer import Writer

        self._fh = path.open("wb")
        self._writer = Writer(self._fh, chunk_size=self.chunk_size)
        self._schemas = {name: self._writer.register_msgdef(name, text) for name, text in MSGDEFS.items()}
        self._writer.add_metadata("gimbalkit", {**self._meta, "part": str(len(self.paths))})
        self._file_t0 = time.monotonic()
        self.paths.append(path)

    def _finish_file(self) -> None:
        try:
            self._writer.finish()
            if self.fsync:
                self._fh.flush()
                os.fsync(self._fh.fileno())
        finally:
            self._fh.close()

    def _rotate(self) -> None:
        self._finish_file()
        n = len(self.paths)
        self._open_file(self.path.with_name(f"{self.path.stem}.{n:04d}{self.path.suffix}"))

    def _flush(self) -> None:
        """Close the chunk in progress and hand everything to the OS (and, with
        ``fsync``, to the disk)."""
        self._writer._writer.flush()  # mcap's Writer.flush: finalize the chunk, flush the stream
        if self.fsync:
            os.fsync(self._fh.fileno())

    def _due_for_rotation(self, now: float) -> bool:
        if self.rotate_s is not None and now - self._file_t0 >= self.rotate_s:
            return True
        return self.rotate_bytes is not None and self._fh.tell() >= self.rotate_bytes

    # -- producer side (the loop) -------------------------------------------------------
    def _put(self, item) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="mcap-writer", daemon=True)
            self._thread.start()
        if len(self._queue) >= self.max_queue:
            self.dropped += 1
            return
        self._queue.append(item)
        if len(self._queue) >= 64:
            self._wake.set()

    def record_sample(self, sample) -> None:
        """Queue one :class:`~gimbalkit.devices.sample.Sample` (``/imu`` and, with a magnetometer,
        ``/imu/mag``)."""
        self._put(("s", sample))

    def record_orientation(self, t: float, q, covariance=None) -> None:
        """Queue a sensor-to-ENU estimate ``q`` ([w, x, y, z]) at time ``t`` (s).

        Parameters
        ----------
        t : float
            Time, s (the recorder's clock).
        q : sequence of 4 floats
            Sensor-to-ENU orientation ``[w, x, y, z]``.
        covariance : array_like of shape (3, 3), optional
            Its error covariance, rad², earth frame (``filter.covariance``); with it the
            estimate is also written on ``/imu/data`` with ``orientation_covariance``.

        Raises
        ------
        RecordingError
            For a covariance that is not 9 finite values.
        """
        cov = None
        if covariance is not None:
            cov = tuple(float(c) for c in np.asarray(covariance, dtype=np.float64).reshape(-1))
            if len(cov) != 9 or not all(np.isfinite(cov)):
                raise RecordingError(
                    f"orientation covariance must be 3x3 finite values (rad²), got {covariance!r}"
                )
        self._put(("q", float(t), tuple(float(c) for c in q), cov))

    def record_joints(self, t: float, names, positions, measured: bool = False) -> None:
        """Queue joint positions (rad) at time ``t`` (s): commands, or ``measured`` states."""
        self._put(("j", float(t), tuple(names), tuple(float(p) for p in positions), measured))

    def record_event(self, t: float, reason: str, action: str) -> None:
        """Queue one failsafe event at time ``t`` (s) on ``/gimbalkit/failsafe``."""
        self._put(("e", float(t), str(reason), str(action)))

    # -- consumer side --------------------------------------------------------------------
    def _ns(self, t: float) -> int:
        return int(round(t * 1e9)) + self.clock_offset_ns

    def _write(self, item) -> None:
        kind = item[0]
        w = self._writer
        if kind == "s":
            s = item[1]
            ns = self._ns(s.t)
            header = {"stamp": _stamp(ns), "frame_id": self.frame_id}
            g, a = s.gyr, s.acc
            w.write_message(
                TOPIC_IMU,
                self._schemas["sensor_msgs/msg/Imu"],
                {
                    "header": header,
                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                    "orientation_covariance": _UNKNOWN9,
                    "angular_velocity": {"x": float(g[0]), "y": float(g[1]), "z": float(g[2])},
                    "angular_velocity_covariance": _ZERO9,
                    "linear_acceleration": {"x": float(a[0]), "y": float(a[1]), "z": float(a[2])},
                    "linear_acceleration_covariance": _ZERO9,
                },
                log_time=ns,
                publish_time=ns,
                sequence=int(s.seq or 0) & 0xFFFFFFFF,
            )
            if s.mag is not None:
                m = s.mag
                w.write_message(
                    TOPIC_MAG,
                    self._schemas["sensor_msgs/msg/MagneticField"],
                    {
                        "header": header,
                        # ROS MagneticField is in tesla; gimbalkit works in µT.
                        "magnetic_field": {
                            "x": float(m[0]) * 1e-6,
                            "y": float(m[1]) * 1e-6,
                            "z": float(m[2]) * 1e-6,
                        },
                        "magnetic_field_covariance": _ZERO9,
                    },
                    log_time=ns,
                    publish_time=ns,
                )
        elif kind == "q":
            _, t, q, cov = item
            ns = self._ns(t)
            # ROS orders quaternions x, y, z, w.
            rq = {"x": q[1], "y": q[2], "z": q[3], "w": q[0]}
            w.write_message(
                TOPIC_ORIENTATION,
                self._schemas["geometry_msgs/msg/QuaternionStamped"],
                {"header": {"stamp": _stamp(ns), "frame_id": "enu"}, "quaternion": rq},
                log_time=ns,
                publish_time=ns,
            )
            if cov is not None:
                w.write_message(
                    TOPIC_ORIENTATION_IMU,
                    self._schemas["sensor_msgs/msg/Imu"],
                    {
                        "header": {"stamp": _stamp(ns), "frame_id": self.frame_id},
                        "orientation": rq,
                        "orientation_covariance": list(cov),
                        "angular_velocity": {"x": 0.0, "y": 0.0, "z": 0.0},
                        "angular_velocity_covariance": _UNKNOWN9,
                        "linear_acceleration": {"x": 0.0, "y": 0.0, "z": 0.0},
                        "linear_acceleration_covariance": _UNKNOWN9,
                    },
                    log_time=ns,
                    publish_time=ns,
                )
        elif kind == "e":
            _, t, reason, action = item
            ns = self._ns(t)
            w.write_message(
                TOPIC_FAILSAFE,
                self._schemas["std_msgs/msg/String"],
                {"data": json.dumps({"reason": reason, "action": action})},
                log_time=ns,
                publish_time=ns,
            )
        else:
            _, t, names, pos, measured = item
            ns = self._ns(t)
            w.write_message(
                TOPIC_JOINT_STATES if measured else TOPIC_JOINT_COMMAND,
                self._schemas["sensor_msgs/msg/JointState"],
                {
                    "header": {"stamp": _stamp(ns), "frame_id": ""},
                    "name": list(names),
                    "position": list(pos),
                    "velocity": [],
                    "effort": [],
                },
                log_time=ns,
                publish_time=ns,
            )
        self.written += 1

    def _run(self) -> None:
        q = self._queue
        last_flush = time.monotonic()
        while True:
            self._wake.wait(min(0.05, self.flush_every))
            self._wake.clear()
            k = 0
            while q:
                item = q.popleft()
                try:
                    self._write(item)
                except BaseException as exc:  # keep the loop alive; report on close
                    self.error = exc
                    self.dropped += 1
                k += 1
                if k % 256 == 0 and time.monotonic() - last_flush >= self.flush_every:
                    # A producer faster than the writer never lets the queue run dry:
                    # the flush (and rotation) must not wait for it to.
                    break
            if self._stop and not q:
                return
            now = time.monotonic()
            try:
                if now - last_flush >= self.flush_every or self._due_for_rotation(now):
                    if self._due_for_rotation(now):
                        self._rotate()
                    else:
                        self._flush()
                    last_flush = now
            except BaseException as exc:  # a full disk: report on close
                self.error = exc

    def close(self) -> None:
        """Drain the queue, write the summary and close the file. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self._stop = True
        self._wake.set()
        if self._thread is not None:
            self._thread.join()
        self._finish_file()
        if self.error is not None:
            warnings.warn(
                f"{self.path}: {self.dropped} messages could not be written: {self.error!r}",
                RuntimeWarning,
                stacklevel=2,
            )

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class McapLog:
    """Everything read back from a gimbalkit MCAP log.

    Attributes
    ----------
    recording : Recording
        The IMU samples (``t`` in the original monotonic seconds).
    orientation_t, orientation : numpy.ndarray, shapes (K,), (K, 4)
        The recorded estimates ``[w, x, y, z]``.
    joint_command_t, joint_command : numpy.ndarray, shapes (J,), (J, n)
        Commanded joint positions, rad.
    joint_names : tuple of str
    metadata : dict
    truncated : bool
        True when the file ended mid-record (the cut is reported in ``recording.warnings``).
    """

    def __init__(
        self,
        recording,
        orientation_t,
        orientation,
        joint_command_t,
        joint_command,
        joint_names,
        metadata,
        truncated,
    ):
        self.recording = recording
        self.orientation_t = orientation_t
        self.orientation = orientation
        self.joint_command_t = joint_command_t
        self.joint_command = joint_command
        self.joint_names = joint_names
        self.metadata = metadata
        self.truncated = truncated


def load_mcap(path) -> McapLog:
    """Read a gimbalkit (or any ROS 2 ``sensor_msgs/msg/Imu``) MCAP log, tolerating a cut.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    McapLog

    Raises
    ------
    RecordingError
        Not an MCAP file, or no IMU messages before the cut.
    """
    from mcap.reader import NonSeekingReader
    from mcap_ros2.decoder import DecoderFactory

    path = Path(path)
    t, gyr, acc = [], [], []
    mag_t, mag = [], []
    qt, qs = [], []
    jt, jp, jnames = [], [], ()
    metadata: dict = {}
    truncated = False
    problem = ""
    with path.open("rb") as fh:
        reader = NonSeekingReader(fh, decoder_factories=[DecoderFactory()], record_size_limit=None)
        try:
            for record in reader.iter_metadata():
                if record.name == "gimbalkit":
                    metadata = dict(record.metadata)
        except Exception:
            pass
        fh.seek(0)
        reader = NonSeekingReader(fh, decoder_factories=[DecoderFactory()], record_size_limit=None)
        try:
            for schema, channel, _message, msg in reader.iter_decoded_messages(log_time_order=False):
                # (unordered: an ordered read buffers everything and a cut would lose it all)
                topic = channel.topic
                name = schema.name if schema is not None else ""
                if name == "sensor_msgs/msg/Imu" and topic != TOPIC_ORIENTATION_IMU:
                    st = msg.header.stamp
                    t.append(st.sec * 1_000_000_000 + st.nanosec)
                    av, la = msg.angular_velocity, msg.linear_acceleration
                    gyr.append((av.x, av.y, av.z))
                    acc.append((la.x, la.y, la.z))
                elif name == "sensor_msgs/msg/MagneticField":
                    st = msg.header.stamp
                    mag_t.append(st.sec * 1_000_000_000 + st.nanosec)
                    f = msg.magnetic_field
                    mag.append((f.x * 1e6, f.y * 1e6, f.z * 1e6))
                elif name == "geometry_msgs/msg/QuaternionStamped" and topic == TOPIC_ORIENTATION:
                    st = msg.header.stamp
                    qt.append(st.sec * 1_000_000_000 + st.nanosec)
                    q = msg.quaternion
                    qs.append((q.w, q.x, q.y, q.z))
                elif name == "sensor_msgs/msg/JointState" and topic == TOPIC_JOINT_COMMAND:
                    st = msg.header.stamp
                    jt.append(st.sec * 1_000_000_000 + st.nanosec)
                    jp.append(tuple(msg.position))
                    jnames = tuple(msg.name)
        except Exception as exc:  # a cut file ends inside a record or a chunk
            truncated = True
            problem = f"{type(exc).__name__}: {exc}"
    if not t and not truncated and path.stat().st_size < 8:
        raise RecordingError(f"{path}: not an MCAP file (too short)")
    if not t:
        why = f" (stopped at: {problem})" if problem else ""
        raise RecordingError(f"{path}: no sensor_msgs/msg/Imu messages{why}")
    try:
        offset = int(metadata.get("clock_offset_ns", "0") or 0)
    except ValueError:
        raise RecordingError(
            f"{path}: damaged metadata: clock_offset_ns = "
            f"{metadata.get('clock_offset_ns')!r} is not an integer"
        ) from None

    def secs(ns_list):
        # Subtract the offset in integer ns first: float seconds of a wall-clock date
        # would keep only ~0.2 µs of resolution.
        return (np.asarray(ns_list, dtype=np.int64) - offset) / 1e9

    t_s = secs(t)
    order = np.argsort(t_s, kind="stable")
    t_s = t_s[order]
    gyr_a = np.asarray(gyr, dtype=np.float64)[order]
    acc_a = np.asarray(acc, dtype=np.float64)[order]
    mag_a = None
    warn = []
    if mag:
        # Pair each magnetometer message with its IMU message by stamp.
        mt = secs(mag_t)
        idx = np.searchsorted(t_s, mt)
        mag_a = np.full_like(gyr_a, np.nan)
        ok = (idx < len(t_s)) & (np.abs(t_s[np.minimum(idx, len(t_s) - 1)] - mt) < 1e-6)
        mag_a[idx[ok]] = np.asarray(mag, dtype=np.float64)[ok]
        if not np.all(np.isfinite(mag_a)):
            missing = int((~np.all(np.isfinite(mag_a), axis=1)).sum())
            warn.append(f"{path}: {missing} IMU samples have no magnetometer message")
    # Duplicate stamps would break monotonicity; keep the first of each.
    keep = np.concatenate([[True], np.diff(t_s) > 0])
    if not keep.all():
        warn.append(f"{path}: {int((~keep).sum())} IMU messages with repeated stamps dropped")
        t_s, gyr_a, acc_a = t_s[keep], gyr_a[keep], acc_a[keep]
        if mag_a is not None:
            mag_a = mag_a[keep]
    try:
        rate = float(metadata.get("rate_hz", "0") or 0.0)
    except ValueError:
        rate = 0.0  # a damaged metadata record: fall back on the stamps
    if not rate > 0:
        rate = rate_from_times(t_s, str(path))
    if truncated:
        warn.insert(
            0,
            f"{path}: log is truncated (cut mid-write: {problem}); replaying the "
            f"{len(t_s)} samples up to the cut ({t_s[-1] - t_s[0]:.2f} s)",
        )
    rec = Recording(
        t=t_s,
        gyr=gyr_a,
        acc=acc_a,
        mag=mag_a,
        rate=rate,
        name=path.stem,
        source=str(path),
        info=metadata.get("source", ""),
        warnings=warn,
    )
    q_t = secs(qt) if qt else np.zeros(0)
    q_a = np.asarray(qs, dtype=np.float64).reshape(-1, 4)
    j_t = secs(jt) if jt else np.zeros(0)
    j_a = np.asarray(jp, dtype=np.float64) if jp else np.zeros((0, len(jnames)))
    return McapLog(rec, q_t, q_a, j_t, j_a, jnames, metadata, truncated)


def read_mcap(path) -> Recording:
    """The :class:`Recording` of an MCAP log (reader for :func:`read_recording`).

    A truncated log yields the samples up to the cut, with a warning in
    ``Recording.warnings`` (also issued as a :class:`RuntimeWarning`).
    """
    from gimbalkit.logs.recording import check_recording

    log = load_mcap(path)
    if log.truncated:
        warnings.warn(log.recording.warnings[0], RuntimeWarning, stacklevel=2)
    ranges = {}
    for key in ("gyr_range", "acc_range"):  # the sensor's full scale, when recorded
        try:
            value = float(log.metadata.get(key, "nan"))
        except ValueError:
            raise RecordingError(
                f"{path}: damaged metadata: {key} = {log.metadata[key]!r} is not a number"
            ) from None
        ranges[key] = value if value > 0 else None
    return check_recording(log.recording, ranges["gyr_range"], ranges["acc_range"])


__all__ = [
    "MSGDEFS",
    "McapLog",
    "McapRecorder",
    "TOPIC_IMU",
    "TOPIC_JOINT_COMMAND",
    "TOPIC_JOINT_STATES",
    "TOPIC_MAG",
    "TOPIC_ORIENTATION",
    "TOPIC_ORIENTATION_IMU",
    "load_mcap",
    "read_mcap",
]
