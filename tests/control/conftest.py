"""Fixtures for the control tests: a simulated rig on an injected clock (no ptys, no threads)."""

from __future__ import annotations

import math

import pytest

from gimbalkit import filters
from gimbalkit.control.kinematics import JointRange, RigModel
from gimbalkit.control.loop import ControlLoop, LoopSettings, SimulatedClock
from gimbalkit.control.modes import PointingController, Stabilise
from gimbalkit.control.safety import SafetyPolicy
from gimbalkit.control.trajectory import SlerpTrajectory
from gimbalsim.dynamixel_sim import SimServo
from gimbalsim.rig import (
    HandheldMotion,
    MotionImuSource,
    PointingErrorMeter,
    RigTruth,
    SimServoJoints,
    joint_limits,
)


class SimRig:
    """Everything a deterministic loop run needs, stepping on one SimulatedClock."""

    def __init__(
        self,
        rig=None,
        motion=None,
        safe="torque-off",
        fail=None,
        rate=200.0,
        imu_rate=200.0,
        mode=None,
        stale_timeout=0.1,
        max_servo_errors=100,
        safety=None,
    ):
        self.clock = SimulatedClock(0.0)
        self.rig = rig or RigModel(
            mount=(math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)),
            pan_range=JointRange(math.radians(-170), math.radians(170)),
            tilt_range=JointRange(math.radians(-80), math.radians(80)),
        )
        self.servos = [
            SimServo("xl430", 1, clock=self.clock.now, servo_model="ideal"),
            SimServo("xl430", 2, clock=self.clock.now, servo_model="ideal"),
        ]
        self.truth = RigTruth(
            self.rig,
            motion or HandheldMotion(seed=3),
            lambda: (self.servos[0].position_rad, self.servos[1].position_rad),
        )
        self.source = MotionImuSource(
            self.truth, self.clock, rate=imu_rate, gyro_noise=0.002, acc_noise=0.02, seed=5
        ).open()
        self.sink = SimServoJoints(self.servos, joint_limits(self.rig), safe=safe, fail=fail).open()
        self.filter = filters.create(filters.DEFAULT, imu_rate)
        self.controller = PointingController(
            self.rig, mode or Stabilise(), SlerpTrajectory(math.radians(180), math.radians(720))
        )
        self.meter = PointingErrorMeter(self.truth, warmup=2.0, t_start=0.0)
        self.loop = ControlLoop(
            self.source,
            self.filter,
            self.controller,
            self.sink,
            self.clock,
            LoopSettings(
                rate_hz=rate,
                threaded_sink=False,
                read_every=0.0,
                stale_timeout=stale_timeout,
                max_servo_errors=max_servo_errors,
                safety=safety or SafetyPolicy(),
            ),
            observers=[self.meter],
        )


@pytest.fixture
def sim_rig():
    """Factory of :class:`SimRig` objects."""
    return SimRig
