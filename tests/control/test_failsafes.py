"""The loop's failsafes: a lost IMU escalates and resumes (simulated time), servo faults end
the run, and shutdown is bounded whatever the bus does (real SDK on the twin's process)."""

from __future__ import annotations

import math
import os
import signal
import threading
import time

import numpy as np
import pytest

from gimbalkit import filters
from gimbalkit.control.cycle_stats import CycleTimes
from gimbalkit.control.kinematics import JointRange, RigModel
from gimbalkit.control.loop import END_SERVO, ControlLoop, LoopSettings, MonotonicClock
from gimbalkit.control.modes import PointingController, Stabilise
from gimbalkit.control.safety import SafetyPolicy
from gimbalkit.control.trajectory import SlerpTrajectory
from gimbalkit.devices.dynamixel import DynamixelBus, DynamixelJoints, JointSpec
from gimbalkit.devices.sample import Sample
from gimbalkit.devices.source import Source


def _gap(r, start: float, end: float):
    """An observer that pauses the simulated IMU between ``start`` and ``end`` s."""

    def obs(loop, t, out):
        r.source.paused = start <= t < end

    return obs


def test_imu_lost_holds_then_parks_then_resumes(sim_rig):
    r = sim_rig(safety=SafetyPolicy(imu_lost="park", failsafe_timeout=0.5, park_rate=2.0))
    seen = {}

    def probe(loop, t, out):
        if abs(t - 5.9) < 1e-9:
            seen["goals"] = [s.get("goal_position") for s in r.servos]

    r.loop.observers += [_gap(r, 3.0, 6.0), probe]
    st = r.loop.run(duration=7.0)
    events = [(e.reason.split(" for ")[0], e.action) for e in st.failsafes]
    assert events == [("imu lost", "hold"), ("imu lost", "park"), ("imu back", "resume")]
    lost, park, back = st.failsafes
    # Counted from the last sample (t = 3.0), the hold from the stale timeout (0.1 s).
    assert lost.t == pytest.approx(3.1, abs=0.02) and park.t == pytest.approx(3.5, abs=0.02)
    assert back.t == pytest.approx(6.0, abs=0.02)
    # Parked at joint 0 (servo 0 rad = the centre, 2048 ticks) before the IMU came back.
    assert seen["goals"] == pytest.approx([2048, 2048], abs=1)
    assert r.loop.holding is False and st.safe_state_ok
    assert r.loop.report()["failsafes"][1]["action"] == "park"


def test_imu_lost_exit_ends_the_run_in_the_safe_state(sim_rig):
    r = sim_rig(safety=SafetyPolicy(imu_lost="exit", failsafe_timeout=0.3))
    r.loop.observers.append(_gap(r, 2.0, 99.0))
    st = r.loop.run(duration=10.0)
    assert st.end_reason == "failsafe: imu lost"
    assert st.t_end == pytest.approx(2.3, abs=0.05)
    assert st.safe_state_ok and r.sink.safe_calls == 1
    assert [e.action for e in st.failsafes] == ["hold", "exit"]


def test_imu_lost_torque_off_uses_the_sinks_safe_state_without_torque_off(sim_rig):
    r = sim_rig(safety=SafetyPolicy(imu_lost="torque-off", failsafe_timeout=0.3))
    r.loop.observers.append(_gap(r, 2.0, 3.0))
    st = r.loop.run(duration=4.0)
    assert [e.action for e in st.failsafes] == ["hold", "torque off", "resume"]
    assert r.sink.safe_calls == 2  # the escalation, then the end of the run


def test_hold_never_escalates(sim_rig):
    r = sim_rig(safety=SafetyPolicy(imu_lost="hold", failsafe_timeout=0.1))
    r.loop.observers.append(_gap(r, 1.0, 4.0))
    st = r.loop.run(duration=5.0)
    assert [e.action for e in st.failsafes] == ["hold", "resume"]


def test_cycle_statistics_are_fixed_memory_and_within_resolution():
    rng = np.random.default_rng(1)
    d = rng.lognormal(math.log(200e-6), 0.6, 50_000)
    c = CycleTimes()
    size = c.counts.nbytes
    for x in d:
        c.add(float(x))
    assert c.counts.nbytes == size < 10_000
    assert c.count == d.size and c.max == d.max() and c.mean == pytest.approx(d.mean(), rel=1e-12)
    for p in (50, 99, 99.9):
        assert c.percentile(p) == pytest.approx(np.percentile(d, p), rel=0.02)


# ------------------------------------------------------- end to end, real SDK ---


class StillImu(Source):
    """A level, still IMU at 200 Hz on the host clock (the loop only needs samples)."""

    def __init__(self):
        super().__init__()
        self.info.rate_hz = 200.0
        self._t = None

    def open(self):
        self._t = time.monotonic()
        return self

    def close(self):
        pass

    def read(self, timeout=None):
        now = time.monotonic()
        out = []
        while self._t + 0.005 <= now:
            self._t += 0.005
            out.append(Sample(self._t, np.zeros(3), np.array([0.0, 0.0, 9.81])))
            self.counters.frames += 1
        return out


def _loop(port, *, max_servo_errors=3, safe_state_timeout=3.0):
    rig = RigModel(pan_range=JointRange(-2.0, 2.0), tilt_range=JointRange(-1.0, 1.0))
    bus = DynamixelBus(port, baud=1_000_000, latency_ms=20)
    sink = DynamixelJoints(bus, [JointSpec("pan", 1), JointSpec("tilt", 2)], watchdog=0.5)
    sink.open()
    loop = ControlLoop(
        StillImu().open(),
        filters.create(filters.DEFAULT, 200.0),
        PointingController(rig, Stabilise(), SlerpTrajectory(1.0, 4.0)),
        sink,
        MonotonicClock(),
        LoopSettings(
            rate_hz=100.0,
            read_every=0.05,
            freeze_gc=False,
            safety=SafetyPolicy(max_servo_errors=max_servo_errors, safe_state_timeout=safe_state_timeout),
        ),
    )
    return loop, sink


def _once_after(seconds, fn):
    done = []

    def obs(loop, t, out):
        if not done and t - loop.stats.t_start >= seconds:
            done.append(True)
            fn()

    return obs


@pytest.mark.slow
def test_a_hardware_alert_ends_the_run_in_the_safe_state(dynamixel_child):
    loop, sink = _loop(dynamixel_child.port)
    loop.observers.append(_once_after(0.5, lambda: dynamixel_child.command("inject 2 hardware_error=0x20")))
    try:
        st = loop.run(duration=30.0)
    finally:
        sink.close()
    assert st.end_reason == END_SERVO and st.hardware_alerts >= 1
    assert "servo hardware alert" in st.failsafes[-1].reason and "overload" in st.failsafes[-1].reason
    assert st.failsafes[-1].action == "safe state, exit"
    assert st.safe_state_ok  # torque off is accepted even by a servo in alarm
    assert st.t_end - st.t_start < 20.0


@pytest.mark.slow
def test_lost_read_backs_trip_max_servo_errors(dynamixel_child):
    """Sync writes never fail; the loop trips on read-backs that keep timing out (before:
    ``max_servo_errors`` never tripped)."""
    loop, sink = _loop(dynamixel_child.port, max_servo_errors=3)
    loop.observers.append(_once_after(0.5, lambda: dynamixel_child.command("inject 2 no_reply=always")))
    try:
        st = loop.run(duration=30.0)
    finally:
        dynamixel_child.command("clear")
        sink.close()
    assert st.end_reason == END_SERVO
    reasons = [e.reason for e in st.failsafes]
    assert any(r.startswith("servo read-back lost") for r in reasons)
    assert st.consecutive_read_errors >= 3 and st.read_errors >= 3
    # Servo 2 stays silent, so its torque off cannot be confirmed: the report says so.
    assert st.safe_state_ok is False and reasons[-1] == "safe state not confirmed"


@pytest.mark.slow
def test_shutdown_is_bounded_when_the_bus_stops(dynamixel_child):
    """The twin is SIGSTOPped mid-run: the run still ends, says the safe state could not
    be confirmed, and closing the joints returns (before: it never did)."""
    loop, sink = _loop(dynamixel_child.port, safe_state_timeout=3.0)
    loop.observers.append(_once_after(0.5, lambda: os.kill(dynamixel_child.proc.pid, signal.SIGSTOP)))
    t0 = time.monotonic()
    st = loop.run(duration=1.5)
    closed = threading.Event()
    threading.Thread(target=lambda: (_close_quietly(sink), closed.set()), daemon=True).start()
    assert closed.wait(60.0)
    assert time.monotonic() - t0 < 60.0
    assert st.safe_state_ok is False
    assert st.failsafes[-1].reason == "safe state not confirmed"
    assert "not confirmed" in st.last_servo_error or "failed" in st.last_servo_error


def _close_quietly(sink):
    try:
        sink.close()
    except Exception:  # the bus is stopped: closing reports it, and returns
        pass


# ------------------------------------------------------------------ [safety] ---

_BASE = {"source": {"uri": "serial:/dev/ttyUSB0"}, "servos": {"uri": "dynamixel:/dev/ttyUSB1?ids=1,2"}}


def test_safety_table_parses_and_maps_park_to_servo_angles():
    from gimbalkit.config import parse_config
    from gimbalkit.control.rig import Rig

    cfg = parse_config(
        {
            **_BASE,
            "kinematics": {"pan": {"zero_offset_deg": 10.0, "direction": -1}},
            "safety": {"imu_lost": "torque-off", "failsafe_timeout_s": 1.5, "park_deg": [20.0, -5.0]},
        }
    )
    assert cfg.safety.imu_lost == "torque-off" and cfg.safety.failsafe_timeout == 1.5
    assert cfg.park == pytest.approx((math.radians(20.0), math.radians(-5.0)))
    policy = Rig(cfg).safety_policy()
    model = cfg.rig_model()
    assert policy.park == pytest.approx(
        (model.pan_servo.to_servo(math.radians(20.0)), model.tilt_servo.to_servo(math.radians(-5.0)))
    )
    assert parse_config(_BASE).safety == SafetyPolicy()


@pytest.mark.parametrize(
    "table, words",
    [
        ({"imu_lost": "panic"}, ["safety.imu_lost", "park, torque-off, exit"]),
        ({"failsafe_timeout_s": 0}, ["safety.failsafe_timeout_s", "> 0"]),
        ({"max_servo_errors": 2.5}, ["safety.max_servo_errors", "whole number"]),
        ({"park_deg": [1.0]}, ["safety.park_deg"]),
        ({"explode": True}, ["explode"]),
    ],
)
def test_safety_table_errors_name_the_key(table, words):
    from gimbalkit.config import parse_config
    from gimbalkit.errors import ConfigError

    with pytest.raises(ConfigError) as info:
        parse_config({**_BASE, "safety": table})
    for w in words:
        assert w in str(info.value)


def test_the_rig_gives_its_loop_the_configs_safety_even_with_caller_settings():
    """``gimbalkit run`` passes its own LoopSettings: the config's [safety] still applies."""
    from gimbalkit.config import parse_config
    from gimbalkit.control.rig import Rig

    cfg = parse_config({**_BASE, "safety": {"imu_lost": "exit", "max_servo_errors": 4}})
    rig = Rig(cfg)
    rig.source = StillImu().open()  # the devices a real open() would have built
    rig.filter = filters.create(filters.DEFAULT, 200.0)
    loop = rig.loop(settings=LoopSettings(rate_hz=50.0))
    assert loop.settings.rate_hz == 50.0
    assert loop.settings.policy.imu_lost == "exit" and loop.settings.servo_error_limit == 4
    own = rig.loop(settings=LoopSettings(safety=SafetyPolicy(imu_lost="hold")))
    assert own.settings.policy.imu_lost == "hold"
