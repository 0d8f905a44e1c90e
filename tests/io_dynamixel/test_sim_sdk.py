"""The unmodified dynamixel-sdk against the pty simulator: what it sends, what it gets."""

from __future__ import annotations

import time

import dynamixel_sdk as sdk
import serial

from gimbalsim.dynamixel_sim import DynamixelBusSim, encode_packet_v1, encode_packet_v2

from .conftest import BAUD, SDK, wait_for
from .test_codec import V1, V2

H = bytes.fromhex


def last_sent(sim, n=1):
    # The simulator logs a packet before it writes the reply: once the SDK has the reply,
    # the packet that asked for it is in the log (every caller waits for a reply).
    return list(sim.rx_log)[-n:]


# -- what the real SDK sends, captured by the simulator, against the e-Manual's example packets ---


def test_sdk_sends_the_v2_vectors(sim_x, sdk_x):
    ph, port = sdk_x.ph, sdk_x.port
    assert ph.ping(port, 1)[1] == sdk.COMM_SUCCESS
    assert last_sent(sim_x) == [V2["ping1"][0]]
    assert ph.read4ByteTxRx(port, 1, 132)[1] == sdk.COMM_SUCCESS
    assert last_sent(sim_x) == [V2["read132"][0]]
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (sdk.COMM_SUCCESS, 0)
    assert last_sent(sim_x) == [V2["write64"][0]]
    group = sdk.GroupSyncRead(port, ph, 132, 4)
    assert group.addParam(1) and group.addParam(2)
    assert group.txRxPacket() == sdk.COMM_SUCCESS
    assert last_sent(sim_x) == [V2["syncread"][0]]


def test_sdk_sends_the_v1_vectors(sim_ax, sdk_ax):
    ph, port = sdk_ax.ph, sdk_ax.port
    model, result, _ = ph.ping(port, 1)
    # 1.0 ping() is a PING then a READ of address 0, length 2 (ROBOTIS e-Manual).
    assert (model, result) == (12, sdk.COMM_SUCCESS)
    assert last_sent(sim_ax, 2) == [V1["ping1"][0], H("FF FF 01 04 02 00 02 F6")]
    assert ph.write2ByteTxRx(port, 1, 30, 512) == (sdk.COMM_SUCCESS, 0)
    assert last_sent(sim_ax) == [V1["write30"][0]]
    assert ph.read2ByteTxRx(port, 1, 36)[1] == sdk.COMM_SUCCESS
    assert last_sent(sim_ax) == [V1["read36"][0]]


def test_ping_status_bytes_on_the_wire(sim_x):
    # Raw pyserial on the pty: the simulator's reply is the e-Manual's status example.
    with serial.Serial(sim_x.port, BAUD, timeout=5.0) as ser:  # read() returns at 14 bytes
        ser.write(V2["ping1"][0])
        assert ser.read(14) == H("FF FF FD 00 01 07 00 55 00 24 04 2E FE DF")


# -- protocol 2.0 behaviour ---------------------------------------------------------


def test_ping_models_and_missing_id(sdk_x):
    assert sdk_x.ph.ping(sdk_x.port, 2)[:2] == (1060, sdk.COMM_SUCCESS)
    assert sdk_x.ph.ping(sdk_x.port, 7)[1] == sdk.COMM_RX_TIMEOUT


def test_mixed_bus_models():
    with DynamixelBusSim(ids=(1, 2), models={2: "xm430"}, servo_model="ideal") as sim:
        s = SDK(sim.port, 2.0)
        try:
            assert s.ph.ping(s.port, 1)[0] == 1060
            assert s.ph.ping(s.port, 2)[0] == 1020
        finally:
            s.close()


def test_sync_write_then_sync_read(sim_x, sdk_x):
    ph, port = sdk_x.ph, sdk_x.port
    for sid in (1, 2):
        assert ph.write1ByteTxRx(port, sid, 64, 1) == (0, 0)
    write = sdk.GroupSyncWrite(port, ph, 116, 4)
    write.addParam(1, list((1000).to_bytes(4, "little")))
    write.addParam(2, list((3000).to_bytes(4, "little")))
    assert write.txPacket() == sdk.COMM_SUCCESS  # no reply: wait for the sim thread to take it
    assert wait_for(lambda: sim_x.servo(2).get("goal_position") == 3000)
    assert sim_x.servo(1).get("goal_position") == 1000
    read = sdk.GroupSyncRead(port, ph, 116, 4)
    read.addParam(1), read.addParam(2)
    assert read.txRxPacket() == sdk.COMM_SUCCESS
    assert read.isAvailable(1, 116, 4) and read.isAvailable(2, 116, 4)
    assert (read.getData(1, 116, 4), read.getData(2, 116, 4)) == (1000, 3000)


def test_bulk_read_v2(sim_x, sdk_x):
    sim_x.servo(2).set("led", 1)
    bulk = sdk.GroupBulkRead(sdk_x.port, sdk_x.ph)
    assert bulk.addParam(1, 132, 4) and bulk.addParam(2, 65, 1)
    assert bulk.txRxPacket() == sdk.COMM_SUCCESS
    assert bulk.getData(1, 132, 4) == 2048
    assert bulk.getData(2, 65, 1) == 1


def test_eeprom_locked_while_torque_on(sim_x, sdk_x):
    ph, port = sdk_x.ph, sdk_x.port
    # Torque off: Operating Mode (EEPROM, addr 11) is writable.
    assert ph.write1ByteTxRx(port, 1, 11, 4) == (0, 0)
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (0, 0)
    # Torque on: EEPROM writes answer error 7 (access) and change nothing (ROBOTIS e-Manual).
    assert ph.write1ByteTxRx(port, 1, 11, 3) == (0, 7)
    assert sim_x.servo(1).get("operating_mode") == 4
    # RAM items stay writable.
    assert ph.write1ByteTxRx(port, 1, 65, 1) == (0, 0)


def test_read_only_range_and_limit_errors(sim_x, sdk_x):
    ph, port = sdk_x.ph, sdk_x.port
    assert ph.write4ByteTxRx(port, 1, 132, 5)[1] == 7  # Present Position is read-only
    assert ph.write1ByteTxRx(port, 1, 11, 2)[1] == 4  # not an operating mode: range
    assert ph.write4ByteTxRx(port, 1, 52, 1000)[1] == 0  # Min Position Limit
    assert ph.write4ByteTxRx(port, 1, 116, 500)[1] == 6  # below it: data limit
    # Past the table end: an error status with no data. The SDK then hands back the
    # status CRC as "data" (readTxRx) or raises IndexError (read4ByteTxRx): DynamixelBus
    # ignores the data of any status that carries an error number.
    data, result, error = ph.readTxRx(port, 1, 145, 4)
    assert (result, error) == (0, 7) and len(data) < 4
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (0, 0)


def test_stuffed_reply_and_sign_conversion(sim_x, sdk_x):
    ph, port = sdk_x.ph, sdk_x.port
    # Extended position mode accepts -131073 = 0xFFFDFFFF: its bytes FF FF FD FF force a
    # stuffed reply (FF FF FD FD FF), which the SDK must unstuff.
    assert ph.write1ByteTxRx(port, 1, 11, 4) == (0, 0)
    assert ph.write4ByteTxRx(port, 1, 116, (-131073) & 0xFFFFFFFF) == (0, 0)
    value, result, error = ph.read4ByteTxRx(port, 1, 116)
    assert (result, error) == (0, 0)
    assert value == 0xFFFDFFFF  # unsigned from the SDK (its read4ByteTxRx returns u32): sign-convert
    with serial.Serial(sim_x.port, BAUD, timeout=5.0) as ser:  # read() returns at 16 bytes
        ser.write(encode_packet_v2(1, 0x02, H("74 00 04 00")))
        reply = ser.read(16)
    assert H("FF FF FD FD FF") in reply and reply[5] == 9  # LEN counts the stuffed FD


def test_broadcast_write_reaches_all_without_reply(sim_x, sdk_x):
    assert sdk_x.ph.write1ByteTxRx(sdk_x.port, 0xFE, 65, 1) == (0, 0)
    assert wait_for(lambda: sim_x.servo(2).get("led") == 1)
    assert sim_x.servo(1).get("led") == 1
    assert sim_x.counters["replies"] == 0


def test_broadcast_ping_lists_every_servo(sdk_x):
    found, result = sdk_x.ph.broadcastPing(sdk_x.port)  # waits ~0.8 s by design
    assert result == sdk.COMM_SUCCESS
    assert found == {1: [1060, 46], 2: [1060, 46]}


def test_status_return_level_zero_answers_ping_only(sim_x, sdk_x):
    # The new level applies at once, to the WRITE that sets it too: send it TX-only.
    assert sdk_x.ph.write1ByteTxOnly(sdk_x.port, 1, 68, 0) == 0
    assert sdk_x.ph.read1ByteTxRx(sdk_x.port, 1, 65)[1] == sdk.COMM_RX_TIMEOUT
    assert sdk_x.ph.ping(sdk_x.port, 1)[1] == sdk.COMM_SUCCESS


def test_return_delay_time_delays_the_reply(sim_x, sdk_x):
    # Return Delay Time x 2 us (ROBOTIS e-Manual): 250 -> at least 0.5 ms per reply.
    sim_x.servo(1).set("return_delay_time", 250)
    t = time.perf_counter()
    assert sdk_x.ph.ping(sdk_x.port, 1)[1] == 0
    assert time.perf_counter() - t >= 0.0005


def test_reboot_clears_hardware_error(sim_x, sdk_x):
    ph, port = sdk_x.ph, sdk_x.port
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (0, 0)
    sim_x.inject(1, hardware_error=0x20)  # overload: a Shutdown bit, torque drops
    value, result, error = ph.read1ByteTxRx(port, 1, 64)
    assert (value, result, error) == (0, 0, 0x80)  # alert bit, torque off
    assert ph.read1ByteTxRx(port, 1, 70)[0] == 0x20
    assert ph.reboot(port, 1) == (0, 0x80)  # the status goes out before the restart
    assert ph.read1ByteTxRx(port, 1, 70) == (0, 0, 0)


def test_faults_no_reply_and_corrupt(sim_x, sdk_x):
    sim_x.inject(2, no_reply=True)
    assert sdk_x.ph.read4ByteTxRx(sdk_x.port, 2, 132)[1] == sdk.COMM_RX_TIMEOUT
    sim_x.clear_faults(2)
    sim_x.inject(1, corrupt=1)
    assert sdk_x.ph.read4ByteTxRx(sdk_x.port, 1, 132)[1] == sdk.COMM_RX_CORRUPT
    assert sdk_x.ph.read4ByteTxRx(sdk_x.port, 1, 132)[1] == sdk.COMM_SUCCESS  # only once


def test_one_missing_id_fails_the_stock_sync_read(sim_x, sdk_x):
    # A known dynamixel-sdk pitfall: the stock GroupSyncRead fails as a whole and getData is 0.
    sim_x.inject(1, no_reply=True)
    group = sdk.GroupSyncRead(sdk_x.port, sdk_x.ph, 132, 4)
    group.addParam(1), group.addParam(2)
    assert group.txRxPacket() == sdk.COMM_RX_TIMEOUT
    assert not group.isAvailable(2, 132, 4) and group.getData(2, 132, 4) == 0


def test_bad_instruction_crc_gets_crc_error_status(sim_x):
    bad = bytearray(V2["ping1"][0])
    bad[-1] ^= 0xFF
    with serial.Serial(sim_x.port, BAUD, timeout=5.0) as ser:  # read() returns at 11 bytes
        ser.write(bytes(bad))
        reply = ser.read(11)
    assert reply[:5] == H("FF FF FD 00 01") and reply[7:9] == H("55 03")  # error 3 CRC
    assert sim_x.counters["bad_checksums"] == 1


def test_baud_mismatch_means_silence():
    with DynamixelBusSim(ids=(1,), baud=57600, servo_model="ideal") as sim:
        s = SDK(sim.port, 2.0)  # opened at 1 Mbps
        try:
            assert s.ph.ping(s.port, 1)[1] == sdk.COMM_RX_TIMEOUT
            assert s.port.setBaudRate(57600)
            assert s.ph.ping(s.port, 1)[:2] == (1060, 0)
        finally:
            s.close()


def test_port_close_and_reopen_keeps_working(sim_x, sdk_x):
    # The SDK closes and reopens the device on setBaudRate; the sim holds the slave open.
    for _ in range(3):
        sdk_x.port.closePort()
        assert sdk_x.port.openPort()
        assert sdk_x.ph.ping(sdk_x.port, 1)[1] == 0


def test_profile_limited_motion_with_moving_flag(sim_x, sdk_x):
    ph, port = sdk_x.ph, sdk_x.port
    # 30 x 0.229 rpm = 469 ticks/s: the 1000-tick move takes over 2 s, so the first
    # position read after it starts finds it mid-way however slowly this thread is run.
    assert ph.write4ByteTxRx(port, 1, 112, 30) == (0, 0)
    assert ph.write4ByteTxRx(port, 1, 108, 50) == (0, 0)
    assert ph.write1ByteTxRx(port, 1, 64, 1) == (0, 0)
    assert ph.write4ByteTxRx(port, 1, 116, 3048) == (0, 0)
    assert wait_for(lambda: ph.read4ByteTxRx(port, 1, 132)[0] > 2048)
    assert ph.read1ByteTxRx(port, 1, 122)[0] == 1
    assert ph.read4ByteTxRx(port, 1, 132)[0] < 3048
    assert wait_for(lambda: ph.read1ByteTxRx(port, 1, 122)[0] == 0, step=0.05)
    assert ph.read4ByteTxRx(port, 1, 132)[0] == 3048
    assert ph.read4ByteTxRx(port, 1, 128)[0] == 0


# -- protocol 1.0 (AX-12A) ----------------------------------------------------------


def test_ax12_angle_limit_and_range_errors(sim_ax, sdk_ax):
    ph, port = sdk_ax.ph, sdk_ax.port
    assert ph.write2ByteTxRx(port, 1, 8, 800) == (0, 0)  # CCW Angle Limit
    assert ph.write2ByteTxRx(port, 1, 30, 900) == (0, 2)  # angle limit error bit
    assert ph.write2ByteTxRx(port, 1, 30, 1500) == (0, 8)  # range error bit
    assert ph.write2ByteTxRx(port, 1, 36, 5) == (0, 8)  # read-only item
    assert ph.write1ByteTxRx(port, 1, 99, 1) == (0, 8)  # past the table


def test_ax12_sync_write_and_motion(sim_ax, sdk_ax):
    ph, port = sdk_ax.ph, sdk_ax.port
    assert ph.write1ByteTxRx(port, 0xFE, 24, 1) == (0, 0)
    write = sdk.GroupSyncWrite(port, ph, 30, 2)
    write.addParam(1, [0x00, 0x02 + 1])  # 768
    write.addParam(2, [0x00, 0x01])  # 256
    assert write.txPacket() == 0
    # 256 units of 0.293 deg at 59 rpm: ~0.21 s of motion, waited for with a deadline
    assert wait_for(
        lambda: ph.read2ByteTxRx(port, 1, 36)[0] == 768 and ph.read2ByteTxRx(port, 2, 36)[0] == 256
    )
    assert ph.read1ByteTxRx(port, 1, 46)[0] == 0


def test_ax12_hardware_error_bits_and_bad_checksum(sim_ax, sdk_ax):
    sim_ax.inject(1, hardware_error=0x04)  # overheating
    assert sdk_ax.ph.read2ByteTxRx(sdk_ax.port, 1, 36)[2] == 0x04
    bad = bytearray(V1["ping1"][0])
    bad[-1] ^= 0xFF
    with serial.Serial(sim_ax.port, BAUD, timeout=5.0) as ser:  # read() returns at 6 bytes
        ser.write(bytes(bad))
        reply = ser.read(6)
    assert reply[:2] == H("FF FF") and reply[4] & 16  # checksum error bit


def test_v1_broadcast_ping_is_silent(sim_ax):
    with serial.Serial(sim_ax.port, BAUD, timeout=0.05) as ser:
        ser.write(encode_packet_v1(0xFE, 0x01))
        assert ser.read(6) == b""


def test_id_rewritten_over_the_bus(sim_x, sdk_x):
    ph, port = sdk_x.ph, sdk_x.port
    assert ph.write1ByteTxRx(port, 2, 7, 9) == (0, 0)  # ID is EEPROM: torque is off
    assert sim_x.ids() == [1, 9]
    assert ph.ping(port, 9)[:2] == (1060, 0)
    assert ph.ping(port, 2)[1] == sdk.COMM_RX_TIMEOUT
    assert sim_x.servo(9) is sim_x.servos[2]


def test_line_noise_then_the_bus_recovers(sim_x, sdk_x):
    # A corrupted length field can hold the parser; after a silent gap it is dropped.
    with serial.Serial(sim_x.port, BAUD, timeout=0.05) as ser:
        ser.write(H("FF FF FD 00 01 FF 7F 02 11 22") + bytes(range(0, 256, 7)))
        # the parser drops the held bytes after IDLE_RESET of silence
        assert wait_for(lambda: sim_x.counters["garbage_bytes"] > 0)
    assert sdk_x.ph.ping(sdk_x.port, 1)[:2] == (1060, 0)
