"""DynamixelJoints: rad <-> ticks, limits before sending, open sequence, error tolerance."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from gimbalkit.devices import open_sink, open_source
from gimbalkit.devices.dynamixel import (
    MODELS,
    DynamixelBus,
    DynamixelCommError,
    DynamixelHardwareError,
    DynamixelJoints,
    DynamixelModelError,
    JointSpec,
    profile_units,
)
from gimbalkit.devices.sink import JointLimitError, JointLimits, JointSink

from .conftest import BAUD, wait_for

X, AX = MODELS["xl430"], MODELS["ax12"]

models = st.sampled_from([X, AX])
directions = st.sampled_from([1, -1])
offsets = st.floats(-200, 200, allow_nan=False)


def test_scale_facts():
    # e-Manual: 4096 per revolution, 2048 centre (X); 1024 per 300 deg, 512 centre (AX).
    j = JointSpec("pan", 1)
    assert j.ticks_exact(math.pi / 2, X) == 2048 + 1024
    assert j.ticks_exact(math.radians(150), AX) == pytest.approx(512 + 512)
    assert j.to_rad(2048, X) == 0 and j.to_rad(512, AX) == 0
    assert X.rad_per_tick == pytest.approx(math.radians(0.088), rel=0.01)
    assert AX.rad_per_tick == pytest.approx(math.radians(0.29), rel=0.02)


@given(models, directions, offsets, st.integers(0, 4095))
def test_ticks_to_rad_to_ticks_is_exact(model, direction, offset, ticks):
    ticks = min(ticks, model.position_range[1])
    j = JointSpec("j", 1, direction, offset)
    assert round(j.ticks_exact(j.to_rad(ticks, model), model)) == ticks


@given(models, directions, offsets, st.floats(-2.5, 2.5))
def test_rad_to_ticks_to_rad_within_half_a_tick(model, direction, offset, rad):
    j = JointSpec("j", 1, direction, offset)
    t = round(j.ticks_exact(rad, model))
    assert abs(j.to_rad(t, model) - rad) <= 0.5 * model.rad_per_tick + 1e-12


@settings(max_examples=300)
@given(models, directions, st.floats(-100, 100), st.floats(-2.4, 0), st.floats(0.01, 2.4), st.floats(-4, 4))
def test_limits_never_exceeded_after_quantisation(model, direction, offset, lo, width, cmd):
    hi = min(lo + width, 2.4)
    assume(hi - lo > 2 * model.rad_per_tick)
    limits = JointLimits(lo, hi)
    j = JointSpec("j", 1, direction, offset, limits)
    try:
        window = j.tick_window(model)
    except ValueError:
        return  # limits outside the servo's range are refused at construction
    ticks = j.to_ticks(cmd, model)
    assert window[0] <= ticks <= window[1]
    assert model.position_range[0] <= ticks <= model.position_range[1]
    back = j.to_rad(ticks, model)
    assert lo - 1e-9 <= back <= hi + 1e-9  # the sent goal is inside the limits
    if lo <= cmd <= hi:
        assert abs(back - cmd) <= model.rad_per_tick + 1e-9


def test_limits_outside_the_servo_range_are_refused():
    bus = DynamixelBus("/dev/null", baud=BAUD)
    with pytest.raises(ValueError, match="joint 'tilt'.*outside XL430-W250's position range"):
        DynamixelJoints(bus, [JointSpec("tilt", 2, limits=JointLimits(-4.0, 1.0))], model="xl430")
    with pytest.raises(ValueError, match="duplicate servo ids"):
        DynamixelJoints(bus, [JointSpec("a", 1), JointSpec("b", 1)])
    with pytest.raises(ValueError, match="Protocol 1.0"):
        DynamixelJoints(bus, [JointSpec("a", 1)], model="ax12")


def test_profile_units_from_si():
    # 0.229 rpm per unit: 1 rev/s = 60 rpm -> 262 units; 214.577 rev/min^2 per unit.
    vel, acc = profile_units(X, 2 * math.pi, 2 * math.pi)
    assert vel == round(60 / 0.229) and acc == round(3600 / 214.577)
    assert profile_units(X, 0.0, 0.0) == (0, 0)  # 0 = unlimited
    assert profile_units(X, 1e-6, None) == (1, None)  # slow never becomes unlimited
    assert profile_units(AX, 2 * math.pi, 5.0) == (round(60 / 0.111), None)


@pytest.fixture
def joints(sim_x):
    j = DynamixelJoints(
        DynamixelBus(sim_x.port, baud=BAUD),
        [
            JointSpec("pan", 1, limits=JointLimits(-2.0, 2.0)),
            JointSpec("tilt", 2, direction=-1, zero_offset_ticks=100, limits=JointLimits(-0.8, 1.2)),
        ],
        model="xl430",
        profile_velocity=math.radians(180),
        profile_acceleration=math.radians(1000),
        max_consecutive_errors=2,
    )
    with j:
        yield j


def test_open_configures_servos(joints, sim_x):
    assert isinstance(joints, JointSink)
    s1, s2 = sim_x.servo(1), sim_x.servo(2)
    assert s1.torque and s2.torque and s1.get("operating_mode") == 3
    assert s1.get("profile_velocity") == profile_units(X, math.radians(180))[0]
    assert s1.get("profile_acceleration") == profile_units(X, None, math.radians(1000))[1]
    # Joint limits are mirrored in the servos' own position limits (EEPROM, torque off).
    lo, hi = joints.joints[1].tick_window(X)
    assert (s2.get("min_position_limit"), s2.get("max_position_limit")) == (lo, hi)
    # tilt: raw 2048, direction -1, zero 100 ticks above the centre -> +100 ticks of angle.
    assert np.allclose(joints.read(), [0.0, 100 * X.rad_per_tick])


def test_write_reaches_the_true_angles(joints, sim_x):
    joints.write([0.4, -0.3])
    # The sync write has no reply: wait (with a deadline) for the servos to get there.
    assert wait_for(lambda: np.allclose(joints.read(), [0.4, -0.3], atol=X.rad_per_tick), step=0.02)
    assert wait_for(lambda: not (sim_x.servo(1).moving or sim_x.servo(2).moving), step=0.02)
    assert np.allclose(joints.read(), [0.4, -0.3], atol=X.rad_per_tick)
    assert sim_x.servo(1).position_rad == pytest.approx(0.4, abs=X.rad_per_tick)
    # tilt has direction -1 and a +100-tick zero offset: the horn turns the other way.
    assert sim_x.servo(2).position_rad == pytest.approx(0.3 + 100 * X.rad_per_tick, abs=X.rad_per_tick)


def test_out_of_limit_command_sends_nothing(joints, sim_x):
    joints.read()  # a round trip: every packet before it is counted
    n0 = sim_x.counters["packets"]
    goal0 = sim_x.servo(2).get("goal_position")
    with pytest.raises(JointLimitError, match="'tilt'"):
        joints.write([0.0, 1.3])
    with pytest.raises(ValueError, match="not finite"):
        joints.write([float("nan"), 0.0])
    with pytest.raises(ValueError, match="shape"):
        joints.write([0.0])
    joints.read()  # a round trip again: only its own packet is new
    assert sim_x.counters["packets"] == n0 + 1 and sim_x.servo(2).get("goal_position") == goal0


def test_single_errors_are_absorbed_then_raised(joints, sim_x):
    good = joints.read()
    sim_x.inject(2, no_reply=True)
    for _ in range(2):  # max_consecutive_errors=2: reuse the last good position
        assert np.array_equal(joints.read(), good)
    assert joints.errors["tilt"].timeouts == 2 and joints.errors["pan"].total == 0
    with pytest.raises(DynamixelCommError, match="servo 2"):
        joints.read()
    sim_x.clear_faults()
    joints.read()
    assert joints.errors["tilt"].consecutive == 0


def test_hardware_alert_raises_from_read(joints, sim_x):
    sim_x.inject(1, hardware_error=0x04)
    with pytest.raises(DynamixelHardwareError, match="servo 1.*overheating"):
        joints.read()
    assert not sim_x.servo(1).torque  # overheating is a Shutdown bit: torque dropped


def test_safe_state_torque_off_on_close(sim_x):
    j = open_sink(f"dynamixel:{sim_x.port}?ids=1,2&baud={BAUD}")
    with j:
        assert sim_x.servo(1).torque
    assert not sim_x.servo(1).torque and not sim_x.servo(2).torque
    j.close()  # twice is fine


def test_safe_state_hold_keeps_torque_and_position(sim_x):
    # 10 °/s: the 57° move takes over 5 s, so the hold below always lands mid-move.
    with open_sink(f"dynamixel:{sim_x.port}?ids=1,2&safe=hold&profile_velocity_dps=10") as j:
        s1 = sim_x.servo(1)
        start = s1.get("present_position")
        j.write([1.0, 1.0])
        assert wait_for(lambda: s1.get("goal_position") != start)
        target = s1.get("goal_position")
        assert wait_for(lambda: s1.moving and abs(s1.get("present_position") - start) > 5)
        j.safe_state()
        assert wait_for(lambda: s1.get("goal_position") != target)  # the hold reached it
        held = s1.get("goal_position")
        assert abs(held - s1.get("present_position")) < 60
        j.read()  # a round trip: nothing else was sent that moved the goal again
        assert s1.get("goal_position") == held
    assert sim_x.servo(1).torque


def test_open_sink_keys_and_errors(sim_x):
    j = open_sink(
        f"dynamixel:{sim_x.port}?ids=1,2&model=xl430&names=yaw,pitch"
        "&directions=1,-1&offsets_deg=0,90&limits_deg=-170:170,-45:45&read=bulk"
    )
    assert j.names == ("yaw", "pitch") and j.joints[1].direction == -1
    assert j.joints[1].zero_offset_ticks == pytest.approx(1024)
    assert j.limits[1].upper == pytest.approx(math.radians(45))
    assert j.bus.read_method == "bulk"
    assert open_sink("dynamixel:/dev/x?ids=3,4,5").names == ("servo3", "servo4", "servo5")
    assert open_sink("dynamixel:/dev/x?ids=1&model=ax12").bus.protocol == 1.0
    for bad, match in [
        ("dynamixel:/dev/x?ids=1,2&speed=3", "unknown parameter 'speed'"),
        ("dynamixel:/dev/x", "'ids' is required"),
        ("dynamixel:/dev/x?ids=1,2&directions=1", "'directions' needs 2"),
        ("dynamixel:/dev/x?ids=1&limits_deg=10", "limits_deg='10'.*LOW:HIGH"),
        ("dynamixel:/dev/x?ids=1&baud=12345", "baud 12345"),
        ("dynamixel:/dev/x?ids=1&model=mx28", "'model'.*mx28"),
        ("dynamixel:/dev/x?ids=1&safe=park", "safe state"),
        ("serial:/dev/x?ids=1", "names a sample source, not a servo sink"),
    ]:
        with pytest.raises(ValueError, match=match):
            open_sink(bad)
    with pytest.raises(ValueError, match="names a servo sink, not a source"):
        open_source("dynamixel:/dev/x?ids=1")


def test_ax12_joints(sim_ax):
    with open_sink(
        f"dynamixel:{sim_ax.port}?ids=1,2&protocol=1.0&limits_deg=-100:100,-100:100&profile_velocity_dps=600"
    ) as j:
        s1 = sim_ax.servo(1)
        lo, hi = j.joints[0].tick_window(AX)
        assert (s1.get("cw_angle_limit"), s1.get("ccw_angle_limit")) == (lo, hi)
        j.write([math.radians(90), math.radians(-45)])
        assert wait_for(lambda: np.allclose(np.degrees(j.read()), [90, -45], atol=0.3), step=0.05)


def test_failed_open_names_the_servo_and_releases_the_port(sim_x):
    j = open_sink(f"dynamixel:{sim_x.port}?ids=1,3")
    with pytest.raises(DynamixelCommError, match="servo 3: ping"):
        j.open()
    assert not j.bus.is_open
    j2 = open_sink(f"dynamixel:{sim_x.port}?ids=1,2&model=xm430")
    with pytest.raises(DynamixelModelError, match="servo 1.*found model 1060"):
        j2.open()


@pytest.mark.parametrize("fault", ["no_reply", "corrupt"])
def test_open_and_close_ask_again_for_a_status_lost_on_the_line(sim_x, fault):
    # One lost (or late: the SDK's 34 ms status timeout runs on the host's clock) or
    # corrupt status packet at open is asked for again; the servo is then configured.
    sim_x.inject(2, **{fault: 1})
    with open_sink(f"dynamixel:{sim_x.port}?ids=1,2") as j:
        c = j.errors["tilt"]
        assert (c.timeouts, c.corrupt) == ((1, 0) if fault == "no_reply" else (0, 1))
        assert sim_x.servo(2).torque
        sim_x.inject(1, **{fault: 1})  # the safe state's torque off is asked for again too
    assert not sim_x.servo(1).torque and not sim_x.servo(2).torque
    # A servo that never answers fails every try, and names itself.
    sim_x.inject(2, no_reply=True)
    j = open_sink(f"dynamixel:{sim_x.port}?ids=1,2")
    with pytest.raises(DynamixelCommError, match="servo 2"):
        j.open()
    assert j.bus.errors[2].timeouts == DynamixelJoints.STATUS_TRIES


@pytest.fixture(scope="module")
def shared_sim():
    from gimbalsim.dynamixel_sim import DynamixelBusSim

    with DynamixelBusSim(ids=(1, 2), model="xl430", baud=BAUD, servo_model="ideal") as sim:
        yield sim


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(-3.5, 3.5), st.floats(-3.5, 3.5)), min_size=1, max_size=5))
def test_limits_never_exceeded_on_the_bus(shared_sim, commands):
    limits = (JointLimits(-1.5, 1.0), JointLimits(-0.5, 0.7))
    # latency_ms: a status timeout of ~1 s, so a simulator thread starved by a loaded
    # machine answers late rather than never; no exchange here is meant to time out.
    j = DynamixelJoints(
        DynamixelBus(shared_sim.port, baud=BAUD, latency_ms=500),
        [JointSpec("pan", 1, -1, 37.5, limits[0]), JointSpec("tilt", 2, 1, -80, limits[1])],
        write_servo_limits=False,
    )
    windows = [spec.tick_window(X) for spec in j.joints]

    def goals_on_the_bus():
        # READ round trips: the simulator handles packets in order, so once both answers
        # are in, everything sent before them has been applied (no waiting on time).
        return [j.bus.read(sid, "goal_position") for sid in (1, 2)]

    with j:
        for cmd in commands:
            before = goals_on_the_bus()
            packets = shared_sim.counters["packets"]
            inside = all(lim.lower <= c <= lim.upper for lim, c in zip(limits, cmd))
            if inside:
                j.write(cmd)
            else:
                with pytest.raises(JointLimitError):
                    j.write(cmd)
            after = goals_on_the_bus()
            # One SYNC_WRITE for a command inside the limits, nothing for a refused one
            # (the two READs of goals_on_the_bus aside).
            assert shared_sim.counters["packets"] - packets - 2 == (1 if inside else 0)
            for k, sid in enumerate((1, 2)):
                goal = shared_sim.servo(sid).get("goal_position")
                assert goal == after[k]
                assert windows[k][0] <= goal <= windows[k][1] or goal == before[k]
                if not inside:
                    assert goal == before[k]  # a refused command sent nothing
