"""The control loop against in-process simulators on an injected clock (deterministic)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gimbalkit.control.loop import (
    END_DURATION,
    END_INTERRUPT,
    END_SERVO,
    END_SOURCE,
    ControlLoop,
    LoopSettings,
    SimulatedClock,
)
from gimbalkit.control.safety import SafetyPolicy


def test_stabilises_the_simulated_rig(sim_rig):
    r = sim_rig()
    st = r.loop.run(duration=8.0)
    assert st.end_reason == END_DURATION and st.cycles == 1600
    s = r.meter.summary()
    # In-process twins with no transport latency: only the one-cycle servo lag remains.
    assert s["pointing_error_rms_deg"] < 0.3
    assert s["pointing_error_max_deg"] < 1.0
    assert st.deadline_misses == 0 and st.servo_errors == 0
    # Joints stayed inside their limits the whole run.
    assert r.sink.writes == 1600


def test_runs_are_deterministic(sim_rig):
    a, b = sim_rig(), sim_rig()
    a.loop.run(duration=3.0)
    b.loop.run(duration=3.0)
    assert a.meter.all_errors == b.meter.all_errors


def test_stale_imu_holds_then_resumes(sim_rig):
    r = sim_rig(safety=SafetyPolicy(imu_lost="hold"))  # never escalates: see test_failsafes.py
    held = {}

    def stall(loop, t, out):
        if abs(t - 3.0) < 1e-9:
            r.source.paused = True
        if abs(t - 4.0) < 1e-9:
            held["writes"] = r.sink.writes
            held["goal"] = [s.get("goal_position") for s in r.servos]
            held["holding"] = loop.holding
        if abs(t - 5.0) < 1e-9:
            assert r.sink.writes == held["writes"]  # nothing commanded while stale
            assert [s.get("goal_position") for s in r.servos] == held["goal"]
            r.source.paused = False

    r.loop.observers.append(stall)
    st = r.loop.run(duration=6.0)
    assert held["holding"] is True
    assert st.stale_events == 1
    # 3.0 s .. 5.0 s without samples, minus the 0.1 s timeout, at 200 Hz.
    assert st.stale_cycles == pytest.approx((2.0 - 0.1) / 0.005, abs=2)
    assert r.loop.holding is False  # resumed
    assert st.safe_state_ok


def test_single_servo_errors_are_counted_and_ridden_through(sim_rig):
    calls = {"n": 0}

    def fail():
        calls["n"] += 1
        return calls["n"] % 50 == 0  # one bus timeout every 50 writes

    r = sim_rig(fail=fail)
    st = r.loop.run(duration=5.0)
    assert st.end_reason == END_DURATION
    assert st.servo_errors == 1000 // 50
    assert st.commands == 1000 - st.servo_errors
    assert "simulated bus timeout" in st.last_servo_error


def test_servo_timeouts_end_in_the_safe_state(sim_rig):
    r = sim_rig(fail=lambda: r.clock.now() > 2.0, max_servo_errors=20)
    st = r.loop.run(duration=10.0)
    assert st.end_reason == END_SERVO
    assert st.consecutive_servo_errors == 20
    assert st.safe_state_ok and r.sink.safe_calls == 1
    assert all(s.get("torque_enable") == 0 for s in r.servos)  # torque off


def test_ctrl_c_leaves_the_servos_safe(sim_rig):
    r = sim_rig(safe="hold")

    def interrupt(loop, t, out):
        if t >= 2.5:
            raise KeyboardInterrupt

    r.loop.observers.append(interrupt)
    st = r.loop.run(duration=10.0)
    assert st.end_reason == END_INTERRUPT and st.safe_state_ok
    # Hold: torque stays on and the goal is the present position.
    for s in r.servos:
        assert s.get("torque_enable") == 1
        assert s.get("goal_position") == round(s.position)


def test_deadline_misses_are_counted_and_slots_skipped(sim_rig):
    r = sim_rig()
    r.loop.observers.append(lambda loop, t, out: r.clock.advance(0.012) if 1.0 <= t < 1.1 else None)
    st = r.loop.run(duration=2.0)
    assert st.deadline_misses >= 5
    # Missed slots are skipped, not burst through: fewer cycles than 400.
    assert st.cycles < 400


def test_source_end_stops_the_loop_safely(tmp_path):
    from gimbalkit import filters
    from gimbalkit.control.kinematics import RigModel
    from gimbalkit.control.modes import PointingController, Stabilise
    from gimbalkit.control.trajectory import SlerpTrajectory
    from gimbalkit.logs.csv_log import write_csv
    from gimbalkit.logs.log_source import LogSource
    from gimbalsim.dynamixel_sim import SimServo
    from gimbalsim.rig import SimServoJoints, joint_limits

    n = 400
    t = np.arange(n) / 200.0
    path = tmp_path / "still.csv"
    write_csv(path, t, np.zeros((n, 3)), np.tile([0, 0, 9.81], (n, 1)), rate=200.0)
    clock = SimulatedClock(0.0)
    src = LogSource(path, speed=1.0, clock=clock.now).open()
    rig = RigModel()
    servos = [SimServo("xl430", i, clock=clock.now, servo_model="ideal") for i in (1, 2)]
    sink = SimServoJoints(servos, joint_limits(rig)).open()
    loop = ControlLoop(
        src,
        filters.create("robust", 200.0),
        PointingController(rig, Stabilise(), SlerpTrajectory(3.0, 10.0)),
        sink,
        clock,
        LoopSettings(threaded_sink=False, read_every=0.0),
    )
    st = loop.run(duration=10.0)
    assert st.end_reason == END_SOURCE and st.samples == n and st.safe_state_ok
    assert loop.report()["end_reason"] == END_SOURCE


def test_threaded_sink_and_status_line(sim_rig):
    r = sim_rig()
    lines = []
    r.loop.settings = LoopSettings(threaded_sink=True, read_every=0.05, status_every=0.5)
    r.loop.status = lines.append
    st = r.loop.run(duration=2.0)
    assert st.commands + st.servo_overwritten >= st.cycles - 1
    assert lines and "rate=" in lines[-1] and "err=" in lines[-1] and "servo_err=0" in lines[-1]
    rep = r.loop.report()
    for key in (
        "cycles",
        "rate_hz",
        "deadline_misses",
        "servo_errors",
        "imu_dropped",
        "compute_median_us",
        "compute_p99_us",
    ):
        assert key in rep


def test_settings_are_validated():
    with pytest.raises(ValueError, match="rate"):
        LoopSettings(rate_hz=0)
    with pytest.raises(ValueError, match="stale"):
        LoopSettings(stale_timeout=0)
    assert math.isfinite(LoopSettings().rate_hz)


def test_a_slow_servo_bus_never_stalls_the_loop(sim_rig):
    import time as _time

    r = sim_rig()
    write = r.sink.write

    def slow_write(pos):
        _time.sleep(0.05)  # a bus ten cycles slow (real seconds; the loop's clock is simulated)
        write(pos)

    r.sink.write = slow_write
    r.loop.settings = LoopSettings(threaded_sink=True, read_every=0.0)
    st = r.loop.run(duration=1.0)
    assert st.cycles == 200 and st.end_reason == END_DURATION
    # The loop kept cycling; the worker sent what it could, newer commands replaced older.
    assert st.commands < st.cycles / 4
    assert st.servo_overwritten > st.cycles / 2
    assert st.safe_state_ok
