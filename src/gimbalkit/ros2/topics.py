"""What gimbalkit publishes on the ROS 2 graph: IMU, magnetometer, joints, TF, pointing error.

:class:`SamplePublisher` publishes each :class:`~gimbalkit.devices.sample.Sample` as
``imu/data_raw`` (``sensor_msgs/Imu``, orientation not provided) and ``imu/mag``
(``sensor_msgs/MagneticField``, tesla) — the "driver node" of an IMU;
a :class:`~gimbalkit.devices.sample_tap.SampleTap` with the publisher as its listener does it
for every sample a source yields to the control loop.
:class:`RigObserver` is a control-loop observer (``ControlLoop(observers=[...])``) that
publishes, per cycle, ``imu/data`` (the filter's orientation; its covariance when the
filter provides one, else ``-1`` as REP-145 says), ``joint_states`` (pan, tilt, rad),
``tf`` (``base_link`` → pan → tilt → camera, and ``base_link`` → the IMU's frame, from
:class:`~gimbalkit.control.kinematics.RigModel`) and, when given a meter of the true
pointing error (the demo), ``pointing_error`` (``std_msgs/Float64``, rad).

Frames (REP-103: x forward, y left, z up for bodies, ENU for the world; REP-145: IMU data
in the sensor's frame, orientation of that frame in the world): ``imu_link`` (the sensor
frame S), ``base_link`` (B), ``pan_link``, ``tilt_link``, ``camera_link`` (x along the
camera's forward axis). Stamps are the sample's time on the Unix epoch (the host's
monotonic clock shifted by its offset to ``time.time_ns()`` taken once at start).
"""

from __future__ import annotations

import collections
import logging
import math
import threading
import time

from gimbalkit.control.kinematics import Frames
from gimbalkit.devices.sample_tap import SampleTap
from gimbalkit.ros2 import cdr
from gimbalkit.ros2.graph import FLOAT64, IMU, JOINT_STATE, MAGNETIC_FIELD, SENSOR_QOS, TF_MESSAGE, Qos
from gimbalkit.ros2.node import Node
from gimbalkit.ros2.settings import RATE_TOPICS

#: µT per tesla.
UT_PER_T = 1e6

log = logging.getLogger(__name__)


class Outbox:
    """Runs publishing work (encoding, puts) on its own thread, so a control loop only enqueues.

    Work runs in the order posted. Beyond ``max_queue`` waiting items new work is dropped
    and counted (a stalled network never grows memory or slows the loop).
    """

    def __init__(self, max_queue: int = 10000):
        self.max_queue = int(max_queue)
        self.dropped = 0
        self.errors = 0
        self._q: collections.deque = collections.deque()
        self._wake = threading.Event()
        self._stop = False
        self._thread = threading.Thread(target=self._run, name="ros2-publisher", daemon=True)
        self._thread.start()

    def post(self, fn, *args) -> None:
        """Queue ``fn(*args)``."""
        if len(self._q) >= self.max_queue:
            self.dropped += 1
            return
        self._q.append((fn, args))
        self._wake.set()

    def _run(self) -> None:
        while True:
            self._wake.wait()
            self._wake.clear()
            while self._q:
                fn, args = self._q.popleft()
                try:
                    fn(*args)
                except Exception as exc:  # a failed put must not end the publishing thread
                    self.errors += 1
                    log.error("ROS 2 publishing failed: %s: %s", type(exc).__name__, exc)
            if self._stop and not self._q:
                return

    def close(self, timeout: float = 5.0) -> None:
        """Run what is queued, then stop the thread."""
        self._stop = True
        self._wake.set()
        self._thread.join(timeout)


def ros_quat(q) -> tuple:
    """A gimbalkit quaternion ``[w, x, y, z]`` in ROS order ``(x, y, z, w)``."""
    return (float(q[1]), float(q[2]), float(q[3]), float(q[0]))


class _Throttle:
    """Lets a topic through at most ``hz`` times a second of *message* time (0 = always)."""

    def __init__(self, hz: float):
        self.period = 1.0 / hz if hz > 0 else 0.0
        self.next = -math.inf

    def due(self, t: float) -> bool:
        if self.period == 0.0:
            return True
        if t + 1e-9 < self.next:
            return False
        self.next = max(self.next + self.period, t) if math.isfinite(self.next) else t + self.period
        return True


class EpochClock:
    """Maps host monotonic seconds to ns since the Unix epoch (one offset, taken at creation)."""

    def __init__(self) -> None:
        self.offset_ns = time.time_ns() - time.monotonic_ns()

    def ns(self, t: float) -> int:
        """``t`` (s, monotonic) as ns since the Unix epoch."""
        return int(round(t * 1e9)) + self.offset_ns


class SamplePublisher:
    """Publishes samples as ``imu/data_raw`` and ``imu/mag`` on a node.

    Parameters
    ----------
    node : Node
        An open node.
    frames : Frames
    rates : dict, optional
        ``imu`` and ``mag`` maximum rates, Hz (0 = every sample).
    clock : EpochClock, optional
        How sample times become stamps.
    qos : Qos
        The IMU topics' QoS (:data:`~gimbalkit.ros2.graph.SENSOR_QOS`).
    outbox : Outbox, optional
        Encode and put on the outbox's thread (default: in the caller's).
    """

    def __init__(
        self,
        node: Node,
        frames: Frames | None = None,
        rates=None,
        clock=None,
        qos: Qos = SENSOR_QOS,
        outbox: Outbox | None = None,
    ):
        rates = {**RATE_TOPICS, **(rates or {})}
        self.outbox = outbox
        self.frames = frames or Frames()
        self.clock = clock or EpochClock()
        self.raw = node.publisher("imu/data_raw", IMU, qos)
        self.mag = node.publisher("imu/mag", MAGNETIC_FIELD, qos)
        self._t_raw = _Throttle(rates["imu"])
        self._t_mag = _Throttle(rates["mag"])

    def publish(self, s) -> None:
        """Publish one sample (rad/s, m/s², µT → tesla) stamped with its time."""
        if self.outbox is not None:
            self.outbox.post(self._publish, s)
        else:
            self._publish(s)

    def _publish(self, s) -> None:
        stamp = self.clock.ns(s.t)
        # The magnetometer goes first, so a subscriber pairing each Imu message with the
        # latest MagneticField (the ros2: source) gets the one of the same sample.
        if s.mag is not None and self._t_mag.due(s.t):
            self.mag.put(
                cdr.encode_magnetic_field(
                    cdr.MagneticField(stamp, self.frames.imu, tuple(float(v) / UT_PER_T for v in s.mag))
                )
            )
        if self._t_raw.due(s.t):
            self.raw.put(
                cdr.encode_imu(
                    cdr.Imu(
                        stamp,
                        self.frames.imu,
                        (0.0, 0.0, 0.0, 1.0),
                        cdr.UNKNOWN_COVARIANCE,
                        tuple(float(v) for v in s.gyr),
                        cdr.ZERO_COVARIANCE,
                        tuple(float(v) for v in s.acc),
                        cdr.ZERO_COVARIANCE,
                    )
                )
            )


class RigObserver:
    """A :class:`~gimbalkit.control.loop.ControlLoop` observer publishing the rig's state.

    Parameters
    ----------
    node : Node
    rig : RigModel
        Kinematics for the TF chain.
    joint_names : tuple of 2 str
    frames : Frames
    rates : dict, optional
        ``orientation``, ``joint_states``, ``tf``, ``pointing_error`` maximum rates, Hz.
    clock : EpochClock, optional
        Loop times (monotonic s) to stamps.
    tap : SampleTap, optional
        Where the latest sample comes from (its rates go into ``imu/data``).
    pointing_error : callable, optional
        ``() -> float`` the current true pointing error, rad (the demo's meter).
    outbox : Outbox, optional
        Encode and put on the outbox's thread; the loop thread only copies the state.
    """

    def __init__(
        self,
        node: Node,
        rig,
        joint_names=("pan", "tilt"),
        frames: Frames | None = None,
        rates=None,
        clock=None,
        tap: SampleTap | None = None,
        pointing_error=None,
        outbox: Outbox | None = None,
    ):
        rates = {**RATE_TOPICS, **(rates or {})}
        self.outbox = outbox
        self.rig = rig
        self.names = tuple(joint_names)
        self.frames = frames or Frames()
        self.clock = clock or EpochClock()
        self.tap = tap
        self.pointing_error = pointing_error
        self.orientation = node.publisher("imu/data", IMU, SENSOR_QOS)
        self.joints = node.publisher("joint_states", JOINT_STATE)
        self.tf = node.publisher("tf", TF_MESSAGE, Qos(depth=100))
        self.error = node.publisher("pointing_error", FLOAT64) if pointing_error is not None else None
        self._throttles = {
            k: _Throttle(rates[k]) for k in ("orientation", "joint_states", "tf", "pointing_error")
        }

    def transforms(self, stamp_ns: int, pan: float, tilt: float) -> list:
        """The TF chain at joints (pan, tilt), rad: base → imu, base → pan → tilt → camera."""
        from gimbalkit.quat import from_axis_angle_s

        f = self.frames
        zero = (0.0, 0.0, 0.0)
        return [
            cdr.Transform(stamp_ns, f.base, f.imu, zero, ros_quat(self.rig.mount)),
            cdr.Transform(stamp_ns, f.base, f.pan, zero, ros_quat(from_axis_angle_s((0.0, 0.0, 1.0), pan))),
            cdr.Transform(stamp_ns, f.pan, f.tilt, zero, ros_quat(from_axis_angle_s((0.0, -1.0, 0.0), tilt))),
            cdr.Transform(
                stamp_ns,
                f.tilt,
                f.camera,
                zero,
                ros_quat(from_axis_angle_s((0.0, -1.0, 0.0), self.rig.forward_elevation)),
            ),
        ]

    def __call__(self, loop, t: float, out) -> None:
        """Publish for one loop cycle at time ``t`` (s); ``out`` None while the loop holds."""
        q = None if loop.q is None else tuple(float(c) for c in loop.q)
        s = self.tap.last if self.tap is not None else None
        f = loop.filter
        # The error covariance (rad², about the ENU axes: gimbalkit.filters.base, Uncertainty)
        # of a filter that has one; REP-145's "not provided" otherwise.
        cov9 = (
            tuple(float(c) for c in f.covariance.reshape(9)) if getattr(f, "has_covariance", False) else None
        )
        joints = None if out is None else (float(out.pan), float(out.tilt))
        err = self.pointing_error() if (self.error is not None and out is not None) else None
        if self.outbox is not None:
            self.outbox.post(self._publish, t, q, s, cov9, joints, err)
        else:
            self._publish(t, q, s, cov9, joints, err)

    def _publish(self, t, q, s, cov9, joints, err) -> None:
        stamp = self.clock.ns(t)
        th = self._throttles
        if q is not None and th["orientation"].due(t):
            self.orientation.put(
                cdr.encode_imu(
                    cdr.Imu(
                        stamp if s is None else self.clock.ns(s.t),
                        self.frames.imu,
                        ros_quat(q),
                        cov9 or cdr.UNKNOWN_COVARIANCE,
                        (0.0, 0.0, 0.0) if s is None else tuple(float(v) for v in s.gyr),
                        cdr.UNKNOWN_COVARIANCE if s is None else cdr.ZERO_COVARIANCE,
                        (0.0, 0.0, 0.0) if s is None else tuple(float(v) for v in s.acc),
                        cdr.UNKNOWN_COVARIANCE if s is None else cdr.ZERO_COVARIANCE,
                    )
                )
            )
        if joints is None:
            return
        pan, tilt = joints
        if th["joint_states"].due(t):
            self.joints.put(cdr.encode_joint_state(cdr.JointState(stamp, "", self.names, (pan, tilt))))
        if th["tf"].due(t):
            self.tf.put(cdr.encode_tf(self.transforms(stamp, pan, tilt)))
        if self.error is not None and th["pointing_error"].due(t):
            if err is not None and math.isfinite(err):
                self.error.put(cdr.encode_float64(err))


__all__ = [
    "EpochClock",
    "Frames",
    "Outbox",
    "RigObserver",
    "SamplePublisher",
    "UT_PER_T",
    "ros_quat",
]
