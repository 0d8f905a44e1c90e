"""The Dynamixel bus twin in fast-forward: servo motion on simulated time, through the
real dynamixel-sdk over the twin's pty."""

from __future__ import annotations

import dynamixel_sdk as sdk
import pytest

BAUD = 1_000_000
TORQUE_ENABLE, GOAL, PRESENT = 64, 116, 132  # XL430 control table (ROBOTIS e-Manual)


def _open(bus):
    port = sdk.PortHandler(bus.port)
    assert port.openPort() and port.setBaudRate(BAUD)
    return port, sdk.PacketHandler(2.0)


def _retried(call, *args):
    """``call(*args)`` again while it times out or gets a stale status: the SDK waits
    ~34 ms of *host* time for a status, and the twin's thread can be kept off the CPU
    longer than that on a busy machine (a stall, not a fault). The simulated time only
    moves by the packets' wire time, so a repeat does not bend what the test measures."""
    for _ in range(100):
        try:
            out = call(*args)
        except IndexError:
            # A status that came too late for the call before (after the SDK had given up
            # and flushed) answered this one: the SDK's read4ByteTxRx indexes its missing
            # bytes. Asked again, the servo answers this call.
            continue
        result = out[0] if len(out) == 2 else out[1]  # write: (result, error); read: (value, result, error)
        if result != sdk.COMM_RX_TIMEOUT:
            return out
    raise AssertionError(f"{call.__name__}{args[1:]}: no status in 100 attempts")


def test_ten_seconds_of_moves_on_simulated_time(dynamixel_bus):
    bus = dynamixel_bus(ids=(1,), fast_forward=True)
    port, ph = _open(bus)
    try:
        t0 = bus.clock.now()
        assert _retried(ph.write1ByteTxRx, port, 1, TORQUE_ENABLE, 1) == (sdk.COMM_SUCCESS, 0)
        arrivals = []
        # Five half-turns, each given two simulated seconds: ten seconds of motion.
        for goal in (4095, 0, 3000, 1000, 2048):
            assert _retried(ph.write4ByteTxRx, port, 1, GOAL, goal) == (sdk.COMM_SUCCESS, 0)
            start = bus.clock.now()
            while bus.clock.now() - start < 2.0:
                bus.clock.sleep(0.01)  # the client's 100 Hz poll, on the twin's clock
                pos, result, _ = _retried(ph.read4ByteTxRx, port, 1, PRESENT)
                assert result == sdk.COMM_SUCCESS
            arrivals.append(pos)
        elapsed = bus.clock.now() - t0
    finally:
        port.closePort()
    # Every move arrived (the realistic servo settles within its position loop's error).
    for goal, pos in zip((4095, 0, 3000, 1000, 2048), arrivals, strict=True):
        assert abs(pos - goal) <= 20, (goal, pos)
    # The simulated time is the client's sleeps plus every packet's wire time: a little
    # over ten seconds, whatever the host's scheduling.
    assert 10.0 <= elapsed < 10.5


def test_a_move_takes_the_servos_own_time(dynamixel_bus):
    # A half turn at the XL430's no-load speed (57 rpm at 12 V, ROBOTIS e-Manual) takes
    # about half a second of simulated time, not one poll, not the host's time.
    bus = dynamixel_bus(ids=(1,), fast_forward=True)
    port, ph = _open(bus)
    try:
        _retried(ph.write1ByteTxRx, port, 1, TORQUE_ENABLE, 1)
        _retried(ph.write4ByteTxRx, port, 1, GOAL, 0)
        bus.clock.sleep(2.0)
        assert abs(_retried(ph.read4ByteTxRx, port, 1, PRESENT)[0] - 0) <= 20
        _retried(ph.write4ByteTxRx, port, 1, GOAL, 2048)
        start, pos = bus.clock.now(), 0
        while abs(pos - 2048) > 20 and bus.clock.now() - start < 5.0:
            bus.clock.sleep(0.001)
            pos = _retried(ph.read4ByteTxRx, port, 1, PRESENT)[0]
        took = bus.clock.now() - start
    finally:
        port.closePort()
    assert 0.3 < took < 1.5, took


def test_fast_forward_has_its_own_clock(dynamixel_bus):
    from gimbalsim.dynamixel_sim import DynamixelBusSim

    with pytest.raises(ValueError, match="clock"):
        DynamixelBusSim(ids=(1,), fast_forward=True, clock=lambda: 0.0)
    assert dynamixel_bus(ids=(1,)).clock is None
