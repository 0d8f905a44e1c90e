"""Fixtures of the live-view tests: a deterministic simulated rig on an injected clock, a
view session on a free loopback port, and a plain-``websockets`` client."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest

pytest.importorskip("foxglove")
pytest.importorskip("websockets")
pytest.importorskip("google.protobuf")

from gimbalkit import filters  # noqa: E402
from gimbalkit.control.kinematics import JointRange, RigModel  # noqa: E402
from gimbalkit.control.loop import ControlLoop, LoopSettings, SimulatedClock  # noqa: E402
from gimbalkit.control.modes import PointingController, Stabilise  # noqa: E402
from gimbalkit.control.trajectory import SlerpTrajectory  # noqa: E402
from gimbalkit.devices.sample_tap import SampleTap  # noqa: E402
from gimbalkit.view.loop_view import SinkTap  # noqa: E402
from gimbalkit.view.messages import StampClock  # noqa: E402
from gimbalkit.view.session import ViewSession  # noqa: E402
from gimbalsim.dynamixel_sim import SimServo  # noqa: E402
from gimbalsim.rig import HandheldMotion, MotionImuSource, RigTruth, SimServoJoints, joint_limits  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from foxglove_client import FoxgloveClient  # noqa: E402
from subscriptions import Subscriptions  # noqa: E402


class ViewedRig:
    """A simulated rig (in-process IMU and servos on a SimulatedClock) with the view attached.

    The loop's own state per cycle is kept in :attr:`cycles` (``t -> (q, pan, tilt)``) by
    an observer that runs before the view's, for the tests to compare against.
    """

    def __init__(self, view_kwargs=None, rate=200.0, truth=True):
        self.clock = SimulatedClock(0.0)
        self.rig = RigModel(
            mount=(math.cos(math.pi / 8), 0.0, 0.0, math.sin(math.pi / 8)),
            pan_range=JointRange(math.radians(-170), math.radians(170)),
            tilt_range=JointRange(math.radians(-80), math.radians(80)),
            camera_forward=(math.cos(0.1), 0.0, math.sin(0.1)),
        )
        self.servos = [SimServo("xl430", 1, clock=self.clock.now), SimServo("xl430", 2, clock=self.clock.now)]
        self.truth = RigTruth(
            self.rig,
            HandheldMotion(seed=3),
            lambda: (self.servos[0].position_rad, self.servos[1].position_rad),
        )
        source = MotionImuSource(self.truth, self.clock, rate=400.0, gyro_noise=0.002, acc_noise=0.02, seed=5)
        self.source = SampleTap(source.open())
        self.sink = SinkTap(SimServoJoints(self.servos, joint_limits(self.rig)).open())
        self.filter = filters.create(filters.DEFAULT, 400.0)
        self.subs = Subscriptions()
        self.stamps = StampClock(t_now=0.0)
        kw = {"backlog": 100_000, "max_queue": 100_000, **(view_kwargs or {})}
        self.view = ViewSession(
            ("127.0.0.1", 0), rig=self.rig, truth=truth, stamps=self.stamps, listener=self.subs, **kw
        ).start()
        self.cycles: dict[int, tuple] = {}

        def keep(loop, t, out):
            if out is not None and loop.q is not None:
                self.cycles[self.stamps.ns(t)] = (tuple(float(c) for c in loop.q), out.pan, out.tilt)

        self.loop = ControlLoop(
            self.source,
            self.filter,
            PointingController(self.rig, Stabilise(), SlerpTrajectory(math.radians(180), math.radians(720))),
            self.sink,
            self.clock,
            LoopSettings(rate_hz=rate, threaded_sink=False, read_every=0.02, freeze_gc=False),
            observers=[
                keep,
                self.view.loop_observer(
                    self.rig,
                    self.source,
                    self.sink,
                    truth=self.truth if truth else None,
                    pointing_error=lambda: 0.5,
                ),
            ],
        )

    def client(self, topics=None, read=True) -> FoxgloveClient:
        """A connected, subscribed client (the server has registered its subscriptions)."""
        before = self.subs.count
        c = FoxgloveClient(self.view.url, topics, read=read).start()
        n = len(c.channels) if topics is None else len(set(topics))
        assert self.subs.wait(before + n), "the server never registered the subscriptions"
        return c

    def close(self):
        self.view.close()


@pytest.fixture
def viewed_rig():
    """Factory of :class:`ViewedRig` objects, closed after the test."""
    made = []

    def make(**kw):
        r = ViewedRig(**kw)
        made.append(r)
        return r

    yield make
    for r in made:
        r.close()
