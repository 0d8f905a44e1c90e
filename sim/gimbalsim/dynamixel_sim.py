"""A simulated Dynamixel servo bus on a pseudo-terminal, driven by the unmodified dynamixel-sdk.

The simulator opens a pty, keeps its slave side open (the SDK closes and reopens the
port on every ``setBaudRate``; with no slave open the master's ``read()`` would raise
EIO, as the dynamixel-sdk does on Linux) and answers instruction packets from a background
thread, exactly as a chain of servos on an RS-485/TTL bus would:

* Protocol 2.0 (X series: XL430-W250, XM430-W350) and Protocol 1.0 (AX-12A), parsed by
  the length field, CRC-16/BUYPASS or the 1.0 checksum verified;
* PING, READ, WRITE, SYNC_READ, SYNC_WRITE, BULK_READ (2.0), REBOOT (2.0);
* the control table of each model, EEPROM lock while torque is on, read-only items,
  range and position-limit checks, Status Return Level, broadcast rules;
* byte stuffing of replies (``FF FF FD`` -> ``FF FF FD FD``), the Return Delay Time
  before each reply, and silence when the line's baud rate differs from the servo's;
* profile-limited motion (trapezoid from Profile Velocity / Acceleration on X, Moving
  Speed on AX) with the Moving flag and present position / velocity evolving in time;
* the X series Bus Watchdog (address 98, x 20 ms): a servo that hears no instruction
  packet for the set time stops where it is (torque stays on), the item reads -1 and
  Goal writes get a range error until the item is written 0 (ROBOTIS e-manual, XL430 /
  XM430 "Bus Watchdog"); modelled as an immediate stop;
* fault injection per servo: no reply, corrupt checksum, hardware error alert, and
  error statuses without data, in-process (:meth:`DynamixelBusSim.inject`) or as lines
  on the command line simulator's stdin::

      inject ID no_reply=N          swallow the next N replies (N = always: every one)
      inject ID corrupt=N           flip the checksum of the next N replies
      inject ID hardware_error=BITS Hardware Error Status bits (2.0) / error bits (1.0)
      inject ID error_reply=N [error_code=E]
                                    answer the next N reads with error E (default 1, or
                                    the 1.0 instruction bit) and no data
      clear [ID]                    remove the faults of one servo, or of all

  each answered on stderr with ``# ok: ...`` or ``# error: ...``.

Not simulated (answered like an unknown instruction: instruction error, or silence
when broadcast): REG_WRITE / ACTION, FACTORY_RESET, CLEAR, BULK_WRITE, FAST_SYNC_READ,
FAST_BULK_READ, Protocol 1.0 BULK_READ (MX series only; the AX-12A lacks it). Current
and PWM control modes hold the horn still; external loads and the Drive Mode reverse
bit are not modelled; Indirect Address items are absent from the table.

Use it in-process::

    from gimbalsim.dynamixel_sim import DynamixelBusSim
    with DynamixelBusSim(ids=(1, 2), model="xl430") as sim:
        port = sim.port                      # give this path to dynamixel_sdk.PortHandler
        ...
        sim.servo(1).position_rad            # true joint angle, for a rig model

or from the shell: ``python -m gimbalsim dynamixel --ids 1,2`` prints the pty path as
its first line of stdout and serves until SIGTERM / SIGINT.

In-process, the SDK's busy polling loop (the port is opened with ``timeout=0``) shares
the GIL with the simulator thread; on a loaded machine ``sys.setswitchinterval(0.0005)``
keeps replies prompt, or run the simulator in its own process as above.

Facts come from the ROBOTIS e-Manual (packets, test vectors, the control
table rows it lists); control-table defaults it does not list come from the ROBOTIS
e-manual pages of each model and are marked "e-manual" below.
"""

from __future__ import annotations

import math
import os
import select
import signal
import sys
import termios
import threading
import time
import tty
from collections import deque
from dataclasses import dataclass

BROADCAST_ID = 0xFE
MAX_ID = 0xFC  # 252: highest unicast ID (e-Manual: ID 0-252)

# Instructions (e-Manual "Protocol 2.0"; the 1.0 codes are the same numbers).
PING, READ, WRITE, REBOOT = 0x01, 0x02, 0x03, 0x08
STATUS = 0x55
SYNC_READ, SYNC_WRITE, BULK_READ = 0x82, 0x83, 0x92

# Protocol 2.0 status error numbers (ROBOTIS e-Manual) and the alert bit.
ERR2_RESULT_FAIL, ERR2_INSTRUCTION, ERR2_CRC, ERR2_RANGE = 1, 2, 3, 4
ERR2_LENGTH, ERR2_LIMIT, ERR2_ACCESS = 5, 6, 7
ERR2_ALERT = 0x80
# Protocol 1.0 status error bits (ROBOTIS e-Manual).
ERR1_VOLTAGE, ERR1_ANGLE, ERR1_OVERHEAT, ERR1_RANGE = 1, 2, 4, 8
ERR1_CHECKSUM, ERR1_OVERLOAD, ERR1_INSTRUCTION = 16, 32, 64

# Protocol-neutral rejection reasons, mapped to each protocol's error code below.
_ACCESS, _RANGE, _LIMIT, _INSTRUCTION, _CHECKSUM, _LENGTH = (
    "access",
    "range",
    "limit",
    "instruction",
    "checksum",
    "length",
)
_ERR2 = {
    _ACCESS: ERR2_ACCESS,
    _RANGE: ERR2_RANGE,
    _LIMIT: ERR2_LIMIT,
    _INSTRUCTION: ERR2_INSTRUCTION,
    _CHECKSUM: ERR2_CRC,
    _LENGTH: ERR2_LENGTH,
}
# 1.0 has no access or length error: out-of-table or read-only writes are range errors,
# a goal outside the CW/CCW limits is the angle-limit error (AX-12A e-manual).
_ERR1 = {
    _ACCESS: ERR1_RANGE,
    _RANGE: ERR1_RANGE,
    _LIMIT: ERR1_ANGLE,
    _INSTRUCTION: ERR1_INSTRUCTION,
    _CHECKSUM: ERR1_CHECKSUM,
    _LENGTH: ERR1_INSTRUCTION,
}


# --------------------------------------------------------------------------- codec ---


def _crc_table() -> tuple[int, ...]:
    # CRC-16/BUYPASS: poly 0x8005, init 0, no reflection, no final xor (ROBOTIS e-Manual).
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16_buypass(data: bytes, crc: int = 0) -> int:
    """CRC-16/BUYPASS of ``data`` (Dynamixel Protocol 2.0); ``crc16_buypass(b"123456789")
    == 0xFEE8``."""
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ _CRC_TABLE[((crc >> 8) ^ b) & 0xFF]
    return crc


def stuff(region: bytes) -> bytes:
    """Byte-stuff a 2.0 packet body (instruction + parameters): ``FF FF FD`` -> ``FF FF FD FD``."""
    out = bytearray()
    for b in region:
        out.append(b)
        if b == 0xFD and len(out) >= 3 and out[-3] == 0xFF and out[-2] == 0xFF:
            out.append(0xFD)
    return bytes(out)


def unstuff(region: bytes) -> bytes:
    """Undo :func:`stuff`: drop the ``FD`` that follows each ``FF FF FD``."""
    out = bytearray()
    i, n = 0, len(region)
    while i < n:
        b = region[i]
        out.append(b)
        if (
            b == 0xFD
            and len(out) >= 3
            and out[-3] == 0xFF
            and out[-2] == 0xFF
            and i + 1 < n
            and region[i + 1] == 0xFD
        ):
            i += 1
        i += 1
    return bytes(out)


def encode_packet_v2(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A Protocol 2.0 packet, stuffed, with its CRC.

    ``FF FF FD 00 | ID | LEN_L LEN_H | INST | params | CRC_L CRC_H``, LEN = stuffed
    (INST + params) + 2 (ROBOTIS e-Manual).
    """
    body = stuff(bytes([instruction]) + bytes(params))
    length = len(body) + 2
    head = bytes([0xFF, 0xFF, 0xFD, 0x00, servo_id, length & 0xFF, length >> 8])
    crc = crc16_buypass(head + body)
    return head + body + bytes([crc & 0xFF, crc >> 8])


def encode_status_v2(servo_id: int, error: int, params: bytes = b"") -> bytes:
    """A Protocol 2.0 status packet: instruction 0x55, then the error byte, then data."""
    return encode_packet_v2(servo_id, STATUS, bytes([error]) + bytes(params))


def checksum_v1(body: bytes) -> int:
    """Protocol 1.0 checksum of ID, LEN, INST/ERR and parameters: ``~sum & 0xFF``."""
    return ~sum(body) & 0xFF


def encode_packet_v1(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """A Protocol 1.0 packet ``FF FF ID LEN INST params CHK``, LEN = params + 2."""
    body = bytes([servo_id, len(params) + 2, instruction]) + bytes(params)
    return b"\xff\xff" + body + bytes([checksum_v1(body)])


def encode_status_v1(servo_id: int, error: int, params: bytes = b"") -> bytes:
    """A Protocol 1.0 status packet: the error byte sits where the instruction was."""
    return encode_packet_v1(servo_id, error, params)


@dataclass(frozen=True)
class Packet:
    """One parsed instruction packet.

    Attributes
    ----------
    protocol : float
        1.0 or 2.0.
    servo_id : int
        Target ID (0xFE broadcast).
    instruction : int
        Instruction byte.
    params : bytes
        Parameters, unstuffed (2.0).
    checksum_ok : bool
        False when the CRC / checksum did not match (the packet is reported so that the
        addressed servo can answer with a CRC error, as real ones do).
    raw : bytes
        The packet exactly as it arrived on the wire.
    """

    protocol: float
    servo_id: int
    instruction: int
    params: bytes
    checksum_ok: bool
    raw: bytes


class PacketReader:
    """Incremental parser of a byte stream into :class:`Packet` objects.

    Packets are delimited by the length field, never by searching for the next header,
    so an unstuffed ``FF FF FD`` inside the parameters (the SDK never stuffs what it
    sends, in the SDK's source) does not split a packet. Bytes before a header are counted in
    :attr:`garbage_bytes` and dropped.
    """

    def __init__(self, protocol: float) -> None:
        if protocol not in (1.0, 2.0):
            raise ValueError(f"protocol must be 1.0 or 2.0, got {protocol!r}")
        self.protocol = float(protocol)
        self._buf = bytearray()
        self.garbage_bytes = 0
        self.bad_checksums = 0

    def feed(self, data: bytes) -> list[Packet]:
        """Append ``data`` and return every complete packet it finishes, oldest first."""
        self._buf += data
        out: list[Packet] = []
        while True:
            pkt = self._next_v2() if self.protocol == 2.0 else self._next_v1()
            if pkt is None:
                return out
            if not pkt.checksum_ok:
                self.bad_checksums += 1
            out.append(pkt)

    @property
    def pending(self) -> int:
        """Bytes buffered towards an incomplete packet."""
        return len(self._buf)

    def flush(self) -> int:
        """Drop a partial packet (servo firmware does so after a silent gap on the
        line); returns the bytes dropped, also counted in :attr:`garbage_bytes`."""
        n = len(self._buf)
        self.garbage_bytes += n
        self._buf.clear()
        return n

    def _skip_to(self, header: bytes) -> bool:
        idx = self._buf.find(header)
        if idx < 0:
            # Keep a possible partial header at the end.
            keep = len(header) - 1
            drop = max(0, len(self._buf) - keep)
            self.garbage_bytes += drop
            del self._buf[:drop]
            return False
        self.garbage_bytes += idx
        del self._buf[:idx]
        return True

    def _next_v2(self) -> Packet | None:
        while True:
            if not self._skip_to(b"\xff\xff\xfd\x00"):
                return None
            if len(self._buf) < 7:
                return None
            length = self._buf[5] | (self._buf[6] << 8)
            if length < 3:  # shorter than INST + CRC: not a header after all
                self.garbage_bytes += 1
                del self._buf[:1]
                continue
            total = 7 + length
            if len(self._buf) < total:
                return None
            raw = bytes(self._buf[:total])
            del self._buf[:total]
            crc = raw[-2] | (raw[-1] << 8)
            ok = crc16_buypass(raw[:-2]) == crc
            region = unstuff(raw[7:-2])
            return Packet(2.0, raw[4], region[0], region[1:], ok, raw)

    def _next_v1(self) -> Packet | None:
        while True:
            if not self._skip_to(b"\xff\xff"):
                return None
            if len(self._buf) < 4:
                return None
            if self._buf[2] == 0xFF:  # FF FF FF: the first FF was noise
                self.garbage_bytes += 1
                del self._buf[:1]
                continue
            length = self._buf[3]
            if length < 2:
                self.garbage_bytes += 1
                del self._buf[:1]
                continue
            total = 4 + length
            if len(self._buf) < total:
                return None
            raw = bytes(self._buf[:total])
            del self._buf[:total]
            ok = checksum_v1(raw[2:-1]) == raw[-1]
            return Packet(1.0, raw[2], raw[4], raw[5:-1], ok, raw)


# ------------------------------------------------------------------ control tables ---


@dataclass(frozen=True)
class Item:
    """One control-table item: name, address, size in bytes, default, access."""

    name: str
    address: int
    size: int
    default: int = 0
    writable: bool = True
    signed: bool = False


@dataclass(frozen=True)
class ServoModel:
    """Everything the simulator knows about one servo model.

    Attributes
    ----------
    key, name : str
        Short key (``"xl430"``) and product name.
    number : int
        Model number at address 0 (ROBOTIS e-Manual).
    protocol : float
        1.0 or 2.0.
    firmware : int
        Firmware version reported to PING.
    table_size : int
        Bytes of control table (addresses beyond answer with an access / range error).
    eeprom_end : int
        Addresses below this are EEPROM.
    items : tuple of Item
    ticks_per_rev : float
        Position units per revolution (4096 on X; 1024 per 300 deg on AX).
    position_range : (int, int)
        Raw goal-position range in position mode.
    speed_unit_rpm : float
        rpm per velocity unit (0.229 on X, 0.111 on AX; ROBOTIS e-Manual).
    no_load_rpm : float
        Speed when the speed setting is 0 / unlimited (e-manual, at nominal voltage).
    """

    key: str
    name: str
    number: int
    protocol: float
    firmware: int
    table_size: int
    eeprom_end: int
    items: tuple[Item, ...]
    ticks_per_rev: float
    position_range: tuple[int, int]
    speed_unit_rpm: float
    no_load_rpm: float

    def item(self, name: str) -> Item:
        """The item called ``name``; KeyError names the model."""
        for it in self.items:
            if it.name == name:
                return it
        raise KeyError(f"{self.name} has no control-table item {name!r}")


def _x_series(key, name, number, *, temp_limit, max_v, min_v, vel_limit, current, no_load_rpm):
    # Rows of the e-Manual's control table: 0, 7, 8, 9, 10, 11, 48, 52, 64, 65, 70, 108, 112, 116, 122,
    # 128, 132 (and Firmware 46 from its PING vector). Other rows and defaults: e-manual.
    items = [
        Item("model_number", 0, 2, number, writable=False),
        Item("model_information", 2, 4, 0, writable=False),
        Item("firmware_version", 6, 1, 46, writable=False),
        Item("id", 7, 1, 1),
        Item("baud_rate", 8, 1, 1),  # 1 = 57600 bps (ROBOTIS e-Manual)
        Item("return_delay_time", 9, 1, 250),  # x 2 us (ROBOTIS e-Manual)
        Item("drive_mode", 10, 1, 0),
        Item("operating_mode", 11, 1, 3),  # 3 = position (ROBOTIS e-Manual)
        Item("secondary_id", 12, 1, 255),
        Item("protocol_type", 13, 1, 2),
        Item("homing_offset", 20, 4, 0, signed=True),
        Item("moving_threshold", 24, 4, 10),
        Item("temperature_limit", 31, 1, temp_limit),
        Item("max_voltage_limit", 32, 2, max_v),
        Item("min_voltage_limit", 34, 2, min_v),
        Item("pwm_limit", 36, 2, 885),
        Item("velocity_limit", 44, 4, vel_limit),
        Item("max_position_limit", 48, 4, 4095),
        Item("min_position_limit", 52, 4, 0),
        Item("shutdown", 63, 1, 52),  # overheat | electrical shock | overload
        Item("torque_enable", 64, 1, 0),
        Item("led", 65, 1, 0),
        Item("status_return_level", 68, 1, 2),
        Item("registered_instruction", 69, 1, 0, writable=False),
        Item("hardware_error_status", 70, 1, 0, writable=False),
        Item("velocity_i_gain", 76, 2, 1000),
        Item("velocity_p_gain", 78, 2, 100),
        Item("position_d_gain", 80, 2, 4000 if current else 0),
        Item("position_i_gain", 82, 2, 0),
        Item("position_p_gain", 84, 2, 800 if current else 640),
        Item("feedforward_2nd_gain", 88, 2, 0),
        Item("feedforward_1st_gain", 90, 2, 0),
        Item("bus_watchdog", 98, 1, 0, signed=True),  # x 20 ms; -1 = tripped (e-manual)
        Item("goal_pwm", 100, 2, 885, signed=True),
        Item("goal_velocity", 104, 4, 0, signed=True),
        Item("profile_acceleration", 108, 4, 0),
        Item("profile_velocity", 112, 4, 0),
        Item("goal_position", 116, 4, 2048, signed=True),
        Item("realtime_tick", 120, 2, 0, writable=False),
        Item("moving", 122, 1, 0, writable=False),
        Item("moving_status", 123, 1, 0, writable=False),
        Item("present_pwm", 124, 2, 0, writable=False, signed=True),
        Item("present_load", 126, 2, 0, writable=False, signed=True),
        Item("present_velocity", 128, 4, 0, writable=False, signed=True),
        Item("present_position", 132, 4, 2048, writable=False, signed=True),
        Item("velocity_trajectory", 136, 4, 0, writable=False, signed=True),
        Item("position_trajectory", 140, 4, 0, writable=False, signed=True),
        Item("present_input_voltage", 144, 2, 120, writable=False),
        Item("present_temperature", 146, 1, 30, writable=False),
    ]
    if current:  # XM430 has current control (Current Limit 38, Goal Current 102)
        items += [Item("current_limit", 38, 2, 1193), Item("goal_current", 102, 2, 0, signed=True)]
    return ServoModel(
        key, name, number, 2.0, 46, 147, 64, tuple(items), 4096.0, (0, 4095), 0.229, no_load_rpm
    )


#: Supported models by key.
MODELS: dict[str, ServoModel] = {
    "xl430": _x_series(
        "xl430",
        "XL430-W250",
        1060,
        temp_limit=72,
        max_v=140,
        min_v=60,
        vel_limit=265,
        current=False,
        no_load_rpm=57.0,
    ),
    "xm430": _x_series(
        "xm430",
        "XM430-W350",
        1020,
        temp_limit=80,
        max_v=160,
        min_v=95,
        vel_limit=200,
        current=True,
        no_load_rpm=46.0,
    ),
    # AX-12A rows from the e-Manual's table: 3, 4, 6, 8, 24, 25, 30, 32, 36, 38, 46; the rest e-manual.
    "ax12": ServoModel(
        "ax12",
        "AX-12A",
        12,
        1.0,
        24,
        50,
        24,
        (
            Item("model_number", 0, 2, 12, writable=False),
            Item("firmware_version", 2, 1, 24, writable=False),
            Item("id", 3, 1, 1),
            Item("baud_rate", 4, 1, 1),  # 2 Mbps / (1 + 1) = 1 Mbps
            Item("return_delay_time", 5, 1, 250),  # x 2 us
            Item("cw_angle_limit", 6, 2, 0),
            Item("ccw_angle_limit", 8, 2, 1023),
            Item("temperature_limit", 11, 1, 70),
            Item("min_voltage_limit", 12, 1, 60),
            Item("max_voltage_limit", 13, 1, 140),
            Item("max_torque", 14, 2, 1023),
            Item("status_return_level", 16, 1, 2),
            Item("alarm_led", 17, 1, 36),
            Item("shutdown", 18, 1, 36),  # overheat | overload
            Item("torque_enable", 24, 1, 0),
            Item("led", 25, 1, 0),
            Item("cw_compliance_margin", 26, 1, 1),
            Item("ccw_compliance_margin", 27, 1, 1),
            Item("cw_compliance_slope", 28, 1, 32),
            Item("ccw_compliance_slope", 29, 1, 32),
            Item("goal_position", 30, 2, 512),
            Item("moving_speed", 32, 2, 0),
            Item("torque_limit", 34, 2, 1023),
            Item("present_position", 36, 2, 512, writable=False),
            Item("present_speed", 38, 2, 0, writable=False),
            Item("present_load", 40, 2, 0, writable=False),
            Item("present_voltage", 42, 1, 120, writable=False),
            Item("present_temperature", 43, 1, 30, writable=False),
            Item("registered", 44, 1, 0, writable=False),
            Item("moving", 46, 1, 0, writable=False),
            Item("lock", 47, 1, 0),
            Item("punch", 48, 2, 32),
        ),
        1024.0 * 360.0 / 300.0,
        (0, 1023),
        0.111,
        59.0,
    ),
}

# X-series Baud Rate codes (ROBOTIS e-Manual) and the AX-12A formula 2 Mbps / (value + 1).
X_BAUD_CODES = {
    0: 9600,
    1: 57600,
    2: 115200,
    3: 1_000_000,
    4: 2_000_000,
    5: 3_000_000,
    6: 4_000_000,
    7: 4_500_000,
}
X_OPERATING_MODES = (0, 1, 3, 4, 5, 16)
#: Servo motion models: the part's physics (gimbalsim.actuators) or exact profile following.
SERVO_MODELS = ("realistic", "ideal")


def baud_code(model: ServoModel, baud: int) -> int:
    """Baud Rate register value for ``baud`` bps on ``model``; ValueError if none fits."""
    if model.protocol == 2.0:
        for code, rate in X_BAUD_CODES.items():
            if rate == baud:
                return code
        raise ValueError(f"{model.name} has no baud rate {baud}; choose from {sorted(X_BAUD_CODES.values())}")
    code = round(2_000_000 / baud) - 1
    if not 0 <= code <= 254 or abs(2_000_000 / (code + 1) - baud) / baud > 0.03:
        raise ValueError(f"{model.name} cannot run at {baud} bps (2 Mbps / (n + 1))")
    return code


def baud_of(model: ServoModel, code: int) -> float:
    """Bits per second that Baud Rate register value ``code`` selects on ``model``."""
    if model.protocol == 2.0:
        return float(X_BAUD_CODES.get(code, 0))
    return 2_000_000 / (code + 1)


# -------------------------------------------------------------------------- servos ---


@dataclass
class ServoFaults:
    """Faults injected into one servo; counts are "next N replies", -1 means always.

    Attributes
    ----------
    no_reply : int
        Swallow this many replies (the servo hears but stays silent).
    corrupt : int
        Flip the checksum of this many replies.
    hardware_error : int
        Hardware Error Status bits on 2.0 (bit0 voltage, 2 overheat, 3 encoder,
        4 shock, 5 overload; ROBOTIS e-Manual), or the 1.0 status error bits (1 voltage,
        4 overheat, 32 overload) on the AX-12A. Nonzero raises the alert bit (2.0) in
        every status until a REBOOT clears it.
    error_reply : int
        Answer this many reads (READ, SYNC_READ, BULK_READ) with status error
        ``error_code`` and no data: a checksum-valid status a driver must not index.
    error_code : int
        The error byte of those statuses (0: result fail, 1, on 2.0; instruction, 64,
        on 1.0).
    """

    no_reply: int = 0
    corrupt: int = 0
    hardware_error: int = 0
    error_reply: int = 0
    error_code: int = 0


def _take(count: int) -> tuple[bool, int]:
    """(fault fires now, count left) for a "next N, -1 always" counter."""
    if count == 0:
        return False, 0
    return True, (count - 1 if count > 0 else -1)


def _locked(method):
    """Run ``method`` under the servo's own lock (the bus thread and a rig model or test
    may touch one servo at once; two concurrent advance() calls would integrate the
    same interval twice)."""

    def wrapper(self, *args, **kwargs):
        with self._lock:
            return method(self, *args, **kwargs)

    wrapper.__name__, wrapper.__doc__ = method.__name__, method.__doc__
    return wrapper


class SimServo:
    """One simulated servo: control-table memory, motion and faults.

    Parameters
    ----------
    model : ServoModel or str
    servo_id : int
        Written to the ID item.
    position : float, optional
        Initial present position, raw units (default: the centre, 2048 or 512).
    clock : callable, optional
        Monotonic time source in seconds (default :func:`time.monotonic`).
    servo_model : {"realistic", "ideal"}
        ``realistic`` (default): the horn is driven by the servo's own position loop,
        motor, payload, backlash and encoder (:class:`gimbalsim.actuators.DynamixelActuator`)
        chasing the profile; ``ideal``: the horn follows the profile exactly.
    payload : gimbalsim.actuators.Payload, optional
        What the horn carries (realistic model).
    supply_voltage : float
        V (realistic model; the torque–speed line scales with it).
    seed : int
        Seeds the realistic model (where in its backlash the gear train starts).

    Attributes
    ----------
    load : callable (t) -> (torque N·m, base angular acceleration rad/s²), or None
        External torque on the payload and the base's angular acceleration about this
        servo's axis at clock time t (set by a rig model; realistic model only).
    """

    #: Integration step of the motion model, s.
    STEP = 0.001

    def __init__(
        self,
        model: ServoModel | str,
        servo_id: int,
        *,
        position: float | None = None,
        clock=time.monotonic,
        servo_model: str = "realistic",
        payload=None,
        supply_voltage: float = 12.0,
        seed: int = 0,
    ) -> None:
        if servo_model not in SERVO_MODELS:
            raise ValueError(f"servo_model must be one of {SERVO_MODELS}, got {servo_model!r}")
        self.model = MODELS[model] if isinstance(model, str) else model
        if not 0 <= servo_id <= MAX_ID:
            raise ValueError(f"servo id {servo_id} is outside 0..{MAX_ID}")
        self._items = {it.name: it for it in self.model.items}
        self._owner = bytearray(self.model.table_size)  # 1 where a writable item lives
        for it in self.model.items:
            if it.writable:
                for a in range(it.address, it.address + it.size):
                    self._owner[a] = 1
        self.mem = bytearray(self.model.table_size)
        self._clock = clock
        self._lock = threading.RLock()
        self._timed: tuple[float, float] | None = None  # time-based profile of the move
        self.faults = ServoFaults()
        self._pos = float(self.model.item("present_position").default if position is None else position)
        self._vel = 0.0  # raw position units per second
        self._t = clock()
        self._t0 = self._t
        self._heard = self._t  # last instruction packet this servo received (Bus Watchdog)
        self.servo_model = servo_model
        self._gains_mem = b""
        self._gains_cached = None
        self.load = None
        self.actuator = None
        if servo_model == "realistic":
            from gimbalsim.actuators import DynamixelActuator

            self.actuator = DynamixelActuator(
                self.model.key,
                payload=payload,
                supply_voltage=supply_voltage,
                position=self._pos * self._rad_per_tick,
                seed=seed,
            )
        self._load_defaults(eeprom=True)
        self.set("id", servo_id)
        self.set("goal_position", round(self._pos))
        self._publish()

    # -- memory ---------------------------------------------------------------------

    def _load_defaults(self, *, eeprom: bool) -> None:
        for it in self.model.items:
            if eeprom or it.address >= self.model.eeprom_end:
                self._store(it, it.default)

    def _store(self, it: Item, value: int) -> None:
        self.mem[it.address : it.address + it.size] = int(value).to_bytes(
            it.size, "little", signed=it.signed and value < 0
        )

    def get(self, name: str) -> int:
        """Value of item ``name`` (sign-converted where the item is signed)."""
        it = self._items[name]
        return int.from_bytes(self.mem[it.address : it.address + it.size], "little", signed=it.signed)

    def set(self, name: str, value: int) -> None:
        """Store ``value`` in item ``name`` directly (no access rules: a test back door)."""
        self._store(self._items[name], int(value))

    @property
    def servo_id(self) -> int:
        """Current ID (it can be rewritten over the bus)."""
        return self.get("id")

    @property
    def torque(self) -> bool:
        """Torque Enable."""
        return bool(self.get("torque_enable"))

    @_locked
    def read_bytes(self, address: int, length: int) -> tuple[bytes, str | None]:
        """Bytes at ``address``; (b"", reason) when the range leaves the table."""
        if length < 1 or address < 0 or address + length > self.model.table_size:
            return b"", _ACCESS
        self.advance()
        return bytes(self.mem[address : address + length]), None

    @_locked
    def write_bytes(self, address: int, data: bytes) -> str | None:
        """Apply a WRITE as the servo firmware would; returns the rejection reason or None.

        Rules: every byte must belong to a writable item; EEPROM (below ``eeprom_end``)
        only with torque off on X (e-Manual: else error 7 access); values range-checked;
        goal position within the position limits in position mode.
        """
        n = len(data)
        if n < 1 or address < 0 or address + n > self.model.table_size:
            return _ACCESS
        if not all(self._owner[address : address + n]):
            return _ACCESS
        if self.model.protocol == 2.0 and address < self.model.eeprom_end and self.torque:
            return _ACCESS
        self.advance()
        new = bytearray(self.mem)
        new[address : address + n] = data
        reason = self._validate(new, address, n)
        if reason is not None:
            return reason
        was_on = self.torque
        self.mem[:] = new
        if self.faults.hardware_error and self._shutdown_bits():
            self.set("torque_enable", 0)  # latched shutdown: torque stays off until reboot
        if not was_on and self.torque:
            # Torque on holds where the horn is: the goal becomes the present position.
            self._pos, self._vel = self._horn_ticks(), 0.0
            if not self._touched(address, n, "goal_position"):
                self.set("goal_position", round(self._pos))
        if self._touched(address, n, "goal_position"):
            self._timed = self._time_profile()
        self._publish()
        return None

    def _time_profile(self) -> tuple[float, float] | None:
        """(vmax, amax) of a time-based move from here to the goal, or None.

        Drive Mode bit 2 (ROBOTIS e-Manual) makes Profile Velocity the move's duration and
        Profile Acceleration its ramp time, both in ms; the ramp is at most half the
        duration (e-manual). 0 duration: unlimited, as in velocity-based profiles.
        """
        if self.model.protocol != 2.0 or not self.get("drive_mode") & 0x04:
            return None
        t_total = self.get("profile_velocity") / 1000.0
        if t_total <= 0:
            return None
        t_acc = min(self.get("profile_acceleration") / 1000.0, t_total / 2.0)
        dist = abs(self.get("goal_position") - self._pos)
        vmax = dist / (t_total - t_acc) if dist else 0.0
        return vmax, (vmax / t_acc if t_acc > 0 else math.inf)

    def _touched(self, address: int, n: int, name: str) -> bool:
        it = self._items.get(name)
        return it is not None and address < it.address + it.size and it.address < address + n

    def _validate(self, new: bytearray, address: int, n: int) -> str | None:
        def val(name):
            it = self._items[name]
            return int.from_bytes(new[it.address : it.address + it.size], "little", signed=it.signed)

        def hit(name):
            return self._touched(address, n, name)

        if hit("id") and val("id") > MAX_ID:
            return _RANGE
        if hit("torque_enable") and val("torque_enable") > 1:
            return _RANGE
        if self.model.protocol == 2.0:
            if self.get("bus_watchdog") == -1 and any(hit(g) for g in self._GOALS if g in self._items):
                return _RANGE  # a tripped Bus Watchdog: Goal items are read-only (e-manual)
            if hit("bus_watchdog") and not 0 <= val("bus_watchdog") <= 127:
                return _RANGE
            if hit("operating_mode") and val("operating_mode") not in X_OPERATING_MODES:
                return _RANGE
            if hit("baud_rate") and val("baud_rate") not in X_BAUD_CODES:
                return _RANGE
            if (hit("profile_velocity") or hit("profile_acceleration")) and (
                val("profile_velocity") > 32767 or val("profile_acceleration") > 32767
            ):
                return _RANGE
            if hit("goal_position") and self.get("operating_mode") == 3:
                if not val("min_position_limit") <= val("goal_position") <= val("max_position_limit"):
                    return _LIMIT
            if hit("goal_position") and self.get("operating_mode") == 4:
                if abs(val("goal_position")) > 1_048_575:
                    return _RANGE
        else:
            for name in (
                "goal_position",
                "cw_angle_limit",
                "ccw_angle_limit",
                "moving_speed",
                "torque_limit",
                "max_torque",
            ):
                if hit(name) and val(name) > 1023:
                    return _RANGE
            if hit("goal_position") and not val("cw_angle_limit") <= val("goal_position") <= val(
                "ccw_angle_limit"
            ):
                return _LIMIT
        return None

    # -- motion ---------------------------------------------------------------------

    def _limits(self) -> tuple[float, float]:
        """(max speed units/s, max acceleration units/s^2, inf = unlimited)."""
        m = self.model
        per_rpm = m.ticks_per_rev / 60.0  # units/s per rpm
        if m.protocol == 2.0 and self.get("drive_mode") & 0x04:
            if self._timed is not None:
                return self._timed
            return min(self.get("velocity_limit") * m.speed_unit_rpm, m.no_load_rpm) * per_rpm, math.inf
        if m.protocol == 2.0:
            # Profile Velocity 0.229 rpm/unit, 0 = unlimited (capped by Velocity Limit);
            # Profile Acceleration 214.577 rev/min^2 per unit, 0 = unlimited (ROBOTIS e-Manual).
            cap = min(self.get("velocity_limit") * m.speed_unit_rpm, m.no_load_rpm)
            pv = self.get("profile_velocity") * m.speed_unit_rpm
            vmax = (min(pv, cap) if pv > 0 else cap) * per_rpm
            pa = self.get("profile_acceleration")
            amax = pa * 214.577 / 60.0 * per_rpm if pa > 0 else math.inf
            return vmax, amax
        ms = self.get("moving_speed") * m.speed_unit_rpm  # AX: 0.111 rpm/unit, 0 = max
        vmax = (min(ms, m.no_load_rpm) if ms > 0 else m.no_load_rpm) * per_rpm
        return vmax, math.inf

    #: Bus Watchdog unit, s (e-manual: 1-127 x 20 ms).
    WATCHDOG_UNIT = 0.02
    #: Goal items a tripped Bus Watchdog makes read-only (e-manual).
    _GOALS = ("goal_pwm", "goal_current", "goal_velocity", "goal_position")

    @_locked
    def hear(self, now: float | None = None) -> None:
        """An instruction packet reached this servo: restart its Bus Watchdog interval
        (after applying a trip that fell inside the silence that ends now)."""
        now = self._clock() if now is None else now
        self.advance(now)
        self._heard = now

    @property
    def watchdog_tripped(self) -> bool:
        """The Bus Watchdog fired (the item reads -1), brought up to date."""
        with self._lock:
            self.advance()
            return self.model.protocol == 2.0 and self.get("bus_watchdog") == -1

    def _watchdog_deadline(self) -> float | None:
        if self.model.protocol != 2.0:
            return None
        wd = self.get("bus_watchdog")
        return self._heard + wd * self.WATCHDOG_UNIT if wd > 0 else None

    @_locked
    def advance(self, now: float | None = None) -> None:
        """Integrate the motion up to ``now`` (default: the clock) and update registers."""
        now = self._clock() if now is None else now
        deadline = self._watchdog_deadline()
        if deadline is not None and now > deadline and deadline >= self._t:
            # The watchdog fired inside this interval: move until then, then stop there.
            self._integrate(deadline)
            self._pos, self._vel = float(round(self._pos)), 0.0
            self._timed = None
            self.set("goal_position", round(self._pos))
            self.set("bus_watchdog", -1)
            self._publish()
        elif deadline is not None and deadline < self._t:
            self.set("bus_watchdog", -1)  # fired before this servo was last integrated
        self._integrate(now)

    @property
    def _rad_per_tick(self) -> float:
        return 2.0 * math.pi / self.model.ticks_per_rev

    def _horn_ticks(self) -> float:
        """The horn's true position, raw units (the profile's, in the ideal model)."""
        if self.actuator is None:
            return self._pos
        return self.actuator.horn / self._rad_per_tick

    def _gains(self):
        # The gain items sit at 24-91 (X) and 26-49 (AX); re-read only when those change.
        key = bytes(self.mem[24:92])
        if self._gains_mem != key:
            self._gains_mem = key
            self._gains_cached = self._read_gains()
        return self._gains_cached

    def _read_gains(self):
        from gimbalsim.actuators import DynamixelGains

        if self.model.protocol == 2.0:
            return DynamixelGains(
                p=self.get("position_p_gain"),
                i=self.get("position_i_gain"),
                d=self.get("position_d_gain"),
                ff1=self.get("feedforward_1st_gain"),
                ff2=self.get("feedforward_2nd_gain"),
                moving_threshold=self.get("moving_threshold"),
                pwm_limit=self.get("pwm_limit"),
            )
        return DynamixelGains(
            compliance_margin=self.get("cw_compliance_margin"),
            compliance_slope=self.get("cw_compliance_slope"),
            punch=self.get("punch"),
            pwm_limit=self.get("torque_limit"),
        )

    def _integrate(self, now: float) -> None:
        if self.actuator is None:
            self._integrate_profile(now)
            return
        # Realistic: the profile (the ideal model's motion) is the firmware's desired
        # trajectory; the actuator's loop chases it one step at a time.
        act = self.actuator
        act.gains = self._gains()
        rpt = self._rad_per_tick
        on = self.torque and not self._shutdown_bits()
        if not on:  # the train holds the horn; the profile follows its own rules
            self._integrate_profile(now)
            return
        mode = self.get("operating_mode") if self.model.protocol == 2.0 else 3
        positional = mode in (3, 4, 5)
        if positional:
            vmax, amax = self._limits()
            goal = float(self.get("goal_position"))
        steps = 0
        while self._t < now - 1e-12:
            steps += 1
            if steps % 20 == 0 and self._settled(act, goal if positional else None):
                # At rest with nothing pushing: the rest of the gap changes nothing, so a
                # servo idle for seconds answers its next packet at once.
                self._t = now
                break
            t_next = min(now, self._t + self.STEP)
            h = t_next - self._t
            v0 = self._vel
            if positional:
                self._t = t_next
                self._move_to(goal, vmax, amax, h)
            else:
                self._integrate_profile(t_next, publish=False)
            ext, alpha = self.load(t_next) if self.load is not None else (0.0, 0.0)
            act.step(
                h,
                self._pos * rpt,
                self._vel * rpt,
                (self._vel - v0) / h * rpt,
                external_torque=ext,
                base_acceleration=alpha,
                torque_on=on,
            )
        self._publish()

    def _settled(self, act, goal) -> bool:
        """Whether the realistic servo is at rest for good: profile at its goal, horn and
        train still, no external load, and no integral term left to wind up."""
        if goal is None or self.load is not None or self._vel != 0.0 or self._pos != goal:
            return False
        # No drive and no motion (not just a turning point of an oscillation).
        if abs(act.speed) > 1e-5 or abs(act.pwm) > 1e-9:
            return False
        return act.gains.i == 0 or round(goal) == act.encoder()

    def _integrate_profile(self, now: float, publish: bool = True) -> None:
        dt_total = now - self._t
        if dt_total <= 0:
            return
        self._t = now
        if self.torque and not self._shutdown_bits():
            mode = self.get("operating_mode") if self.model.protocol == 2.0 else 3
            vmax, amax = self._limits()
            if mode in (3, 4, 5):
                self._move_to(float(self.get("goal_position")), vmax, amax, dt_total)
            elif mode == 1:
                goal_v = (
                    self.get("goal_velocity") * self.model.speed_unit_rpm * self.model.ticks_per_rev / 60.0
                )
                goal_v = max(-vmax, min(vmax, goal_v))
                self._spin(goal_v, amax, dt_total)
            else:  # PWM / current modes are not simulated: the horn coasts to rest
                self._vel = 0.0
        else:
            self._vel = 0.0  # torque off: nothing drives the horn (no external load modelled)
        if publish:
            self._publish()

    def _spin(self, goal_v: float, amax: float, dt_total: float) -> None:
        if math.isinf(amax):
            self._pos += goal_v * dt_total
            self._vel = goal_v
            return
        remaining = dt_total
        while remaining > 0:
            dt = min(self.STEP, remaining)
            remaining -= dt
            dv = max(-amax * dt, min(amax * dt, goal_v - self._vel))
            self._vel += dv
            self._pos += self._vel * dt
            if self._vel == goal_v and remaining > 0:
                self._pos += goal_v * remaining
                return

    def _move_to(self, goal: float, vmax: float, amax: float, dt_total: float) -> None:
        # Trapezoid: accelerate at amax up to vmax, brake so as to stop on the goal.
        remaining = dt_total
        while remaining > 0:
            d = goal - self._pos
            if abs(d) < 1e-9 and abs(self._vel) < 1e-9:
                self._pos, self._vel = goal, 0.0
                return
            dt = min(self.STEP, remaining)
            remaining -= dt
            if math.isinf(amax):
                step = math.copysign(min(abs(d), vmax * dt), d)
                self._pos += step
                self._vel = step / dt if abs(d) > vmax * dt else 0.0
                if self._vel == 0.0:
                    self._pos = goal
                continue
            # Fastest speed that can still stop on the goal braking at amax from the
            # next step on (the discrete form of sqrt(2 a d), so braking starts on time).
            h = 0.5 * amax * dt
            v_des = math.copysign(min(vmax, math.sqrt(h * h + 2.0 * amax * abs(d)) - h), d)
            dv = max(-amax * dt, min(amax * dt, v_des - self._vel))
            v_new = self._vel + dv
            new_pos = self._pos + 0.5 * (self._vel + v_new) * dt
            if (goal - new_pos) * d <= 0 or (abs(goal - new_pos) < 0.5 and abs(v_new) < amax * dt):
                self._pos, self._vel = goal, 0.0  # arrived (within the last step)
            else:
                self._pos, self._vel = new_pos, v_new

    def _shutdown_bits(self) -> int:
        return self.faults.hardware_error & self.get("shutdown")

    def _publish(self) -> None:
        """Copy the motion state into the read-only registers."""
        m = self.model
        if self.actuator is None:
            moving = int(
                abs(self._vel) > 0.0 or abs(self.get("goal_position") - self._pos) >= 1.0 and self.torque
            )
            units = self._vel * 60.0 / m.ticks_per_rev / m.speed_unit_rpm
            pos = round(self._pos)
        else:
            speed = self.actuator.speed / self._rad_per_tick
            units = speed * 60.0 / m.ticks_per_rev / m.speed_unit_rpm
            pos = self.actuator.encoder()
            # Moving: the velocity is above Moving Threshold (X series, e-Manual) or the
            # profile is still running.
            threshold = self.get("moving_threshold") if m.protocol == 2.0 else 1
            moving = int(abs(units) > threshold or abs(self._vel) > 0.0)
        self.set("present_position", pos if m.protocol == 2.0 else max(0, min(1023, pos)))
        self.set("moving", moving)
        if m.protocol == 2.0:
            self.set("present_velocity", round(units))
            self.set("moving_status", moving << 1)
            self.set("realtime_tick", int((self._t - self._t0) * 1000) % 32768)
            self.set("hardware_error_status", self.faults.hardware_error)
        else:
            # AX Present Speed: 0-1023 counter-clockwise, +1024 (bit 10) clockwise.
            mag = min(1023, round(abs(units)))
            self.set("present_speed", mag | (1024 if units < 0 else 0))

    # -- state for rig models and tests -----------------------------------------------

    @property
    def position(self) -> float:
        """True horn position, raw units (float, not rounded)."""
        with self._lock:
            self.advance()
            return self._horn_ticks()

    @position.setter
    def position(self, value: float) -> None:
        with self._lock:
            self.advance()
            self._pos, self._vel = float(value), 0.0
            if self.actuator is not None:
                self.actuator.place(self._pos * self._rad_per_tick)
            self._timed = None
            self._publish()

    @property
    def position_rad(self) -> float:
        """True horn angle relative to the centre (2048 on X, 512 on AX), rad."""
        centre = (self.model.position_range[1] + 1) / 2
        return (self.position - centre) * 2.0 * math.pi / self.model.ticks_per_rev

    @property
    def horn_rad(self) -> float:
        """Horn angle relative to the centre, rad, as last integrated (no advance: safe
        to read from inside another servo's integration, e.g. by a payload model)."""
        centre = (self.model.position_range[1] + 1) / 2
        return (self._horn_ticks() - centre) * self._rad_per_tick

    @property
    def moving(self) -> bool:
        """The Moving flag, brought up to date."""
        with self._lock:
            self.advance()
            return bool(self.get("moving"))

    @property
    def velocity(self) -> float:
        """True horn velocity, raw position units per second."""
        with self._lock:
            self.advance()
            return self._vel if self.actuator is None else self.actuator.speed / self._rad_per_tick

    @_locked
    def reboot(self) -> None:
        """REBOOT: RAM back to defaults, hardware error cleared, torque off; EEPROM kept."""
        self.advance()
        self._pos = self._horn_ticks()
        self.faults.hardware_error = 0
        self._load_defaults(eeprom=False)
        self.set("goal_position", round(self._pos))
        self._vel = 0.0
        self._timed = None
        self._publish()

    def status_error(self) -> int:
        """Bits every status packet carries now: alert 0x80 (2.0) or the 1.0 error bits."""
        if not self.faults.hardware_error:
            return 0
        return ERR2_ALERT if self.model.protocol == 2.0 else self.faults.hardware_error & 0x7F


# ----------------------------------------------------------------------------- bus ---


def _termios_speeds() -> dict[int, int]:
    """termios speed constant -> bps, for the rates the dynamixel-sdk can set (the
    library's one table, :data:`gimbalkit.devices.dynamixel.bus.SDK_BAUDS`); a line set
    to any other speed is not checked against the servos' baud rate."""
    from gimbalkit.devices.dynamixel.bus import SDK_BAUDS

    return {getattr(termios, f"B{r}"): r for r in SDK_BAUDS if hasattr(termios, f"B{r}")}


_SPEEDS = _termios_speeds()


class DynamixelBusSim:
    """A chain of simulated servos on a pseudo-terminal.

    Parameters
    ----------
    ids : iterable of int
        Servo IDs on the bus.
    model : str
        Model key for every servo (``"xl430"``, ``"xm430"``, ``"ax12"``); ``models``
        overrides per ID. All servos on one bus speak the same protocol.
    models : dict, optional
        ``{id: model key}`` for mixed buses.
    baud : int
        Baud Rate every servo is configured for (bps). The SDK must open the port at
        the same rate or the servos stay silent, as on a real bus.
    check_baud : bool
        Compare the pty's line speed with each servo's baud rate (default True).
    wire_time : bool
        Also wait the time the reply would take on the wire (10 bits per byte) before
        writing it, to make latencies comparable with a real bus (default False).
    clock : callable
        Monotonic clock in seconds, shared by the servos' motion models.
    fast_forward : bool
        Run on simulated time (:attr:`clock`, a :class:`gimbalsim.smbus.VirtualClock`)
        instead of the host's: the time moves by each packet's wire time at the servos'
        baud rate (10 bits a byte) plus the Return Delay Time, and by whatever the client
        sleeps on ``bus.clock.sleep``; replies are written at once. A test of ten seconds
        of servo motion then takes as long as its packets take to exchange over the pty.
        Not with ``clock=``.
    servo_model : {"realistic", "ideal"}
        The servos' motion model (see :class:`SimServo`; default realistic).
    payload : gimbalsim.actuators.Payload, optional
        What each horn carries (realistic model).
    supply_voltage : float
        V (realistic model).

    Attributes
    ----------
    port : str
        Path of the pty slave, for ``PortHandler(port)``.
    servos : dict
        ``{id: SimServo}``.
    rx_log : collections.deque
        The last 256 packets received, raw bytes, oldest first.
    counters : dict
        ``packets``, ``bad_checksums``, ``garbage_bytes``, ``replies``.
    clock : gimbalsim.smbus.VirtualClock or None
        The simulated time in fast-forward (``clock.now()``, ``clock.sleep(s)``); None
        when the twin runs on the host's clock.
    """

    def __init__(
        self,
        ids=(1,),
        *,
        model: str = "xl430",
        models: dict | None = None,
        baud: int = 1_000_000,
        check_baud: bool = True,
        wire_time: bool = False,
        clock=None,
        servo_model: str = "realistic",
        payload=None,
        supply_voltage: float = 12.0,
        fast_forward: bool = False,
    ) -> None:
        from gimbalsim.smbus.clock import VirtualClock

        if fast_forward and clock is not None:
            raise ValueError(
                "fast_forward runs on the twin's own simulated clock (bus.clock); do not pass clock="
            )
        self.fast_forward = bool(fast_forward)
        self.clock = VirtualClock() if fast_forward else None
        if clock is None:
            clock = self.clock.now if self.clock is not None else time.monotonic
        models = dict(models or {})
        ids = [int(i) for i in ids]
        if not ids:
            raise ValueError("a simulated bus needs at least one servo id")
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate servo ids in {ids}")
        unknown = {m for m in [model, *models.values()] if m not in MODELS}
        if unknown:
            raise ValueError(f"unknown servo model(s) {sorted(unknown)}; known: {sorted(MODELS)}")
        self.servos: dict[int, SimServo] = {}
        for i in ids:
            m = MODELS[models.get(i, model)]
            servo = SimServo(
                m,
                i,
                clock=clock,
                servo_model=servo_model,
                payload=payload,
                supply_voltage=supply_voltage,
                seed=i,
            )
            servo.set("baud_rate", baud_code(m, baud))
            self.servos[i] = servo
        protocols = {s.model.protocol for s in self.servos.values()}
        if len(protocols) != 1:
            raise ValueError("all servos on one simulated bus must speak the same protocol")
        self.protocol = protocols.pop()
        self.servo_model = servo_model
        self.check_baud = check_baud
        self.wire_time = wire_time
        self.rx_log: deque[bytes] = deque(maxlen=256)
        self.counters = {"packets": 0, "bad_checksums": 0, "garbage_bytes": 0, "replies": 0}
        self._reader = PacketReader(self.protocol)
        self._lock = threading.RLock()
        self._thread: threading.Thread | None = None
        self._master = self._slave = -1
        self._wake_r = self._wake_w = -1
        self.port = ""

    # -- lifecycle ------------------------------------------------------------------

    def start(self) -> DynamixelBusSim:
        """Open the pty and start serving; returns ``self``."""
        if self._thread is not None:
            return self
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no line discipline: the bus is binary
        self.port = os.ttyname(self._slave)
        self._wake_r, self._wake_w = os.pipe()
        self._stopping = False
        self._thread = threading.Thread(target=self._serve, name=f"dxl-sim {self.port}", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving and close the pty. Safe to call twice."""
        if self._thread is None:
            return
        self._stopping = True
        os.write(self._wake_w, b"x")
        self._thread.join(timeout=2.0)
        self._thread = None
        for fd in (self._master, self._slave, self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
        self._master = self._slave = self._wake_r = self._wake_w = -1

    def __enter__(self) -> DynamixelBusSim:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- access for tests and rig models ---------------------------------------------

    def servo(self, servo_id: int) -> SimServo:
        """The simulated servo that currently answers to ``servo_id``."""
        with self._lock:
            for s in self.servos.values():
                if s.servo_id == servo_id:
                    return s
        raise KeyError(f"no simulated servo with id {servo_id} (ids: {self.ids()})")

    def ids(self) -> list[int]:
        """IDs the servos answer to now (an ID written over the bus changes this)."""
        with self._lock:
            return sorted(s.servo_id for s in self.servos.values())

    def inject(
        self,
        servo_id: int,
        *,
        no_reply: int | bool | None = None,
        corrupt: int | bool | None = None,
        hardware_error: int | None = None,
        error_reply: int | bool | None = None,
        error_code: int | None = None,
    ) -> None:
        """Inject faults into one servo (see :class:`ServoFaults`; True means always)."""
        with self._lock:
            f = self.servo(servo_id).faults
            if error_reply is not None:
                f.error_reply = -1 if error_reply is True else int(error_reply)
            if error_code is not None:
                f.error_code = int(error_code)
            if no_reply is not None:
                f.no_reply = -1 if no_reply is True else int(no_reply)
            if corrupt is not None:
                f.corrupt = -1 if corrupt is True else int(corrupt)
            if hardware_error is not None:
                s = self.servo(servo_id)
                s.advance()
                f.hardware_error = int(hardware_error)
                if s._shutdown_bits():
                    s.set("torque_enable", 0)  # shutdown bits latch torque off (e-manual)
                s._publish()

    def clear_faults(self, servo_id: int | None = None) -> None:
        """Remove every injected fault from one servo, or from all."""
        with self._lock:
            targets = [self.servo(servo_id)] if servo_id is not None else self.servos.values()
            for s in targets:
                s.faults = ServoFaults()
                s._publish()

    # -- serving --------------------------------------------------------------------

    #: Silence after which a partial packet is dropped, s (a corrupted length field
    #: must not swallow the packets that follow it for ever).
    IDLE_RESET = 0.02

    def _serve(self) -> None:
        while not self._stopping:
            timeout = self.IDLE_RESET if self._reader.pending else 0.5
            try:
                ready, _, _ = select.select([self._master, self._wake_r], [], [], timeout)
            except (OSError, ValueError):
                return
            if self._wake_r in ready:
                return
            if self._master not in ready:
                if self._reader.pending:
                    with self._lock:
                        self._reader.flush()
                        self.counters["garbage_bytes"] = self._reader.garbage_bytes
                continue
            try:
                data = os.read(self._master, 4096)
            except OSError:  # EIO while no slave is open cannot happen (we hold it); be safe
                time.sleep(0.001)
                continue
            replies: list[tuple[float, bytes]] = []
            with self._lock:
                for pkt in self._reader.feed(data):
                    self.counters["packets"] += 1
                    self.rx_log.append(pkt.raw)
                    if self.clock is not None:  # fast-forward: the request's time on the wire
                        self.clock.advance(self._wire_seconds(len(pkt.raw)))
                    replies += self._handle(pkt)
                self.counters["bad_checksums"] = self._reader.bad_checksums
                self.counters["garbage_bytes"] = self._reader.garbage_bytes
            for delay, reply in replies:
                if self.clock is not None:  # the return delay and the reply's wire time pass at once
                    self.clock.advance(delay + (0.0 if self.wire_time else self._wire_seconds(len(reply))))
                elif delay > 0:
                    time.sleep(delay)
                try:
                    os.write(self._master, reply)
                except OSError:
                    pass
                self.counters["replies"] += 1

    def _wire_seconds(self, n_bytes: int) -> float:
        """Seconds ``n_bytes`` take on the bus at the servos' baud rate (8N1: 10 bits a byte)."""
        servo = next(iter(self.servos.values()))
        baud = baud_of(servo.model, servo.get("baud_rate"))
        return n_bytes * 10.0 / baud if baud > 0 else 0.0

    def _line_baud(self) -> int | None:
        try:
            return _SPEEDS.get(termios.tcgetattr(self._master)[5])
        except (termios.error, OSError):
            return None

    def _hears(self, servo: SimServo, line: int | None) -> bool:
        if not self.check_baud or line is None:
            return True
        rate = baud_of(servo.model, servo.get("baud_rate"))
        return rate > 0 and abs(rate - line) / line <= 0.03

    def _reply(
        self, servo: SimServo, error: int, params: bytes = b"", reply_id: int | None = None
    ) -> list[tuple[float, bytes]]:
        """A status from ``servo`` with its delay, after applying reply faults."""
        error |= servo.status_error()
        sid = servo.servo_id if reply_id is None else reply_id
        if servo.model.protocol == 2.0:
            raw = encode_status_v2(sid, error, params)
        else:
            raw = encode_status_v1(sid, error, params)
        fire, servo.faults.no_reply = _take(servo.faults.no_reply)
        if fire:
            return []
        fire, servo.faults.corrupt = _take(servo.faults.corrupt)
        if fire:
            raw = raw[:-1] + bytes([raw[-1] ^ 0xA5])
        delay = servo.get("return_delay_time") * 2e-6  # Return Delay Time x 2 us
        if self.wire_time:
            delay += len(raw) * 10.0 / baud_of(servo.model, servo.get("baud_rate"))
        return [(delay, raw)]

    def _read_reply(self, s: SimServo, address: int, length: int) -> list[tuple[float, bytes]]:
        """The status answering a read of ``length`` bytes at ``address`` (faults applied)."""
        err = _ERR2 if self.protocol == 2.0 else _ERR1
        fire, s.faults.error_reply = _take(s.faults.error_reply)
        if fire:
            code = s.faults.error_code or (ERR2_RESULT_FAIL if self.protocol == 2.0 else ERR1_INSTRUCTION)
            return self._reply(s, code)
        data, reason = s.read_bytes(address, length)
        return self._reply(s, err[reason] if reason else 0, data)

    def _handle(self, pkt: Packet) -> list[tuple[float, bytes]]:
        line = self._line_baud()
        present = [s for s in self.servos.values() if self._hears(s, line)]
        by_id = {s.servo_id: s for s in present}
        err = _ERR2 if self.protocol == 2.0 else _ERR1
        if pkt.servo_id == BROADCAST_ID:
            targets = present
        elif pkt.servo_id in by_id:
            targets = [by_id[pkt.servo_id]]
        else:
            return []
        if pkt.checksum_ok:
            for s in targets:
                s.hear()
        if not pkt.checksum_ok:
            # A servo answers a packet addressed to it with a CRC / checksum error.
            if pkt.servo_id == BROADCAST_ID:
                return []
            return self._reply(targets[0], err[_CHECKSUM])
        broadcast = pkt.servo_id == BROADCAST_ID
        inst, p = pkt.instruction, pkt.params
        v2 = self.protocol == 2.0

        def level_allows(s: SimServo, reading: bool) -> bool:
            # Status Return Level: 0 PING only, 1 PING + reads, 2 everything.
            lvl = s.get("status_return_level")
            return lvl >= 2 or (lvl == 1 and reading)

        out: list[tuple[float, bytes]] = []
        if inst == PING:
            if broadcast and not v2:
                return []  # 1.0 has no broadcast ping reply
            for s in sorted(targets, key=lambda s: s.servo_id):
                s.advance()
                params = bytes([s.model.number & 0xFF, s.model.number >> 8, s.model.firmware]) if v2 else b""
                out += self._reply(s, 0, params)
            return out
        if inst == READ:
            if broadcast:
                return []
            s = targets[0]
            if v2:
                if len(p) != 4:
                    return self._reply(s, err[_LENGTH]) if level_allows(s, True) else []
                addr, length = p[0] | (p[1] << 8), p[2] | (p[3] << 8)
            else:
                if len(p) != 2:
                    return self._reply(s, err[_LENGTH]) if level_allows(s, True) else []
                addr, length = p[0], p[1]
            if not level_allows(s, True):
                s.read_bytes(addr, length)
                return []
            return self._read_reply(s, addr, length)
        if inst == WRITE:
            na = 2 if v2 else 1
            if len(p) < na + 1:
                return [] if broadcast else self._reply(targets[0], err[_LENGTH])
            addr = p[0] | (p[1] << 8) if v2 else p[0]
            for s in targets:
                # The status answers from the ID the packet was addressed to, even when
                # the WRITE changed the ID (so the SDK's TxRx sees its reply).
                before = s.servo_id
                reason = s.write_bytes(addr, p[na:])
                if not broadcast and level_allows(s, False):
                    out += self._reply(s, err[reason] if reason else 0, reply_id=before)
            return out
        if inst == SYNC_WRITE and broadcast:
            na = 2 if v2 else 1
            if len(p) < 2 * na:
                return []
            addr = p[0] | (p[1] << 8) if v2 else p[0]
            length = p[2] | (p[3] << 8) if v2 else p[1]
            body = p[2 * na :]
            if length < 1 or len(body) % (length + 1):
                return []  # malformed: every servo ignores it (no reply to a broadcast)
            for k in range(0, len(body), length + 1):
                hit = by_id.get(body[k])
                if hit is not None:
                    hit.write_bytes(addr, body[k + 1 : k + 1 + length])
            return []
        if inst == SYNC_READ and broadcast and v2:
            if len(p) < 5:
                return []
            addr, length = p[0] | (p[1] << 8), p[2] | (p[3] << 8)
            for sid in p[4:]:
                hit = by_id.get(sid)
                if hit is None or not level_allows(hit, True):
                    continue
                out += self._read_reply(hit, addr, length)
            return out
        if inst == BULK_READ and broadcast and v2:
            if len(p) % 5:
                return []
            for k in range(0, len(p), 5):
                hit = by_id.get(p[k])
                if hit is None or not level_allows(hit, True):
                    continue
                addr, length = p[k + 1] | (p[k + 2] << 8), p[k + 3] | (p[k + 4] << 8)
                out += self._read_reply(hit, addr, length)
            return out
        if inst == REBOOT and v2:
            for s in targets:
                if not broadcast and level_allows(s, False):
                    out += self._reply(s, 0)  # the status goes out before the restart
                s.reboot()
            return out
        if broadcast:
            return []  # unknown broadcast instruction: nobody answers
        s = targets[0]
        return self._reply(s, err[_INSTRUCTION]) if level_allows(s, False) else []


# ----------------------------------------------------------------------------- CLI ---


def add_arguments(parser) -> None:
    """Options of ``python -m gimbalsim dynamixel``."""
    parser.add_argument("--ids", default="1,2", help="comma-separated servo IDs on the bus (default 1,2)")
    parser.add_argument(
        "--protocol",
        choices=("1.0", "2.0"),
        default=None,
        help="protocol; default follows --model (2.0 for X series)",
    )
    parser.add_argument(
        "--model",
        choices=sorted(MODELS),
        default=None,
        help="servo model (default xl430, or ax12 with --protocol 1.0)",
    )
    parser.add_argument(
        "--baud", type=int, default=1_000_000, help="baud rate the servos are set to, bps (default 1000000)"
    )
    parser.add_argument(
        "--return-delay",
        type=int,
        default=None,
        metavar="UNITS",
        help="Return Delay Time register, x 2 us (default: model's 250)",
    )
    parser.add_argument(
        "--wire-time", action="store_true", help="also wait each reply's time on the wire at the servo's baud"
    )
    parser.add_argument(
        "--servo-model",
        choices=SERVO_MODELS,
        default="realistic",
        help="realistic (default): the part's position loop, motor, backlash and encoder "
        "(gimbalsim.actuators); ideal: the horn follows the profile exactly",
    )
    parser.add_argument(
        "--payload",
        default=None,
        metavar="KG,M",
        help="camera mass (kg) and centre-of-mass offset from the axis (m) each horn carries "
        "(realistic model; default none)",
    )
    parser.add_argument(
        "--voltage",
        type=float,
        default=12.0,
        metavar="V",
        help="supply voltage (realistic model; default 12)",
    )


_FAULT_KEYS = ("no_reply", "corrupt", "hardware_error", "error_reply", "error_code")


def fault_command(sim: DynamixelBusSim, line: str) -> str:
    """Apply one fault command line to ``sim``; returns what was done.

    ``inject ID KEY=VALUE ...`` (keys: no_reply, corrupt, hardware_error, error_reply,
    error_code; values are integers, ``0x`` allowed, or ``always`` for the counts) and
    ``clear [ID]``. Blank lines and ``#`` comments do nothing.

    Raises
    ------
    ValueError
        An unknown command, key, servo id or value (the message says which).
    """
    words = line.split("#", 1)[0].split()
    if not words:
        return "nothing"
    cmd, rest = words[0], words[1:]
    try:
        if cmd == "clear" and len(rest) <= 1:
            sid = int(rest[0], 0) if rest else None
            sim.clear_faults(sid)
            return f"cleared {'servo ' + str(sid) if sid is not None else 'every servo'}"
        if cmd == "inject" and len(rest) >= 2:
            sid = int(rest[0], 0)
            kwargs: dict = {}
            for item in rest[1:]:
                key, sep, value = item.partition("=")
                if not sep or key not in _FAULT_KEYS:
                    raise ValueError(f"{item!r}: expected KEY=VALUE with KEY one of {', '.join(_FAULT_KEYS)}")
                kwargs[key] = (
                    True
                    if value == "always" and key not in ("hardware_error", "error_code")
                    else int(value, 0)
                )
            sim.inject(sid, **kwargs)
            return f"servo {sid}: " + " ".join(rest[1:])
    except KeyError as exc:
        raise ValueError(str(exc.args[0])) from None
    raise ValueError(f"{line.strip()!r}: expected 'inject ID KEY=VALUE ...' or 'clear [ID]'")


def _serve_commands(sim: DynamixelBusSim, stream, out) -> None:
    """Read fault commands from ``stream`` until EOF, answering each on ``out``."""
    for line in stream:
        try:
            done = fault_command(sim, line)
        except ValueError as exc:
            print(f"# error: {exc}", file=out, flush=True)
        else:
            if done != "nothing":
                print(f"# ok: {done}", file=out, flush=True)


def run(args) -> int:
    """Serve a simulated bus until SIGTERM / SIGINT; prints the pty path first, then
    takes fault commands on stdin (see the module docstring) until stdin ends."""
    try:
        ids = [int(x, 0) for x in args.ids.split(",") if x.strip()]
    except ValueError:
        print(f"--ids: expected comma-separated integers, got {args.ids!r}", file=sys.stderr)
        return 2
    model = args.model or ("ax12" if args.protocol == "1.0" else "xl430")
    if args.protocol is not None and float(args.protocol) != MODELS[model].protocol:
        print(
            f"--model {model} speaks Protocol {MODELS[model].protocol}, not {args.protocol}", file=sys.stderr
        )
        return 2
    try:
        payload = None
        if getattr(args, "payload", None):
            from gimbalsim.actuators import Payload

            try:
                mass, offset = (float(x) for x in args.payload.split(","))
            except ValueError:
                raise ValueError(f"--payload: expected KG,M (two numbers), got {args.payload!r}") from None
            payload = Payload(mass, offset)
        sim = DynamixelBusSim(
            ids,
            model=model,
            baud=args.baud,
            wire_time=getattr(args, "wire_time", False),
            servo_model=getattr(args, "servo_model", "realistic"),
            payload=payload,
            supply_voltage=getattr(args, "voltage", 12.0),
        )
    except ValueError as exc:
        print(f"dynamixel: {exc}", file=sys.stderr)
        return 2
    if args.return_delay is not None:
        for s in sim.servos.values():
            s.set("return_delay_time", args.return_delay)
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    with sim:
        print(sim.port, flush=True)
        print(
            f"# {len(ids)} x {MODELS[model].name} (Protocol {MODELS[model].protocol}) "
            f"ids {','.join(map(str, ids))} at {args.baud} bps, {sim.servo_model} servo model",
            file=sys.stderr,
            flush=True,
        )
        threading.Thread(
            target=_serve_commands, args=(sim, sys.stdin, sys.stderr), name="dxl-sim commands", daemon=True
        ).start()
        while not stop.wait(0.2):
            pass
    return 0
