"""Targets and modes from the graph moving the simulated rig; rejected and stale targets."""

from __future__ import annotations

import math
import time

import pytest

zenoh = pytest.importorskip("zenoh")

from gimbalkit import filters  # noqa: E402
from gimbalkit.control.kinematics import JointRange, RigModel  # noqa: E402
from gimbalkit.control.loop import ControlLoop, LoopSettings, SimulatedClock  # noqa: E402
from gimbalkit.control.modes import PointingController, Stabilise  # noqa: E402
from gimbalkit.control.trajectory import SlerpTrajectory  # noqa: E402
from gimbalkit.ros2 import cdr, graph  # noqa: E402
from gimbalkit.ros2.node import Node  # noqa: E402
from gimbalkit.ros2.targets import TargetCommands  # noqa: E402
from gimbalsim.dynamixel_sim import SimServo  # noqa: E402
from gimbalsim.rig import HandheldMotion, MotionImuSource, RigTruth, SimServoJoints, joint_limits  # noqa: E402

LIMIT = math.radians(60)


class _Rig:
    """A still base, simulated servos and IMU on one SimulatedClock, targets from the graph."""

    def __init__(self, settings):
        self.clock = SimulatedClock(0.0)
        self.rig = RigModel(pan_range=JointRange(-LIMIT, LIMIT), tilt_range=JointRange(-LIMIT, LIMIT))
        self.servos = [
            SimServo("xl430", 1, clock=self.clock.now, servo_model="ideal"),
            SimServo("xl430", 2, clock=self.clock.now, servo_model="ideal"),
        ]
        self.truth = RigTruth(
            self.rig,
            HandheldMotion(scale=0.0),
            lambda: (self.servos[0].position_rad, self.servos[1].position_rad),
        )
        source = MotionImuSource(self.truth, self.clock, rate=200.0, seed=5).open()
        sink = SimServoJoints(
            self.servos, joint_limits(self.rig), safe="hold"
        ).open()  # hold: the tests run the loop in steps
        self.controller = PointingController(
            self.rig, Stabilise(), SlerpTrajectory(math.radians(180), math.radians(720))
        )
        self.node = Node("gimbalkit", settings).open()
        self.commands = TargetCommands(self.node, timeout=1.0, now=self.clock.now)
        self.loop = ControlLoop(
            source,
            filters.create(filters.DEFAULT, 200.0),
            self.controller,
            sink,
            self.clock,
            LoopSettings(rate_hz=100.0, threaded_sink=False, read_every=0.0, freeze_gc=False),
            observers=[self.commands],
        )
        other = Node("planner", settings).open()
        self.other = other
        self.pubs = {
            "direction": other.publisher("target/direction", graph.VECTOR3_STAMPED),
            "point": other.publisher("target/point", graph.POINT_STAMPED),
            "orientation": other.publisher("target/orientation", graph.QUATERNION_STAMPED),
            "mode": other.publisher("mode", graph.STRING),
        }

    def send(self, topic: str, payload: bytes, expect: str = "accepted") -> None:
        """Publish until the rig has taken (or rejected) one more message."""
        counter = (
            (lambda: self.commands.accepted)
            if expect == "accepted"
            else (lambda: len(self.commands.rejected))
        )
        before = counter()
        deadline = time.monotonic() + 15
        while counter() == before:
            assert time.monotonic() < deadline, f"{topic}: never {expect}"
            self.pubs[topic].put(payload)
            time.sleep(0.05)

    def close(self):
        self.other.close()
        self.node.close()


@pytest.fixture
def sim(settings):
    r = _Rig(settings)
    try:
        yield r
    finally:
        r.close()


def _stamped(kind, frame, xyz, stamp_ns=None):
    stamp_ns = time.time_ns() if stamp_ns is None else stamp_ns
    if kind == "orientation":
        return cdr.encode_quaternion_stamped(cdr.QuaternionStamped(stamp_ns, frame, xyz))
    return cdr.encode_stamped3(cdr.Stamped3(stamp_ns, frame, xyz))


def test_direction_in_base_frame_moves_the_rig(sim):
    sim.loop.run(duration=1.0)  # settle
    sim.send("direction", _stamped("direction", "base_link", (1.0, 1.0, 0.5)))
    sim.loop.run(duration=0.9)  # within the 1 s timeout of the target
    pan, tilt = sim.truth.joints()
    assert math.degrees(pan) == pytest.approx(45.0, abs=1.5)
    assert math.degrees(tilt) == pytest.approx(math.degrees(math.atan2(0.5, math.sqrt(2))), abs=1.5)
    assert sim.controller.mode is sim.commands.graph


def test_orientation_target_sets_the_camera_forward_axis(sim):
    sim.loop.run(duration=0.5)
    # camera attitude in the base frame: yaw -30° (x, y, z, w)
    h = math.radians(-30) / 2
    sim.send("orientation", _stamped("orientation", "base_link", (0.0, 0.0, math.sin(h), math.cos(h))))
    sim.loop.run(duration=0.9)
    pan, tilt = sim.truth.joints()
    assert math.degrees(pan) == pytest.approx(-30.0, abs=1.5) and abs(math.degrees(tilt)) < 1.5


def test_target_beyond_the_limits_is_clamped(sim):
    sim.loop.run(duration=0.5)
    sim.send("direction", _stamped("direction", "base_link", (-1.0, -0.2, 0.0)))
    sim.loop.run(duration=0.9)
    pan, tilt = sim.truth.joints()
    assert abs(pan) <= LIMIT + 1e-3 and abs(tilt) <= LIMIT + 1e-3
    assert sim.loop.stats.clamped > 0


def test_stale_target_falls_back_and_park_mode(sim):
    sim.loop.run(duration=0.5)
    sim.send("direction", _stamped("direction", "base_link", (1.0, 1.0, 0.0)))
    sim.loop.run(duration=0.5)
    assert sim.commands.graph.fresh(sim.clock.now())
    sim.loop.run(duration=2.0)  # the target is older than 1 s: the fallback (stabilise) is followed
    assert not sim.commands.graph.fresh(sim.clock.now())
    q_wb = sim.rig.base_in_world(tuple(sim.loop.q))
    assert sim.commands.graph.target(sim.clock.now(), q_wb) == sim.commands.graph.fallback.target(
        sim.clock.now(), q_wb
    )
    sim.send("mode", cdr.encode_string("park"))
    sim.loop.run(duration=1.5)
    pan, tilt = sim.truth.joints()
    assert abs(math.degrees(pan)) < 1.5 and abs(math.degrees(tilt)) < 1.5


def test_rejected_targets_are_logged_and_ignored(sim, caplog):
    sim.loop.run(duration=0.2)
    sim.send("direction", _stamped("direction", "camera_optical_frame", (1.0, 0.0, 0.0)), expect="rejected")
    assert "unknown frame 'camera_optical_frame'" in sim.commands.rejected[-1]
    sim.send(
        "point", _stamped("point", "map", (1.0, 0.0, 0.0), stamp_ns=time.time_ns() - 5 * 10**9), "rejected"
    )
    assert "old" in sim.commands.rejected[-1]
    sim.send("mode", cdr.encode_string("dance"), expect="rejected")
    assert "unknown mode 'dance'" in sim.commands.rejected[-1]
    sim.loop.run(duration=0.2)
    assert sim.commands.accepted == 0 and isinstance(sim.controller.mode, Stabilise)
    assert any("ROS 2 target rejected" in r.message for r in caplog.records)
