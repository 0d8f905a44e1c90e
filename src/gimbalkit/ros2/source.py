"""The ``ros2:`` source: ``sensor_msgs/Imu`` (+ ``MagneticField``) from a ROS 2 graph as Samples.

``ros2:/imu/data_raw?mag=/imu/mag&domain=0`` subscribes (over Zenoh, rmw_zenoh's wire
format) to the IMU topic and, optionally, the magnetometer topic, so a rig can run on an
IMU published by another machine — by ``gimbalkit publish`` or by any ROS 2 driver.
The Imu message's orientation fields are ignored (the rig runs its own filter); the
latest magnetometer message no older than ``mag_timeout`` s rides along with each IMU
message, converted from tesla to µT.
The two topics arrive independently, so each IMU message is paired with the magnetometer
message nearest to it in stamp; an IMU sample newer than the latest magnetometer message
is held back up to ``mag_wait`` s for its partner. Sample times are the header stamps (ns since the
Unix epoch) mapped to this host's monotonic clock.

Query parameters: ``mag`` (topic), ``domain`` (0..232), ``mode`` (peer | client),
``connect`` / ``listen`` (comma-separated Zenoh endpoints; defaults as for a ROS node:
router at ``tcp/localhost:7447``, loopback listener), ``rate`` (nominal Hz for the
filter, default 200), ``mag_timeout`` (s, default 0.1), ``mag_wait`` (s, default 0.02).
"""

from __future__ import annotations

import collections
import threading
import time

import numpy as np

from gimbalkit.devices.registry import Scheme, register_scheme
from gimbalkit.devices.sample import Sample
from gimbalkit.devices.source import Source
from gimbalkit.devices.uri import Param, integer, listed, number, word
from gimbalkit.ros2 import cdr
from gimbalkit.ros2.graph import IMU, MAGNETIC_FIELD, SENSOR_QOS, topic_name
from gimbalkit.ros2.node import DEFAULT_CONNECT, DEFAULT_LISTEN, Node, Received, SessionSettings
from gimbalkit.ros2.topics import UT_PER_T, EpochClock

#: Samples kept while nobody reads (oldest dropped and counted beyond this).
MAX_QUEUE = 20000


class Ros2Source(Source):
    """IMU samples from ROS 2 topics.

    Parameters
    ----------
    topic : str
        The ``sensor_msgs/Imu`` topic (absolute, e.g. ``/imu/data_raw``).
    mag : str, optional
        The ``sensor_msgs/MagneticField`` topic.
    domain : int
        ``ROS_DOMAIN_ID``.
    mode, connect, listen
        Zenoh session, as :class:`~gimbalkit.ros2.node.SessionSettings`.
    rate : float
        Nominal sample rate, Hz (reported in ``info.rate_hz`` for the filter).
    mag_timeout : float
        Largest stamp difference, s, between an IMU message and the magnetometer reading it takes.
    mag_wait : float
        Longest an IMU sample is held back, s, for a magnetometer message of its stamp.
    session : zenoh.Session, optional
        Share an open session (tests).
    """

    def __init__(
        self,
        topic: str,
        mag: str | None = None,
        domain: int = 0,
        mode: str = "peer",
        connect: tuple = DEFAULT_CONNECT,
        listen: tuple = DEFAULT_LISTEN,
        rate: float = 200.0,
        mag_timeout: float = 0.1,
        mag_wait: float = 0.02,
        session=None,
    ):
        super().__init__()
        self.topic = topic_name("/", topic)
        self.mag_topic = topic_name("/", mag) if mag else None
        if not rate > 0:
            raise ValueError(f"rate must be > 0 Hz, got {rate}")
        if not mag_timeout > 0:
            raise ValueError(f"mag_timeout must be > 0 s, got {mag_timeout}")
        self.settings = SessionSettings(
            domain=domain, namespace="/", mode=mode, connect=connect, listen=listen
        )
        self.info.chip = f"ROS 2 {self.topic}"
        self.info.rate_hz = float(rate)
        self.mag_timeout = float(mag_timeout)
        if not mag_wait >= 0:
            raise ValueError(f"mag_wait must be >= 0 s, got {mag_wait}")
        self.mag_wait = float(mag_wait)
        self._session = session
        self._node: Node | None = None
        self._queue: collections.deque = collections.deque()  # samples ready to read
        self._held: collections.deque = collections.deque()  # (sample, arrival) awaiting their magnetometer
        self._cond = threading.Condition()
        self._mags: collections.deque = collections.deque(maxlen=256)  # (t, µT), stamp order
        self._last_seq: dict = {}
        self.clock = EpochClock()

    def open(self) -> Ros2Source:
        """Open the node and subscribe; returns ``self``."""
        node = Node("gimbalkit_imu_listener", self.settings, session=self._session).open()
        try:
            node.subscribe(self.topic, IMU, self._on_imu, SENSOR_QOS)
            if self.mag_topic:
                node.subscribe(self.mag_topic, MAGNETIC_FIELD, self._on_mag, SENSOR_QOS)
        except BaseException:
            node.close()
            raise
        self._node = node
        return self

    def close(self) -> None:
        """Unsubscribe and close the session. Safe to call twice."""
        node, self._node = self._node, None
        if node is not None:
            node.close()
        with self._cond:
            self._cond.notify_all()

    def _t(self, stamp_ns: int) -> float:
        return (stamp_ns - self.clock.offset_ns) * 1e-9

    def _on_mag(self, msg: Received) -> None:
        try:
            m = cdr.decode_magnetic_field(msg.payload)
        except cdr.CdrError:
            self.counters.crc_errors += 1
            return
        value = np.array(m.magnetic_field, dtype=np.float64) * UT_PER_T
        t = self._t(m.stamp_ns)
        with self._cond:
            self._mags.append((t, value))
            # held IMU samples up to this stamp have their partner now
            while self._held and self._held[0][0].t <= t + 1e-9:
                self._push(self._pair(self._held.popleft()[0]))
            self._cond.notify()

    def _pair(self, s: Sample) -> Sample:
        best = None
        for t, value in self._mags:
            if abs(t - s.t) <= self.mag_timeout and (best is None or abs(t - s.t) < abs(best[0] - s.t)):
                best = (t, value)
        if best is None:
            return s
        return Sample(s.t, s.gyr, s.acc, best[1], s.temp, s.seq)

    def _push(self, s: Sample) -> None:
        if len(self._queue) >= MAX_QUEUE:
            self._queue.popleft()
            self.counters.dropped += 1
        self._queue.append(s)

    def _release_held(self, now: float) -> None:
        """Samples that waited ``mag_wait`` s for their magnetometer go out with the nearest one."""
        while self._held and now - self._held[0][1] >= self.mag_wait:
            self._push(self._pair(self._held.popleft()[0]))

    def _on_imu(self, msg: Received) -> None:
        try:
            m = cdr.decode_imu(msg.payload)
        except cdr.CdrError:
            self.counters.crc_errors += 1
            return
        if msg.gid is not None and msg.seq is not None:
            last = self._last_seq.get(msg.gid)
            if last is not None and msg.seq > last + 1:
                self.counters.dropped += msg.seq - last - 1
            self._last_seq[msg.gid] = msg.seq
        s = Sample(
            self._t(m.stamp_ns),
            np.array(m.angular_velocity, dtype=np.float64),
            np.array(m.linear_acceleration, dtype=np.float64),
            None,
            seq=msg.seq,
        )
        with self._cond:
            self.counters.frames += 1
            if self.mag_topic is None:
                self._push(s)
            elif self._mags and s.t <= self._mags[-1][0] + 1e-9 and not self._held:
                self._push(self._pair(s))
            else:
                self._held.append((s, time.monotonic()))
            self._cond.notify()

    def read(self, timeout: float | None = None) -> list[Sample]:
        """The samples received since the last read (waits up to ``timeout`` s for one)."""
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._cond:
            while self._node is not None:
                now = time.monotonic()
                self._release_held(now)
                if self._queue:
                    break
                left = None if deadline is None else deadline - now
                if left is not None and left <= 0:
                    break
                # held samples are released by time alone: wake up for that too
                step = self.mag_wait if self._held else None
                self._cond.wait(step if left is None else (left if step is None else min(left, step)))
            out = list(self._queue)
            self._queue.clear()
        return out


def _target(text: str) -> dict:
    if not text:
        raise ValueError("the target is the Imu topic, e.g. ros2:/imu/data_raw?mag=/imu/mag")
    return {"topic": text}


register_scheme(
    Scheme(
        "ros2",
        "source",
        Ros2Source,
        _target,
        {
            "mag": Param(word),
            "domain": Param(integer),
            "mode": Param(word),
            "connect": Param(listed(word)),
            "listen": Param(listed(word)),
            "rate": Param(number),
            "mag_timeout": Param(number),
            "mag_wait": Param(number),
        },
        inject=("session",),
    )
)

__all__ = ["MAX_QUEUE", "Ros2Source"]
