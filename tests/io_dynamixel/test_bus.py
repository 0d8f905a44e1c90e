"""DynamixelBus on the real SDK against the simulator: models, errors, sync cycle."""

from __future__ import annotations

import pytest

from gimbalkit.devices.dynamixel import (
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    DynamixelBus,
    DynamixelCommError,
    DynamixelError,
    DynamixelHardwareError,
    DynamixelModelError,
    DynamixelStatusError,
    hardware_fault_names,
    to_signed,
    to_unsigned,
)
from gimbalsim.dynamixel_sim import DynamixelBusSim

from .conftest import BAUD


@pytest.fixture
def bus(sim_x):
    with DynamixelBus(sim_x.port, baud=BAUD) as b:
        yield b


def test_check_model_accepts_and_remembers(bus):
    assert bus.check_model(1, "xl430").number == 1060
    assert bus.check_model(2).name == "XL430-W250"
    assert set(bus.models) == {1, 2}


def test_model_mismatch_names_servo_found_and_expected():
    with (
        DynamixelBusSim(ids=(1, 2), models={2: "xm430"}, servo_model="ideal") as sim,
        DynamixelBus(sim.port, baud=BAUD) as bus,
    ):
        bus.check_model(1, "xl430")
        with pytest.raises(DynamixelModelError) as info:
            bus.check_model(2, "xl430")
    msg = str(info.value)
    assert info.value.servo_id == 2
    assert "servo 2" in msg and "1020 (XM430-W350)" in msg and "expected 1060 (XL430-W250)" in msg


def test_protocol_1_model_on_protocol_2_bus_is_refused(sim_ax):
    with DynamixelBus(sim_ax.port, baud=BAUD, protocol=1.0) as bus:
        assert bus.check_model(1, "ax12").number == 12
        with pytest.raises(DynamixelModelError, match="found model 12 .AX-12A., expected 1060"):
            bus.check_model(1, 1060)


def test_missing_servo_timeout_is_named_and_counted(bus):
    with pytest.raises(DynamixelCommError) as info:
        bus.ping(9)
    exc = info.value
    assert exc.is_timeout and exc.result == COMM_RX_TIMEOUT and exc.servo_id == 9
    assert "servo 9" in str(exc) and "ping" in str(exc) and "COMM_RX_TIMEOUT" in str(exc)
    assert bus.errors[9].timeouts == 1 and bus.errors[9].total == 1


def test_eeprom_write_with_torque_on_explains_itself(bus):
    bus.set_torque([1], True)
    with pytest.raises(DynamixelStatusError) as info:
        bus.set_operating_mode(1, "extended_position")
    assert info.value.error == 7 and "torque off" in str(info.value) and "servo 1" in str(info.value)
    assert bus.errors[1].status == 1
    bus.set_torque([1], False)
    bus.set_operating_mode(1, "extended_position")
    assert bus.read(1, "operating_mode") == 4


def test_signed_items_are_sign_converted(bus, sim_x):
    bus.set_operating_mode(1, 4)
    bus.write(1, "goal_position", -131073)  # bytes FF FF FD FF: the reply is stuffed
    assert bus.read(1, "goal_position") == -131073
    sim_x.servo(1).position = -300
    assert bus.read(1, "present_position") == -300
    positions, failures = bus.read_positions([1, 2])
    assert positions == {1: -300, 2: 2048} and not failures


@pytest.mark.parametrize(
    "value,size,signed",
    [
        (0xFFFFFFFF, 4, -1),
        (0x80000000, 4, -(2**31)),
        (0x7FFFFFFF, 4, 2**31 - 1),
        (0xFFFF, 2, -1),
        (0x8000, 2, -32768),
        (0xFF, 1, -1),
        (5, 4, 5),
    ],
)
def test_to_signed_and_back(value, size, signed):
    assert to_signed(value, size) == signed
    assert to_unsigned(signed, size) == value


def test_sync_cycle_one_write_one_read_packet(bus, sim_x):
    bus.set_torque([1, 2], True)
    n0 = sim_x.counters["packets"]
    bus.write_positions({1: 2100, 2: 1900})
    positions, failures = bus.read_positions([1, 2])
    # The simulator takes packets in order and counts each before it replies: the read's
    # answers mean both packets are counted.
    assert sim_x.counters["packets"] - n0 == 2  # ONE SYNC_WRITE and ONE SYNC_READ
    assert [p[7] for p in list(sim_x.rx_log)[-2:]] == [0x83, 0x82]
    assert not failures and set(positions) == {1, 2}
    assert sim_x.servo(1).get("goal_position") == 2100
    assert sim_x.servo(2).get("goal_position") == 1900


def test_sync_read_keeps_the_good_servo_when_one_is_corrupt(bus, sim_x):
    sim_x.inject(1, corrupt=1)
    positions, failures = bus.read_positions([1, 2])
    assert set(positions) == {2} and set(failures) == {1}
    assert failures[1].result == COMM_RX_CORRUPT and bus.errors[1].corrupt == 1
    assert "servo 1" in str(failures[1])


def test_sync_read_silent_last_servo(sim_x):
    # Servo 2 is silent, so this read must end in the status timeout; servo 1's answer
    # must come before it however busy the machine is. latency_ms=500 makes that timeout
    # ~1 s (not ~82 ms), far beyond any scheduling stall of the simulator thread; the
    # silent servo costs that second once.
    with DynamixelBus(sim_x.port, baud=BAUD, latency_ms=500) as bus:
        sim_x.inject(2, no_reply=True)
        positions, failures = bus.read_positions([1, 2])
        assert set(positions) == {1} and failures[2].is_timeout
        assert bus.errors[2].timeouts == 1 and bus.errors[2].consecutive == 1
        sim_x.clear_faults()
        positions, failures = bus.read_positions([1, 2])
        assert not failures and bus.errors[2].consecutive == 0 and bus.errors[2].timeouts == 1


def test_hardware_alert_reads_address_70_and_names_bits(bus, sim_x):
    sim_x.inject(2, hardware_error=0x24)  # overheating + overload
    positions, failures = bus.read_positions([1, 2])
    exc = failures[2]
    assert isinstance(exc, DynamixelHardwareError)
    assert positions[2] == 2048  # the position in an alert status is still valid
    assert exc.hardware_status == 0x24 and exc.faults == ("overheating", "overload")
    assert "servo 2" in str(exc) and "0x24" in str(exc)
    assert bus.errors[2].hardware == 1 and bus.errors[2].hardware_status == 0x24
    # (answered, so logged: the simulator logs a packet before it replies)
    assert any(p[7] == 0x02 and p[8] == 70 for p in sim_x.rx_log)  # READ of address 70
    bus.reboot(2)
    assert bus.hardware_error_status(2) == 0


def test_hardware_fault_names():
    assert hardware_fault_names(0x3D, 2.0) == (
        "input voltage",
        "overheating",
        "motor encoder",
        "electrical shock",
        "overload",
    )
    assert hardware_fault_names(0x21, 1.0) == ("input voltage", "overload")


def test_bulk_read_method(sim_x):
    with DynamixelBus(sim_x.port, baud=BAUD, read_method="bulk") as bus:
        sim_x.servo(2).position = 1234
        positions, failures = bus.read_positions([1, 2])
        assert positions == {1: 2048, 2: 1234} and not failures
        assert list(sim_x.rx_log)[-1][7] == 0x92  # BULK_READ (answered, so logged)


def test_protocol_1_reads_each_servo(sim_ax):
    with DynamixelBus(sim_ax.port, baud=BAUD, protocol=1.0) as bus:
        sim_ax.servo(1).position = 100
        positions, failures = bus.read_positions([1, 2])
        assert positions == {1: 100, 2: 512} and not failures
        sim_ax.inject(2, hardware_error=0x20)
        positions, failures = bus.read_positions([1, 2])
        assert isinstance(failures[2], DynamixelHardwareError) and failures[2].faults == ("overload",)
        with pytest.raises(DynamixelError, match="REBOOT is a Protocol 2.0"):
            bus.reboot(1)


def test_bad_configuration_is_refused_before_any_io():
    with pytest.raises(ValueError, match="baud 123"):
        DynamixelBus("/dev/null", baud=123)
    with pytest.raises(ValueError, match="sync.*2.0"):
        DynamixelBus("/dev/null", protocol=1.0, read_method="sync")
    with pytest.raises(DynamixelError, match="open /nonexistent/tty"):
        DynamixelBus("/nonexistent/tty").open()
    with pytest.raises(DynamixelError, match="not open"):
        DynamixelBus("/nonexistent/tty").ping(1)


def test_vanished_port_is_a_named_comm_error():
    sim = DynamixelBusSim(ids=(1,), servo_model="ideal").start()
    bus = DynamixelBus(sim.port, baud=BAUD).open()
    try:
        assert bus.ping(1) == 1060
        sim.stop()  # the "USB adapter" is unplugged
        with pytest.raises(DynamixelCommError, match="servo 1: ping: port I/O error"):
            bus.ping(1)
        assert bus.errors[1].comm == 1
        with pytest.raises(DynamixelCommError, match="servo 1"):
            bus.read_positions([1])
        assert not bus._port.is_using  # no stale busy mark
    finally:
        bus.close()


def test_port_busy_is_reported_by_name(bus):
    bus._port.is_using = True  # e.g. another user of the same PortHandler mid-exchange
    with pytest.raises(DynamixelCommError, match="COMM_PORT_BUSY"):
        bus.read(1, "present_position")
    assert bus.errors[1].comm == 1
    bus._port.is_using = False
    assert bus.read(1, "present_position") == 2048


def test_latency_ms_sets_the_status_timeout(sim_x):
    # SDK formula: bytes' time + 2 x latency + 2 ms (the SDK's PortHandler: ~34 ms with 16 ms).
    with DynamixelBus(sim_x.port, baud=BAUD, latency_ms=1) as bus:
        bus._port.setPacketTimeout(11)
        assert bus._port.packet_timeout == pytest.approx(11 * 0.01 + 2 * 1 + 2)
        with pytest.raises(DynamixelCommError) as info:
            bus.ping(5)
        assert info.value.is_timeout  # (a present servo is not pinged here: a 4 ms
        # timeout is too tight for a loaded test machine)
    with pytest.raises(ValueError, match="latency_ms"):
        DynamixelBus(sim_x.port, latency_ms=-1)
