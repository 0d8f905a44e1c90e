"""Failsafes of the Dynamixel bus over the real SDK: bounded writes, the Bus Watchdog, fault
commands on the simulator's stdin, and error statuses that carry no data."""

from __future__ import annotations

import os
import signal
import time

import pytest

from gimbalkit.devices import open_sink
from gimbalkit.devices.dynamixel import DynamixelBus, DynamixelJoints, JointSpec
from gimbalkit.devices.dynamixel.errors import (
    DynamixelCommError,
    DynamixelHardwareError,
    DynamixelStatusError,
)
from gimbalkit.errors import ConfigError
from gimbalsim.dynamixel_sim import DynamixelBusSim, fault_command

from .conftest import wait_for

BAUD = 1_000_000
#: Adapter latency the status timeout allows, ms: ~200 ms, so that a loaded 2-core machine
#: never turns a slow reply of the simulator into a timeout (no test here expects one).
LATENCY = 100


def test_every_port_the_sdk_opens_has_a_write_timeout(sim_x):
    bus = DynamixelBus(sim_x.port, baud=BAUD, latency_ms=LATENCY, write_timeout=0.25).open()
    try:
        assert bus._port.ser.write_timeout == 0.25
        assert bus._port.ser.timeout == 0  # reads never block: the SDK's packet timeout bounds them
        bus._port.setBaudRate(BAUD)  # the SDK reopens the port here
        assert bus._port.ser.write_timeout == 0.25
    finally:
        bus.close()


def test_a_stopped_bus_fails_writes_instead_of_blocking(dynamixel_child):
    """The far end stops draining (SIGSTOP): the pty fills, and a write fails after the
    write timeout (before: pyserial's write blocked for ever, holding the bus)."""
    joints = DynamixelJoints(
        DynamixelBus(dynamixel_child.port, baud=BAUD, latency_ms=LATENCY), [JointSpec("pan", 1)]
    )
    joints.open()
    os.kill(dynamixel_child.proc.pid, signal.SIGSTOP)
    try:
        t0 = time.monotonic()
        with pytest.raises(DynamixelCommError, match="port I/O error"):
            for _ in range(200_000):  # a pty buffer holds a few kB
                joints.write([0.0])
        assert time.monotonic() - t0 < 60.0
        # Another thread's exchange cannot wait for ever either.
        assert joints.bus.errors[1].comm >= 1
    finally:
        os.kill(dynamixel_child.proc.pid, signal.SIGCONT)
        joints.bus.close()


def test_bus_watchdog_stops_a_servo_the_host_stopped_talking_to(sim_x):
    bus = DynamixelBus(sim_x.port, baud=BAUD, latency_ms=LATENCY).open()
    try:
        bus.write(1, "profile_velocity", 20)  # slow: ~4.6 rpm, a quarter turn takes seconds
        bus.write(1, "torque_enable", 1)
        assert bus.set_watchdog([1], 0.1) == 5  # 5 x 20 ms
        bus.write_positions({1: 3000})
        servo = sim_x.servo(1)
        assert wait_for(lambda: servo.watchdog_tripped)
        stopped = servo.position
        assert 2048 < stopped < 3000  # stopped on the way, not at the goal
        assert not servo.moving and servo.torque
        assert bus.read(1, "bus_watchdog") == -1
        assert bus.watchdog_tripped(1)
        with pytest.raises(DynamixelStatusError, match="range"):
            bus.write(1, "goal_position", 3000)  # Goal items are read-only while tripped
        bus.set_watchdog([1], 0.5)  # writes 0 (clears), then arms again
        assert bus.read(1, "bus_watchdog") == 25
        bus.write(1, "goal_position", 3000)
    finally:
        bus.close()


def test_joints_arm_the_watchdog_and_rearm_it_after_a_silence(sim_x):
    joints = DynamixelJoints(
        DynamixelBus(sim_x.port, baud=BAUD, latency_ms=LATENCY), [JointSpec("pan", 1)], watchdog=0.1
    )
    joints.open()
    try:
        assert sim_x.servo(1).get("bus_watchdog") == 5
        assert wait_for(lambda: sim_x.servo(1).watchdog_tripped)
        joints.write([0.3])  # the host talks again: cleared, re-armed, the goal accepted
        assert joints.watchdog_trips == 1
        assert sim_x.servo(1).get("bus_watchdog") == 5
        goal = joints.joints[0].to_ticks(0.3, joints.model)
        # SYNC_WRITE gets no reply: wait for the simulator thread to have handled it.
        assert wait_for(lambda: sim_x.servo(1).get("goal_position") == goal)
    finally:
        joints.close()


def test_a_trip_the_host_did_not_cause_is_found_by_the_read_back_and_rearmed(sim_x):
    # The servo saw a silence the host never made (an adapter holding bytes back; in the
    # demo, its twin's process not scheduled for 0.5 s on a loaded machine): sync writes
    # get no status, so before, every later goal was refused for the rest of the run.
    joints = DynamixelJoints(
        DynamixelBus(sim_x.port, baud=BAUD, latency_ms=LATENCY), [JointSpec("pan", 1)], watchdog=0.5
    )
    joints.open()
    try:
        servo = sim_x.servo(1)
        servo.set("bus_watchdog", -1)  # tripped, as the servo's own clock saw it
        goal = joints.joints[0].to_ticks(0.3, joints.model)
        joints.write([0.3])  # the host was never silent: no re-arm on the write side
        joints.read()  # the read-back asks, re-arms (and is a round trip: the write was handled)
        assert servo.get("goal_position") != goal  # that goal was refused while tripped
        assert joints.watchdog_trips == 1 and servo.get("bus_watchdog") == 25
        joints.write([0.3])
        assert wait_for(lambda: servo.get("goal_position") == goal)
    finally:
        joints.close()


def test_fault_commands_on_the_simulators_stdin(dynamixel_child):
    bus = DynamixelBus(dynamixel_child.port, baud=BAUD, latency_ms=LATENCY).open()
    try:
        assert bus.ping(1) == 1060
        assert dynamixel_child.command("inject 2 no_reply=always") == "# ok: servo 2: no_reply=always"
        positions, failures = bus.read_positions([1, 2])
        assert 1 in positions and isinstance(failures[2], DynamixelCommError) and failures[2].is_timeout
        assert dynamixel_child.command("clear 2") == "# ok: cleared servo 2"
        assert set(bus.read_positions([1, 2])[0]) == {1, 2}
        assert dynamixel_child.command("inject 2 hardware_error=0x20").startswith("# ok")
        _, failures = bus.read_positions([1, 2])
        assert isinstance(failures[2], DynamixelHardwareError) and "overload" in str(failures[2])
        assert dynamixel_child.command("clear").startswith("# ok: cleared every servo")
        assert dynamixel_child.command("inject 9 no_reply=1").startswith("# error")
        assert dynamixel_child.command("inject 1 volume=11").startswith("# error")
        assert dynamixel_child.command("explode").startswith("# error")
    finally:
        bus.close()


def test_fault_command_parser():
    with DynamixelBusSim(ids=(3,), servo_model="ideal") as sim:
        assert fault_command(sim, "  # a comment") == "nothing"
        fault_command(sim, "inject 3 corrupt=2 error_reply=always error_code=4")
        f = sim.servo(3).faults
        assert (f.corrupt, f.error_reply, f.error_code) == (2, -1, 4)
        with pytest.raises(ValueError, match="expected KEY=VALUE"):
            fault_command(sim, "inject 3 corrupt")


@pytest.mark.parametrize("method", ["sync", "bulk", "each"])
def test_error_status_without_data_is_a_servo_error_not_an_index_error(sim_x, method):
    """A checksum-valid status with an error byte and no data (before: IndexError from
    read_positions on sync/bulk reads)."""
    bus = DynamixelBus(sim_x.port, baud=BAUD, latency_ms=LATENCY, read_method=method).open()
    try:
        sim_x.inject(1, error_reply=1)
        positions, failures = bus.read_positions([1, 2])
        assert 1 not in positions and 2 in positions
        assert isinstance(failures[1], DynamixelStatusError)
        assert bus.errors[1].status == 1
        assert set(bus.read_positions([1, 2])[0]) == {1, 2}
    finally:
        bus.close()


def test_open_with_an_error_status_raises_a_dynamixel_error(sim_x):
    joints = DynamixelJoints(
        DynamixelBus(sim_x.port, baud=BAUD, latency_ms=LATENCY), [JointSpec("pan", 1), JointSpec("tilt", 2)]
    )
    sim_x.inject(2, error_reply=1)
    with pytest.raises(DynamixelStatusError):
        joints.open()
    assert not joints.bus.is_open


def test_protocol_1_ping_with_an_error_status_raises_a_dynamixel_error(sim_ax):
    """Before: the SDK's 1.0 ping indexed the missing Model Number (IndexError)."""
    bus = DynamixelBus(sim_ax.port, baud=BAUD, latency_ms=LATENCY, protocol=1.0).open()
    try:
        sim_ax.inject(1, error_reply=1)
        with pytest.raises(DynamixelStatusError, match="instruction"):
            bus.ping(1)
        assert bus.ping(1) == 12
    finally:
        bus.close()


def test_bulk_read_on_protocol_1_is_refused_when_configured():
    with pytest.raises(ValueError, match="'bulk' needs Protocol 2.0"):
        DynamixelBus("/dev/null", protocol=1.0, read_method="bulk")
    with pytest.raises(ConfigError, match="bulk"):
        open_sink("dynamixel:/dev/null?ids=1&protocol=1.0&read=bulk")


def test_hold_safe_state_clamps_to_the_joint_limits(sim_x):
    """A horn pushed past a limit is held at the limit (before: at the present position,
    outside the limits)."""
    from gimbalkit.devices.sink import JointLimits

    spec = JointSpec("pan", 1, limits=JointLimits(-0.5, 0.5))
    joints = DynamixelJoints(
        DynamixelBus(sim_x.port, baud=BAUD, latency_ms=LATENCY), [spec], safe="hold", write_servo_limits=False
    )
    joints.open()
    try:
        sim_x.servo(1).position = 2048 + 1000  # ~88° while the limit is 0.5 rad (~326 ticks)
        joints.safe_state()
        lo, hi = joints.joints[0].tick_window(joints.model)
        assert wait_for(lambda: sim_x.servo(1).get("goal_position") == hi)
    finally:
        joints.close()
