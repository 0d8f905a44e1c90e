"""Dynamixel smart servos over the real ``dynamixel-sdk``, and a joint sink over them.

Two layers:

* :class:`DynamixelBus` wraps one serial port and one protocol. It pings and checks
  models, switches torque, sets the operating mode and motion profile, and per control
  cycle sends ONE ``GroupSyncWrite`` of goal positions and (Protocol 2.0) ONE
  ``GroupSyncRead`` of present positions (Protocol 1.0: per-servo reads, or
  ``GroupBulkRead`` where the servos support it). Every SDK result code and status
  error becomes a :class:`DynamixelError` naming the servo, the operation and the
  SDK's own text, and is counted per servo in :attr:`DynamixelBus.errors`.
* :class:`DynamixelJoints` is a :class:`~gimbalkit.io.joints.JointSink`: joint names,
  one servo ID per joint, zero offset, direction, limits enforced before anything is
  sent, rad <-> ticks, a configurable safe state, and tolerance of single bus errors
  (counted, the last good reading reused) so the control loop keeps running.

Supported models (hardware.md "Control tables"): XL430-W250 (1060) and XM430-W350 (1020)
on Protocol 2.0, AX-12A (12) on Protocol 1.0.

>>> from gimbalkit.io.dynamixel import from_uri
>>> with from_uri("dynamixel:/dev/ttyUSB0?ids=1,2&baud=1000000") as joints:  # doctest: +SKIP
...     joints.write([0.1, -0.2])          # pan, tilt in rad
...     print(joints.read(), joints.errors)
"""

from __future__ import annotations

import math
import termios
import threading
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence
from urllib.parse import parse_qsl

import numpy as np

from gimbalkit.io.joints import JointLimits, JointSink
from gimbalkit.errors import DeviceError

try:  # the SDK is a hard dependency; import it lazily-failing with a clear message
    import dynamixel_sdk as _sdk
except ImportError as _exc:  # pragma: no cover - exercised only without the SDK
    _sdk = None
    _SDK_IMPORT_ERROR = _exc

# SDK result codes (hardware.md "SDK behaviour").
COMM_SUCCESS = 0
COMM_PORT_BUSY = -1000
COMM_TX_FAIL = -1001
COMM_RX_FAIL = -1002
COMM_TX_ERROR = -2000
COMM_RX_TIMEOUT = -3001
COMM_RX_CORRUPT = -3002
COMM_NOT_AVAILABLE = -9000
RESULT_NAMES = {
    COMM_SUCCESS: "COMM_SUCCESS", COMM_PORT_BUSY: "COMM_PORT_BUSY",
    COMM_TX_FAIL: "COMM_TX_FAIL", COMM_RX_FAIL: "COMM_RX_FAIL",
    COMM_TX_ERROR: "COMM_TX_ERROR", COMM_RX_TIMEOUT: "COMM_RX_TIMEOUT",
    COMM_RX_CORRUPT: "COMM_RX_CORRUPT", COMM_NOT_AVAILABLE: "COMM_NOT_AVAILABLE",
}

#: What a vanished or broken port raises from inside the SDK (pyserial's SerialException
#: is an OSError; termios.error comes from tcflush on a port whose device is gone).
_PORT_ERRORS = (OSError, termios.error)

#: Baud rates the SDK's PortHandler.setBaudRate accepts (anything else returns False).
SDK_BAUDS = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600,
             1000000, 1152000, 2000000, 2500000, 3000000, 3500000, 4000000)

# Protocol 2.0: status error byte low 7 bits are a number, bit 7 the hardware alert.
ALERT_BIT = 0x80
X_HARDWARE_BITS = {0: "input voltage", 2: "overheating", 3: "motor encoder",
                   4: "electrical shock", 5: "overload"}
# Protocol 1.0: status error bits; these three report the servo's own hardware state.
AX_HARDWARE_BITS = {0: "input voltage", 2: "overheating", 5: "overload"}
AX_HARDWARE_MASK = 0x01 | 0x04 | 0x20
AX_STATUS_BITS = {1: "angle limit", 3: "range", 4: "checksum", 6: "instruction"}


# ---------------------------------------------------------------------- errors ---

class DynamixelError(DeviceError, RuntimeError):
    """A Dynamixel operation failed.

    Attributes
    ----------
    servo_id : int or None
        The servo concerned (None for port-level and broadcast failures).
    operation : str
        What was attempted, e.g. ``"read present_position"``.
    result : int
        SDK result code (0 when the packet exchange itself succeeded).
    error : int
        Status packet error byte (0 when none was received or it was clean).
    """

    def __init__(self, servo_id: int | None, operation: str, text: str, *,
                 result: int = COMM_SUCCESS, error: int = 0) -> None:
        self.servo_id = servo_id
        self.operation = operation
        self.result = result
        self.error = error
        self.text = text
        who = f"servo {servo_id}" if servo_id is not None else "bus"
        super().__init__(f"dynamixel {who}: {operation}: {text}")


class DynamixelCommError(DynamixelError):
    """The packet exchange failed (SDK result code other than COMM_SUCCESS)."""

    @property
    def is_timeout(self) -> bool:
        """True for COMM_RX_TIMEOUT: the servo did not answer (missing, wrong ID or baud)."""
        return self.result == COMM_RX_TIMEOUT


class DynamixelStatusError(DynamixelError):
    """The servo answered with an error in its status packet (range, access, ...)."""


class DynamixelHardwareError(DynamixelError):
    """The servo reports a hardware fault (alert bit; Hardware Error Status).

    Attributes
    ----------
    hardware_status : int
        Hardware Error Status bits (Protocol 2.0) or the 1.0 error bits.
    faults : tuple of str
        Names of the set bits, e.g. ``("overheating",)``.
    """

    def __init__(self, servo_id, operation, text, *, hardware_status: int, faults, **kw):
        self.hardware_status = hardware_status
        self.faults = tuple(faults)
        super().__init__(servo_id, operation, text, **kw)


class DynamixelModelError(DynamixelError):
    """Ping answered with a model number other than the expected (or any supported) one."""


# ---------------------------------------------------------------------- models ---

@dataclass(frozen=True)
class Register:
    """Address and size in bytes of one control-table item; ``signed`` per the manual."""

    address: int
    size: int
    signed: bool = False


@dataclass(frozen=True)
class ServoModel:
    """What the driver needs to know about one servo model.

    Attributes
    ----------
    key, name : str
        ``"xl430"`` and ``"XL430-W250"``.
    number : int
        Model Number read at address 0 / returned by PING (hardware.md).
    protocol : float
        1.0 or 2.0.
    ticks_per_rev : float
        Position units per revolution: 4096 on X; 1024 per 300 deg on AX (hardware.md).
    centre : int
        Raw position of the horn's centre: 2048 on X, 512 on AX.
    position_range : (int, int)
        Raw goal positions accepted in position (joint) mode: 0-4095 / 0-1023.
    speed_unit_rpm : float
        rpm per Profile Velocity (X) or Moving Speed (AX) unit: 0.229 / 0.111.
    registers : dict
        Item name -> :class:`Register`.
    """

    key: str
    name: str
    number: int
    protocol: float
    ticks_per_rev: float
    centre: int
    position_range: tuple[int, int]
    speed_unit_rpm: float
    registers: Mapping[str, Register]

    @property
    def rad_per_tick(self) -> float:
        """Radians per position unit."""
        return 2.0 * math.pi / self.ticks_per_rev

    def register(self, name: str) -> Register:
        """The register called ``name``; KeyError names the model."""
        try:
            return self.registers[name]
        except KeyError:
            raise KeyError(f"{self.name} has no control-table item {name!r}; "
                           f"known: {', '.join(sorted(self.registers))}") from None


# X series control table, Protocol 2.0 (hardware.md "Control tables").
_X_REGISTERS = {
    "model_number": Register(0, 2),
    "id": Register(7, 1),
    "baud_rate": Register(8, 1),
    "return_delay_time": Register(9, 1),
    "drive_mode": Register(10, 1),
    "operating_mode": Register(11, 1),
    "max_position_limit": Register(48, 4),
    "min_position_limit": Register(52, 4),
    "torque_enable": Register(64, 1),
    "led": Register(65, 1),
    "hardware_error_status": Register(70, 1),
    "profile_acceleration": Register(108, 4),
    "profile_velocity": Register(112, 4),
    "goal_position": Register(116, 4, signed=True),
    "moving": Register(122, 1),
    "present_velocity": Register(128, 4, signed=True),
    "present_position": Register(132, 4, signed=True),
}
# AX-12A control table, Protocol 1.0 (hardware.md "Control tables").
_AX_REGISTERS = {
    "model_number": Register(0, 2),
    "id": Register(3, 1),
    "baud_rate": Register(4, 1),
    "return_delay_time": Register(5, 1),
    "cw_angle_limit": Register(6, 2),
    "ccw_angle_limit": Register(8, 2),
    "torque_enable": Register(24, 1),
    "led": Register(25, 1),
    "goal_position": Register(30, 2),
    "moving_speed": Register(32, 2),
    "present_position": Register(36, 2),
    "present_speed": Register(38, 2),
    "moving": Register(46, 1),
}

#: Supported servo models by key.
MODELS: dict[str, ServoModel] = {
    "xl430": ServoModel("xl430", "XL430-W250", 1060, 2.0, 4096.0, 2048, (0, 4095), 0.229,
                        _X_REGISTERS),
    "xm430": ServoModel("xm430", "XM430-W350", 1020, 2.0, 4096.0, 2048, (0, 4095), 0.229,
                        _X_REGISTERS),
    "ax12": ServoModel("ax12", "AX-12A", 12, 1.0, 1024.0 * 360.0 / 300.0, 512, (0, 1023),
                       0.111, _AX_REGISTERS),
}
_BY_NUMBER = {m.number: m for m in MODELS.values()}

#: X-series Operating Mode values (hardware.md): velocity, position, extended position, PWM.
OPERATING_MODES = {"velocity": 1, "position": 3, "extended_position": 4, "pwm": 16}


def model_by_number(number: int) -> ServoModel | None:
    """The supported model with Model Number ``number``, or None."""
    return _BY_NUMBER.get(number)


def _describe(number: int) -> str:
    m = _BY_NUMBER.get(number)
    return f"{number} ({m.name})" if m else f"{number} (unsupported)"


def to_signed(value: int, size: int) -> int:
    """Two's-complement reading of an unsigned ``size``-byte value (the SDK returns
    every register unsigned; hardware.md "Values come back unsigned")."""
    bits = 8 * size
    value &= (1 << bits) - 1
    return value - (1 << bits) if value >= 1 << (bits - 1) else value


def to_unsigned(value: int, size: int) -> int:
    """The ``size``-byte two's-complement pattern of ``value``; ValueError if it does not fit."""
    bits = 8 * size
    if not -(1 << (bits - 1)) <= value < (1 << bits):
        raise ValueError(f"{value} does not fit in {size} byte(s)")
    return value & ((1 << bits) - 1)


def hardware_fault_names(bits: int, protocol: float) -> tuple[str, ...]:
    """Names of the set hardware-error bits (Hardware Error Status on 2.0, status error
    bits on 1.0)."""
    table = X_HARDWARE_BITS if protocol == 2.0 else AX_HARDWARE_BITS
    return tuple(name for bit, name in sorted(table.items()) if bits & (1 << bit))


def profile_units(model: ServoModel, velocity_rad_s: float | None,
                  acceleration_rad_s2: float | None = None) -> tuple[int | None, int | None]:
    """Profile Velocity / Acceleration register values for SI limits.

    Parameters
    ----------
    model : ServoModel
    velocity_rad_s : float or None
        Maximum joint speed, rad/s (None or 0: unlimited, register 0).
    acceleration_rad_s2 : float or None
        Maximum joint acceleration, rad/s^2 (X series only; None or 0: unlimited).

    Returns
    -------
    (int or None, int or None)
        Register values: X Profile Velocity in 0.229 rpm and Profile Acceleration in
        214.577 rev/min^2 (hardware.md); AX Moving Speed in 0.111 rpm (acceleration
        None: the AX-12A has no acceleration profile). Nonzero requests round up to at
        least 1 unit so that "slow" never becomes "unlimited".
    """
    vel = None
    if velocity_rad_s is not None:
        if not (np.isfinite(velocity_rad_s) and velocity_rad_s >= 0):
            raise ValueError(f"profile velocity must be finite and >= 0 rad/s, got {velocity_rad_s}")
        rpm = velocity_rad_s * 60.0 / (2.0 * math.pi)
        vel = 0 if velocity_rad_s == 0 else max(1, round(rpm / model.speed_unit_rpm))
        vel = min(vel, 32767 if model.protocol == 2.0 else 1023)
    acc = None
    if acceleration_rad_s2 is not None and model.protocol == 2.0:
        if not (np.isfinite(acceleration_rad_s2) and acceleration_rad_s2 >= 0):
            raise ValueError("profile acceleration must be finite and >= 0 rad/s^2, "
                             f"got {acceleration_rad_s2}")
        rev_min2 = acceleration_rad_s2 / (2.0 * math.pi) * 3600.0
        acc = 0 if acceleration_rad_s2 == 0 else min(32767, max(1, round(rev_min2 / 214.577)))
    return vel, acc


# ------------------------------------------------------------------ error counts ---

@dataclass
class ServoErrors:
    """Error counters of one servo; never reset while the bus is open.

    Attributes
    ----------
    timeouts : int
        COMM_RX_TIMEOUT: no status packet (missing servo, wrong ID or baud).
    corrupt : int
        COMM_RX_CORRUPT: bad checksum or truncated status packet.
    comm : int
        Other SDK result codes (PORT_BUSY, TX_FAIL, RX_FAIL, TX_ERROR, NOT_AVAILABLE).
    status : int
        Status packets carrying an error (instruction, CRC, range, length, limit, access).
    hardware : int
        Status packets with the hardware alert (2.0) or hardware error bits (1.0).
    hardware_status : int
        Last Hardware Error Status read (2.0) or 1.0 hardware bits seen.
    consecutive : int
        Failed exchanges since the last good one.
    last : str
        Message of the last error.
    """

    timeouts: int = 0
    corrupt: int = 0
    comm: int = 0
    status: int = 0
    hardware: int = 0
    hardware_status: int = 0
    consecutive: int = 0
    last: str = ""

    @property
    def total(self) -> int:
        """All counted errors."""
        return self.timeouts + self.corrupt + self.comm + self.status + self.hardware


class _ErrorKeepingRead:
    """Mixin for the SDK's GroupSyncRead / GroupBulkRead receive side.

    The stock ``rxPacket`` throws away each status packet's error byte (so a hardware
    alert would go unseen) and stops at the first servo that fails, leaving every later
    servo unavailable. This one reads each servo's status with the same SDK call
    (``PacketHandler.readRx``), keeps the per-servo result code and error byte, and
    carries on, so one bad servo costs only its own reading.
    """

    # Subclasses provide _length_of(dxl_id) and _store(dxl_id, data) for their layout.

    def rxPacket(self):
        self.results: dict[int, tuple[int, int]] = {}
        self.last_result = False
        if not self.data_dict:
            return COMM_NOT_AVAILABLE
        first_failure = COMM_SUCCESS
        for dxl_id in self.data_dict:
            length = self._length_of(dxl_id)
            data, result, error = self.ph.readRx(self.port, dxl_id, length)
            if result == COMM_SUCCESS and len(data) < length and not error:
                result = COMM_RX_CORRUPT  # a status shorter than the data requested
            self.results[dxl_id] = (result, error)
            if result == COMM_SUCCESS:
                self._store(dxl_id, data)
            elif first_failure == COMM_SUCCESS:
                first_failure = result
        self.last_result = any(r == COMM_SUCCESS for r, _ in self.results.values())
        return first_failure

    def isAvailable(self, dxl_id, address, data_length):
        ok = getattr(self, "results", {}).get(dxl_id, (COMM_RX_FAIL, 0))[0] == COMM_SUCCESS
        return ok and super().isAvailable(dxl_id, address, data_length)


def _sync_read_class():
    class ErrorKeepingSyncRead(_ErrorKeepingRead, _sdk.GroupSyncRead):
        def _length_of(self, dxl_id):
            return self.data_length

        def _store(self, dxl_id, data):
            self.data_dict[dxl_id] = data

    return ErrorKeepingSyncRead


def _bulk_read_class():
    class ErrorKeepingBulkRead(_ErrorKeepingRead, _sdk.GroupBulkRead):
        def _length_of(self, dxl_id):
            return self.data_dict[dxl_id][2]  # [data, start address, length]

        def _store(self, dxl_id, data):
            self.data_dict[dxl_id][0] = data

    return ErrorKeepingBulkRead


def _port_handler_class():
    class LatencyPortHandler(_sdk.PortHandler):
        """PortHandler whose status timeout allows ``latency_ms`` of adapter latency
        instead of the SDK's module-wide LATENCY_TIMER (same formula otherwise)."""

        def __init__(self, port_name, latency_ms):
            super().__init__(port_name)
            self.latency_ms = float(latency_ms)

        def setPacketTimeout(self, packet_length):
            self.packet_start_time = self.getCurrentTime()
            self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0

    return LatencyPortHandler


# ------------------------------------------------------------------------- bus ---

class DynamixelBus:
    """One serial port with Dynamixel servos of one protocol, over the real SDK.

    Parameters
    ----------
    port : str
        Serial device, e.g. ``/dev/ttyUSB0`` (or a pty path from the simulator).
    baud : int
        Bits per second; one of :data:`SDK_BAUDS` (the SDK accepts no other).
    protocol : float
        2.0 (X series) or 1.0 (AX series).
    read_method : str
        How :meth:`read_positions` fetches positions: ``"sync"`` (one GroupSyncRead;
        2.0 only, the default there), ``"bulk"`` (one GroupBulkRead; the AX-12A does not
        support BULK_READ, ROBOTIS e-manual) or ``"each"`` (one READ per servo; the
        default on 1.0).
    latency_ms : float or None
        USB adapter latency the status timeout allows for. The SDK waits
        ``2 x LATENCY_TIMER + 2`` ms plus the bytes' time (LATENCY_TIMER = 16, so a
        missing servo costs ~34 ms, hardware.md); with the FTDI latency timer set to 1,
        ``latency_ms=1`` finds a missing servo in ~4 ms. None keeps the SDK's value.
    port_handler : dynamixel_sdk.PortHandler, optional
        An already built (e.g. subclassed) port handler; its port name wins.

    Attributes
    ----------
    errors : dict
        ``{servo id: ServoErrors}``, filled as servos are used.
    models : dict
        ``{servo id: ServoModel}`` of every servo pinged so far.

    Notes
    -----
    Not thread-safe across processes; within one process every exchange holds a lock
    (the SDK marks the port busy between a packet and its reply, hardware.md).
    """

    def __init__(self, port: str, *, baud: int = 1_000_000, protocol: float = 2.0,
                 read_method: str | None = None, latency_ms: float | None = None,
                 port_handler=None) -> None:
        if _sdk is None:  # pragma: no cover
            raise ImportError("gimbalkit's Dynamixel support needs the dynamixel-sdk "
                              "package (pip install dynamixel-sdk)") from _SDK_IMPORT_ERROR
        protocol = float(protocol)
        if protocol not in (1.0, 2.0):
            raise ValueError(f"Dynamixel protocol must be 1.0 or 2.0, got {protocol}")
        if int(baud) not in SDK_BAUDS:
            raise ValueError(f"baud {baud} is not one the dynamixel-sdk accepts: "
                             f"{', '.join(map(str, SDK_BAUDS))}")
        read_method = read_method or ("sync" if protocol == 2.0 else "each")
        if read_method not in ("sync", "bulk", "each"):
            raise ValueError(f"read_method must be 'sync', 'bulk' or 'each', got {read_method!r}")
        if read_method == "sync" and protocol == 1.0:
            raise ValueError("read_method 'sync' needs Protocol 2.0 (GroupSyncRead is 2.0 only)")
        self.port_name = port
        self.baud = int(baud)
        self.protocol = protocol
        self.read_method = read_method
        if latency_ms is not None and not (math.isfinite(latency_ms) and latency_ms >= 0):
            raise ValueError(f"latency_ms must be finite and >= 0, got {latency_ms}")
        self.latency_ms = latency_ms
        if port_handler is None:
            port_handler = (_sdk.PortHandler(port) if latency_ms is None
                            else _port_handler_class()(port, latency_ms))
        self._port = port_handler
        self._ph = _sdk.PacketHandler(protocol)
        self._lock = threading.RLock()
        self._is_open = False
        self.errors: dict[int, ServoErrors] = {}
        self.models: dict[int, ServoModel] = {}
        self._sync_write: dict[tuple[int, int], object] = {}
        self._group_read = None
        self._group_key = None

    # -- lifecycle ------------------------------------------------------------------

    def open(self) -> "DynamixelBus":
        """Open the port at :attr:`baud`; returns ``self``."""
        with self._lock:
            if self._is_open:
                return self
            try:
                ok = self._port.openPort() and self._port.setBaudRate(self.baud)
            except Exception as exc:  # serial.SerialException, OSError
                raise DynamixelError(None, f"open {self.port_name}", str(exc)) from exc
            if not ok:
                raise DynamixelError(None, f"open {self.port_name}",
                                     f"the SDK refused baud {self.baud}")
            self._is_open = True
        return self

    def close(self) -> None:
        """Close the port. Safe to call twice."""
        with self._lock:
            if self._is_open:
                self._is_open = False
                try:
                    self._port.closePort()
                except Exception:  # the port vanished (USB unplug): nothing left to release
                    pass

    @property
    def is_open(self) -> bool:
        """True between :meth:`open` and :meth:`close`."""
        return self._is_open

    def __enter__(self) -> "DynamixelBus":
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    # -- error accounting ------------------------------------------------------------

    @contextmanager
    def _exchange(self, servo_ids: list[int], operation: str):
        """Hold the bus for one exchange; turn port I/O failures into DynamixelCommError.

        The SDK marks the port busy between a packet and its status (hardware.md): an
        exchange cut short (port vanished, Ctrl-C) would leave every later call failing
        with PORT_BUSY, so the mark is cleared on the way out of a failed exchange.
        """
        with self._lock:
            try:
                yield
            except _PORT_ERRORS as exc:
                self._port.is_using = False
                first = None
                for sid in servo_ids:
                    err = DynamixelCommError(sid, operation, f"port I/O error on "
                                             f"{self.port_name}: {exc}", result=COMM_TX_FAIL)
                    c = self._counts(sid)
                    c.comm += 1
                    c.consecutive += 1
                    c.last = str(err)
                    first = first or err
                raise (first or DynamixelCommError(None, operation, str(exc),
                                                   result=COMM_TX_FAIL)) from exc
            except BaseException:
                self._port.is_using = False
                raise

    def _counts(self, servo_id: int) -> ServoErrors:
        c = self.errors.get(servo_id)
        if c is None:
            c = self.errors[servo_id] = ServoErrors()
        return c

    def _ok(self, servo_id: int) -> None:
        self._counts(servo_id).consecutive = 0

    def _comm_error(self, servo_id: int | None, operation: str, result: int) -> DynamixelCommError:
        text = f"{self._ph.getTxRxResult(result)} ({RESULT_NAMES.get(result, result)})"
        exc = DynamixelCommError(servo_id, operation, text, result=result)
        for sid in ([servo_id] if servo_id is not None else list(self.models)):
            c = self._counts(sid)
            if result == COMM_RX_TIMEOUT:
                c.timeouts += 1
            elif result == COMM_RX_CORRUPT:
                c.corrupt += 1
            else:
                c.comm += 1
            c.consecutive += 1
            c.last = str(exc)
        return exc

    def _status_problem(self, servo_id: int, operation: str, error: int,
                        address: int | None = None) -> DynamixelError | None:
        """Turn a status error byte into an exception (counted), or None when clean.

        A hardware alert (2.0 bit 0x80) triggers a read of Hardware Error Status
        (address 70, hardware.md) so that the exception names the fault.
        """
        if not error:
            return None
        c = self._counts(servo_id)
        if self.protocol == 2.0:
            number = error & ~ALERT_BIT
            if number:
                text = self._ph.getRxPacketError(number)
                if number == 7 and address is not None and address < 64:
                    text += " (EEPROM items, address < 64, are writable only with torque off)"
                exc = DynamixelStatusError(servo_id, operation, f"{text} (error {number})",
                                           error=error)
                c.status += 1
                c.consecutive += 1
                c.last = str(exc)
                return exc
            bits = self._hardware_status_unlocked(servo_id)
            c.hardware += 1
            c.hardware_status = bits
            faults = hardware_fault_names(bits, 2.0)
            text = (f"hardware alert, Hardware Error Status 0x{bits:02X} "
                    f"({', '.join(faults) or 'no bits set'}); reboot the servo to clear it")
        else:
            hw = error & AX_HARDWARE_MASK
            other = error & ~AX_HARDWARE_MASK
            if other:
                names = [n for b, n in sorted(AX_STATUS_BITS.items()) if other & (1 << b)]
                exc = DynamixelStatusError(servo_id, operation,
                                           f"status error 0x{error:02X} ({', '.join(names)})",
                                           error=error)
                c.status += 1
                c.consecutive += 1
                c.last = str(exc)
                return exc
            bits = hw
            c.hardware += 1
            c.hardware_status = bits
            faults = hardware_fault_names(bits, 1.0)
            text = f"hardware error 0x{bits:02X} ({', '.join(faults)})"
        exc = DynamixelHardwareError(servo_id, operation, text, hardware_status=bits,
                                     faults=faults, error=error)
        c.last = str(exc)
        return exc

    # -- single-servo access ----------------------------------------------------------

    def _model_of(self, servo_id: int) -> ServoModel:
        m = self.models.get(servo_id)
        if m is None:
            m = next(m for m in MODELS.values() if m.protocol == self.protocol)
        return m

    def _require_open(self, operation: str) -> None:
        if not self._is_open:
            raise DynamixelError(None, operation, f"port {self.port_name} is not open")

    def ping(self, servo_id: int) -> int:
        """PING ``servo_id``; returns its Model Number.

        Raises
        ------
        DynamixelCommError
            No (valid) reply; ``is_timeout`` when the servo is silent.
        """
        self._require_open("ping")
        with self._exchange([servo_id], "ping"):
            number, result, error = self._ph.ping(self._port, servo_id)
            if result != COMM_SUCCESS:
                raise self._comm_error(servo_id, "ping", result)
            exc = self._status_problem(servo_id, "ping", error & ~ALERT_BIT
                                       if self.protocol == 2.0 else error & ~AX_HARDWARE_MASK)
            if exc is not None:
                raise exc
            self._ok(servo_id)
            return number

    def check_model(self, servo_id: int, expected: str | int | None = None) -> ServoModel:
        """Ping ``servo_id`` and check its model.

        Parameters
        ----------
        servo_id : int
        expected : str, int or None
            Model key (``"xl430"``), model number, or None for any supported model of
            this bus's protocol.

        Returns
        -------
        ServoModel
            Also remembered in :attr:`models`.

        Raises
        ------
        DynamixelModelError
            Naming the servo, the model found and the model expected.
        """
        number = self.ping(servo_id)
        if expected is not None:
            want = MODELS[expected] if isinstance(expected, str) else _BY_NUMBER.get(expected)
            want_number = want.number if want else int(expected)
            if number != want_number:
                raise DynamixelModelError(
                    servo_id, "model check",
                    f"found model {_describe(number)}, expected {_describe(want_number)}")
        model = _BY_NUMBER.get(number)
        supported = [f"{m.name} ({m.number})" for m in MODELS.values()
                     if m.protocol == self.protocol]
        if model is None or model.protocol != self.protocol:
            raise DynamixelModelError(
                servo_id, "model check",
                f"found model {_describe(number)}, expected one of {', '.join(supported)} "
                f"on Protocol {self.protocol}")
        self.models[servo_id] = model
        return model

    def read(self, servo_id: int, item: str) -> int:
        """Read control-table ``item`` (e.g. ``"present_position"``), sign-converted.

        Raises a :class:`DynamixelError` subclass naming the servo and item; a hardware
        alert on an otherwise good read raises :class:`DynamixelHardwareError`.
        """
        self._require_open(f"read {item}")
        reg = self._model_of(servo_id).register(item)
        op = f"read {item}"
        with self._exchange([servo_id], op):
            raw, result, error = self._read_raw(servo_id, reg)
            if result != COMM_SUCCESS:
                raise self._comm_error(servo_id, op, result)
            exc = self._status_problem(servo_id, op, error, reg.address)
            if exc is not None:
                raise exc
            self._ok(servo_id)
        return to_signed(raw, reg.size) if reg.signed else raw

    def _read_raw(self, servo_id: int, reg: Register):
        # readTxRx, not readNByteTxRx: those index the data list and raise IndexError
        # when a servo answers with an error status that carries no data.
        # An error status carries no data; the SDK then returns the status CRC as data.
        data, result, error = self._ph.readTxRx(self._port, servo_id, reg.address, reg.size)
        if result == COMM_SUCCESS and (self._data_invalid(error) or len(data) < reg.size):
            if not error:
                result = COMM_RX_CORRUPT
            return 0, result, error
        return (int.from_bytes(bytes(data[:reg.size]), "little") if result == COMM_SUCCESS
                else 0), result, error

    def write(self, servo_id: int, item: str, value: int) -> None:
        """Write ``value`` (signed allowed where the item is signed) to ``item``, waiting
        for the status; raises a :class:`DynamixelError` subclass on any error."""
        self._require_open(f"write {item}")
        reg = self._model_of(servo_id).register(item)
        op = f"write {item} = {value}"
        raw = to_unsigned(int(value), reg.size)
        fn = {1: self._ph.write1ByteTxRx, 2: self._ph.write2ByteTxRx,
              4: self._ph.write4ByteTxRx}[reg.size]
        with self._exchange([servo_id], op):
            result, error = fn(self._port, servo_id, reg.address, raw)
            if result != COMM_SUCCESS:
                raise self._comm_error(servo_id, op, result)
            exc = self._status_problem(servo_id, op, error, reg.address)
            if exc is not None:
                raise exc
            self._ok(servo_id)

    def _data_invalid(self, error: int) -> bool:
        """True when a status error means the packet holds no data (any 2.0 error
        number; any 1.0 bit other than the voltage / overheat / overload state bits)."""
        if self.protocol == 2.0:
            return bool(error & ~ALERT_BIT)
        return bool(error & ~AX_HARDWARE_MASK)

    def _hardware_status_unlocked(self, servo_id: int) -> int:
        if self.protocol != 2.0:
            return 0
        value, result, _ = self._ph.read1ByteTxRx(self._port, servo_id,
                                                  _X_REGISTERS["hardware_error_status"].address)
        return value if result == COMM_SUCCESS else 0

    def hardware_error_status(self, servo_id: int) -> int:
        """Hardware Error Status (address 70, 2.0 only; bit0 voltage, 2 overheat,
        3 encoder, 4 shock, 5 overload per hardware.md); 0 on Protocol 1.0."""
        self._require_open("read hardware_error_status")
        with self._exchange([servo_id], "read hardware_error_status"):
            return self._hardware_status_unlocked(servo_id)

    def set_torque(self, servo_ids: Iterable[int], on: bool) -> None:
        """Torque Enable on (True) or off for each servo, in order."""
        for sid in servo_ids:
            self.write(sid, "torque_enable", 1 if on else 0)

    def set_operating_mode(self, servo_id: int, mode: int | str) -> None:
        """Operating Mode (X series): 1 velocity, 3 position, 4 extended position, 16 PWM.

        It is an EEPROM item: the servo refuses it while torque is on (error 7 access).
        """
        if self.protocol != 2.0:
            raise DynamixelError(servo_id, "set operating mode",
                                 "Protocol 1.0 servos have no Operating Mode item "
                                 "(AX joint/wheel mode is set by the angle limits)")
        value = OPERATING_MODES[mode] if isinstance(mode, str) else int(mode)
        if value not in OPERATING_MODES.values():
            raise ValueError(f"servo {servo_id}: operating mode {mode!r} is not one of "
                             f"{OPERATING_MODES}")
        self.write(servo_id, "operating_mode", value)

    def set_profile(self, servo_id: int, velocity: int | None = None,
                    acceleration: int | None = None) -> None:
        """Motion profile in register units (see :func:`profile_units` for SI).

        X series: Profile Velocity (0.229 rpm, 0 unlimited) and Profile Acceleration
        (214.577 rev/min^2, 0 unlimited). AX-12A: Moving Speed (0.111 rpm, 0 maximum);
        it has no acceleration setting.
        """
        if self.protocol == 2.0:
            if acceleration is not None:
                self.write(servo_id, "profile_acceleration", acceleration)
            if velocity is not None:
                self.write(servo_id, "profile_velocity", velocity)
        else:
            if acceleration not in (None, 0):
                raise DynamixelError(servo_id, "set profile",
                                     "the AX-12A has no acceleration profile")
            if velocity is not None:
                self.write(servo_id, "moving_speed", velocity)

    def reboot(self, servo_id: int) -> None:
        """REBOOT (2.0): clears a latched hardware error; torque comes back off."""
        if self.protocol != 2.0:
            raise DynamixelError(servo_id, "reboot", "REBOOT is a Protocol 2.0 instruction")
        self._require_open("reboot")
        with self._exchange([servo_id], "reboot"):
            result, error = self._ph.reboot(self._port, servo_id)
            if result != COMM_SUCCESS:
                raise self._comm_error(servo_id, "reboot", result)
            exc = self._status_problem(servo_id, "reboot", error & ~ALERT_BIT)
            if exc is not None:
                raise exc
            self._ok(servo_id)

    # -- one cycle: one sync write, one sync read ----------------------------------------

    def write_positions(self, goals: Mapping[int, int]) -> None:
        """Send every goal position (raw units, signed) in ONE GroupSyncWrite.

        SYNC_WRITE is a broadcast: no servo answers, so only transmit failures can be
        reported (counted against every servo in ``goals``, then raised).
        """
        self._require_open("sync write goal_position")
        if not goals:
            return
        reg = self._model_of(next(iter(goals))).register("goal_position")
        op = "sync write goal_position"
        with self._exchange(list(goals), op):
            key = (reg.address, reg.size)
            group = self._sync_write.get(key)
            if group is None:
                group = self._sync_write[key] = _sdk.GroupSyncWrite(
                    self._port, self._ph, reg.address, reg.size)
            group.clearParam()
            for sid, ticks in goals.items():
                raw = to_unsigned(int(ticks), reg.size)
                group.addParam(sid, list(raw.to_bytes(reg.size, "little")))
            result = group.txPacket()
            if result != COMM_SUCCESS:
                first = None
                for sid in goals:
                    exc = self._comm_error(sid, op, result)
                    first = first or exc
                raise first

    def read_positions(self, servo_ids: Sequence[int]) -> tuple[dict[int, int], dict[int, DynamixelError]]:
        """Present positions of ``servo_ids`` in one exchange (see ``read_method``).

        Returns
        -------
        positions : dict
            ``{id: raw position}`` (sign-converted) for every servo that answered.
        failures : dict
            ``{id: DynamixelError}`` for the others (already counted in :attr:`errors`).
            A servo whose status carried the hardware alert is in both: its position is
            valid, and its failure is a :class:`DynamixelHardwareError` naming the bits.

        Raises
        ------
        DynamixelCommError
            When the port itself fails (device gone): that is no single-servo error.

        Notes
        -----
        The SDK's GroupSyncRead returns 0 for every ID when one fails (hardware.md);
        here each servo's result code is kept and ``isAvailable()`` is checked per ID.
        A silent servo costs one packet timeout; on a real bus the servos listed after
        it may then be missed too (their replies are consumed while waiting).
        """
        self._require_open("read present_position")
        ids = list(servo_ids)
        if not ids:
            return {}, {}
        reg = self._model_of(ids[0]).register("present_position")
        op = "read present_position"
        positions: dict[int, int] = {}
        failures: dict[int, DynamixelError] = {}
        with self._exchange(ids, op):
            if self.read_method == "each":
                for sid in ids:
                    raw, result, error = self._read_raw(sid, reg)
                    self._collect(sid, op, result, error, raw, reg, positions, failures)
                return positions, failures
            group = self._group_for(ids, reg)
            result = group.txPacket()
            if result != COMM_SUCCESS:
                # Nothing went out: every servo failed the same way.
                for sid in ids:
                    failures[sid] = self._comm_error(sid, op + f" ({self.read_method})", result)
                return positions, failures
            group.rxPacket()
            for sid in ids:
                res, error = group.results.get(sid, (COMM_RX_FAIL, 0))
                raw = 0
                if res == COMM_SUCCESS:
                    if not group.isAvailable(sid, reg.address, reg.size):
                        res = COMM_RX_CORRUPT
                    else:
                        raw = group.getData(sid, reg.address, reg.size)
                self._collect(sid, op, res, error, raw, reg, positions, failures)
        return positions, failures

    def _collect(self, sid, op, result, error, raw, reg, positions, failures) -> None:
        if result != COMM_SUCCESS:
            failures[sid] = self._comm_error(sid, op, result)
            return
        exc = self._status_problem(sid, op, error, reg.address)
        if exc is None or isinstance(exc, DynamixelHardwareError):
            positions[sid] = to_signed(raw, reg.size) if reg.signed else raw
            if exc is None:
                self._ok(sid)
        if exc is not None:
            failures[sid] = exc

    def _group_for(self, ids: list[int], reg: Register):
        key = (self.read_method, tuple(ids), reg.address, reg.size)
        if self._group_key != key:
            if self.read_method == "sync":
                group = _sync_read_class()(self._port, self._ph, reg.address, reg.size)
                for sid in ids:
                    group.addParam(sid)
            else:
                group = _bulk_read_class()(self._port, self._ph)
                for sid in ids:
                    group.addParam(sid, reg.address, reg.size)
            self._group_read, self._group_key = group, key
        return self._group_read


# ---------------------------------------------------------------------- joints ---

@dataclass(frozen=True)
class JointSpec:
    """One joint on one servo.

    Attributes
    ----------
    name : str
        Joint name, e.g. ``"pan"``.
    servo_id : int
    direction : int
        +1 when the joint angle grows with the raw position, -1 when it shrinks.
    zero_offset_ticks : float
        Raw units from the model's centre (2048 / 512) to the joint's zero.
    limits : JointLimits or None
        Joint limits, rad; None: the servo's whole position range.
    """

    name: str
    servo_id: int
    direction: int = 1
    zero_offset_ticks: float = 0.0
    limits: JointLimits | None = None

    def __post_init__(self):
        if self.direction not in (1, -1):
            raise ValueError(f"joint {self.name!r}: direction must be +1 or -1, got {self.direction}")
        if not 0 <= self.servo_id <= 252:
            raise ValueError(f"joint {self.name!r}: servo id {self.servo_id} is outside 0..252")
        if not math.isfinite(self.zero_offset_ticks):
            raise ValueError(f"joint {self.name!r}: zero offset must be finite")

    @classmethod
    def with_offset_rad(cls, name: str, servo_id: int, model: ServoModel, *, direction: int = 1,
                        zero_offset_rad: float = 0.0, limits: JointLimits | None = None):
        """A spec whose zero offset is given in rad of horn rotation from the centre."""
        return cls(name, servo_id, direction, zero_offset_rad / model.rad_per_tick, limits)

    def ticks_exact(self, rad: float, model: ServoModel) -> float:
        """Raw position (unrounded) of joint angle ``rad``."""
        return model.centre + self.zero_offset_ticks + self.direction * rad / model.rad_per_tick

    def to_rad(self, ticks: float, model: ServoModel) -> float:
        """Joint angle, rad, of raw position ``ticks``."""
        return self.direction * (ticks - model.centre - self.zero_offset_ticks) * model.rad_per_tick

    def tick_window(self, model: ServoModel) -> tuple[int, int]:
        """Integer raw positions whose joint angles lie inside the limits (and the
        servo's range): every command is clamped into this window after rounding, so
        quantisation can never carry a joint past its limit."""
        lo_t, hi_t = model.position_range
        if self.limits is None:
            return lo_t, hi_t
        a = self.ticks_exact(self.limits.lower, model)
        b = self.ticks_exact(self.limits.upper, model)
        lo, hi = min(a, b), max(a, b)
        eps = 1e-9
        win = (math.ceil(lo - eps), math.floor(hi + eps))
        if win[0] < lo_t or win[1] > hi_t:
            raise ValueError(
                f"joint {self.name!r}: limits [{self.limits.lower:.4f}, {self.limits.upper:.4f}] "
                f"rad map to raw {lo:.1f}..{hi:.1f}, outside {model.name}'s position range "
                f"{lo_t}..{hi_t}")
        if win[0] > win[1]:
            raise ValueError(f"joint {self.name!r}: limits are narrower than one position unit")
        return win

    def to_ticks(self, rad: float, model: ServoModel) -> int:
        """Raw goal position for joint angle ``rad``: rounded, then clamped to
        :meth:`tick_window`."""
        lo, hi = self.tick_window(model)
        return max(lo, min(hi, round(self.ticks_exact(rad, model))))

    def default_limits(self, model: ServoModel) -> JointLimits:
        """The joint limits that span the servo's whole position range."""
        a = self.to_rad(model.position_range[0], model)
        b = self.to_rad(model.position_range[1], model)
        return JointLimits(min(a, b), max(a, b))


class DynamixelJoints(JointSink):
    """Joints on Dynamixel servos: a :class:`JointSink` over a :class:`DynamixelBus`.

    Parameters
    ----------
    bus : DynamixelBus
        Unopened or open; :meth:`open` opens it if needed.
    joints : sequence of JointSpec
        In command order.
    model : str or None
        Expected model key for every servo (checked at open); None accepts any
        supported model of the bus's protocol (the X models share 4096 ticks/rev).
    safe : {"torque_off", "hold"}
        Safe state: release the horns, or keep torque on and hold the present position.
    profile_velocity : float or None
        Joint speed limit set in the servos, rad/s (None leaves the servo's setting).
    profile_acceleration : float or None
        Joint acceleration limit, rad/s^2 (X series only).
    write_servo_limits : bool
        Also store the joint limits in the servos' own position limits (X: Min/Max
        Position Limit; AX: CW/CCW Angle Limit), so the servo refuses a bad goal even
        if some other program sends it.
    max_consecutive_errors : int
        Failed reads of one servo in a row that :meth:`read` absorbs (reusing the last
        good position) before it raises.
    own_bus : bool
        Close the bus in :meth:`close`.

    Attributes
    ----------
    errors : dict
        ``{joint name: ServoErrors}``, live counters of each joint's servo.
    """

    def __init__(self, bus: DynamixelBus, joints: Sequence[JointSpec], *, model: str | None = None,
                 safe: str = "torque_off", profile_velocity: float | None = None,
                 profile_acceleration: float | None = None, write_servo_limits: bool = True,
                 max_consecutive_errors: int = 5, own_bus: bool = True) -> None:
        joints = list(joints)
        if not joints:
            raise ValueError("DynamixelJoints needs at least one joint")
        names = [j.name for j in joints]
        ids = [j.servo_id for j in joints]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate joint names in {names}")
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate servo ids in {ids}")
        if safe not in ("torque_off", "hold"):
            raise ValueError(f"safe state must be 'torque_off' or 'hold', got {safe!r}")
        if model is not None:
            if model not in MODELS:
                raise ValueError(f"unknown Dynamixel model {model!r}; known: {sorted(MODELS)}")
            if MODELS[model].protocol != bus.protocol:
                raise ValueError(f"model {model} speaks Protocol {MODELS[model].protocol}, "
                                 f"the bus Protocol {bus.protocol}")
        self.bus = bus
        self.joints = tuple(joints)
        self.expected_model = model
        # Conversions need the model before open(); X models share them.
        self.model = MODELS[model] if model else next(
            m for m in MODELS.values() if m.protocol == bus.protocol)
        self.names = tuple(names)
        self.limits = tuple(j.limits or j.default_limits(self.model) for j in joints)
        self.joints = tuple(JointSpec(j.name, j.servo_id, j.direction, j.zero_offset_ticks, lim)
                            for j, lim in zip(joints, self.limits))
        self._windows = tuple(j.tick_window(self.model) for j in self.joints)  # validates
        self.safe = safe
        self.profile_velocity = profile_velocity
        self.profile_acceleration = profile_acceleration
        self.write_servo_limits = write_servo_limits
        self.max_consecutive_errors = int(max_consecutive_errors)
        self.own_bus = own_bus
        self._last = np.full(len(joints), np.nan)
        self._opened = False

    @property
    def ids(self) -> tuple[int, ...]:
        """Servo IDs in joint order."""
        return tuple(j.servo_id for j in self.joints)

    @property
    def errors(self) -> dict[str, ServoErrors]:
        """``{joint name: ServoErrors}`` (live objects from the bus)."""
        return {j.name: self.bus._counts(j.servo_id) for j in self.joints}

    # -- JointSink --------------------------------------------------------------------

    def open(self) -> "DynamixelJoints":
        """Open the bus, check every servo's model, configure and enable torque.

        Order matters: torque off first (Operating Mode and the position limits are
        EEPROM, writable only with torque off, hardware.md), then mode, limits and
        profile, then the first read, then torque on (the servo holds where it is).
        On any failure the bus is closed again (when owned) and the error raised.
        """
        self.bus.open()
        try:
            self._configure()
        except BaseException:
            if self.own_bus:
                self.bus.close()
            raise
        self._opened = True
        return self

    def _configure(self) -> None:
        for j in self.joints:
            self.bus.check_model(j.servo_id, self.expected_model)
        self.bus.set_torque(self.ids, False)
        for j, (lo, hi) in zip(self.joints, self._windows):
            if self.bus.protocol == 2.0:
                self.bus.set_operating_mode(j.servo_id, "position")
                if self.write_servo_limits:
                    self.bus.write(j.servo_id, "max_position_limit", hi)
                    self.bus.write(j.servo_id, "min_position_limit", lo)
            elif self.write_servo_limits:
                self.bus.write(j.servo_id, "cw_angle_limit", lo)
                self.bus.write(j.servo_id, "ccw_angle_limit", hi)
            vel, acc = profile_units(self.model, self.profile_velocity, self.profile_acceleration)
            if vel is not None or acc is not None:
                self.bus.set_profile(j.servo_id, vel, acc)
        positions, failures = self.bus.read_positions(self.ids)
        if failures:
            raise next(iter(failures.values()))
        self._last = np.array([j.to_rad(positions[j.servo_id], self.model) for j in self.joints])
        self.bus.set_torque(self.ids, True)

    def write(self, positions_rad) -> None:
        """Command every joint, rad: limits checked first (JointLimitError, nothing sent),
        then one sync write of goal positions."""
        pos = self.check_limits(positions_rad)
        goals = {}
        for j, (lo, hi), p in zip(self.joints, self._windows, pos):
            # Round, then clamp into the window: quantisation never passes a limit.
            goals[j.servo_id] = max(lo, min(hi, round(j.ticks_exact(float(p), self.model))))
        self.bus.write_positions(goals)

    def read(self) -> np.ndarray:
        """Present joint positions, rad, shape (n_joints,).

        A servo that fails to answer is counted in :attr:`errors` and its last good
        position is returned, up to ``max_consecutive_errors`` in a row; then the
        error is raised. A hardware alert raises :class:`DynamixelHardwareError` at once
        (the servo has shut its torque off: the loop must stop and report).
        """
        positions, failures = self.bus.read_positions(self.ids)
        out = self._last.copy()
        for k, j in enumerate(self.joints):
            if j.servo_id in positions:
                out[k] = j.to_rad(positions[j.servo_id], self.model)
        self._last = out
        for sid, exc in failures.items():
            if isinstance(exc, DynamixelHardwareError):
                raise exc
            if self.bus._counts(sid).consecutive > self.max_consecutive_errors:
                raise exc
            if not np.all(np.isfinite(out)):
                raise exc  # no good reading yet to fall back on
        return out.copy()

    def safe_state(self) -> None:
        """Torque off every servo, or hold the present positions (``safe="hold"``).

        Every servo is tried even if one fails; the first failure is raised afterwards.
        """
        first: Exception | None = None
        if self.safe == "hold":
            try:
                positions, failures = self.bus.read_positions(self.ids)
                if positions:
                    self.bus.write_positions(positions)
                if failures:
                    first = next(iter(failures.values()))
            except DynamixelError as exc:
                first = exc
        else:
            for sid in self.ids:
                try:
                    self.bus.write(sid, "torque_enable", 0)
                except DynamixelHardwareError:
                    pass  # the write took effect; the alert is counted in errors already
                except DynamixelError as exc:
                    first = first or exc
        if first is not None:
            raise first

    def close(self) -> None:
        """Safe state, then release the bus (when owned). Safe to call twice."""
        if not self._opened:
            if self.own_bus:
                self.bus.close()
            return
        self._opened = False
        try:
            self.safe_state()
        finally:
            if self.own_bus:
                self.bus.close()


# ------------------------------------------------------------------------- URI ---

_URI_KEYS = ("ids", "baud", "protocol", "model", "names", "directions", "offsets",
             "offsets_deg", "limits_deg", "safe", "profile_velocity_dps",
             "profile_acceleration_dps2", "read", "max_errors", "latency_ms")


def _split(params: dict, key: str, n: int, conv, uri: str) -> list | None:
    if key not in params:
        return None
    parts = [p.strip() for p in params[key].split(",")]
    if len(parts) != n:
        raise ValueError(f"{uri!r}: key {key!r} needs {n} comma-separated values (one per id), "
                         f"got {len(parts)}")
    try:
        return [conv(p) for p in parts]
    except ValueError as exc:
        raise ValueError(f"{uri!r}: key {key!r}: {exc}") from None


def _limits_deg(text: str) -> JointLimits:
    lo, sep, hi = text.partition(":")
    if not sep:
        raise ValueError(f"limits look like LOW:HIGH in degrees, got {text!r}")
    return JointLimits(math.radians(float(lo)), math.radians(float(hi)))


def from_uri(uri: str) -> DynamixelJoints:
    """Build (unopened) :class:`DynamixelJoints` from a rig-config URI.

    ``dynamixel:PORT?ids=1,2&baud=1000000&protocol=2.0`` plus optional keys, one value
    per id where a list is given:

    ========================== ==========================================================
    ``ids``                    servo IDs, in joint order (required)
    ``baud``                   bps, default 1000000
    ``protocol``               ``2.0`` (default) or ``1.0``
    ``model``                  expected model: ``xl430``, ``xm430``, ``ax12``
    ``names``                  joint names; default ``pan,tilt`` for two ids, else
                               ``servo<ID>``
    ``directions``             ``1`` / ``-1`` per joint
    ``offsets``                zero offsets in raw units from the centre
    ``offsets_deg``            zero offsets in degrees of horn rotation
    ``limits_deg``             ``LOW:HIGH`` per joint, degrees
    ``safe``                   ``torque_off`` (default) or ``hold``
    ``profile_velocity_dps``   joint speed limit, deg/s
    ``profile_acceleration_dps2`` joint acceleration limit, deg/s^2
    ``read``                   ``sync``, ``bulk`` or ``each``
    ``max_errors``             consecutive read failures absorbed per servo (default 5)
    ``latency_ms``             USB adapter latency for the status timeout (SDK: 16)
    ========================== ==========================================================

    Degrees appear only here, at the config edge; everything inside is rad.
    Raises ValueError naming the URI and the offending key.
    """
    scheme, sep, rest = uri.partition(":")
    if not sep or scheme.lower() != "dynamixel":
        raise ValueError(f"{uri!r}: expected dynamixel:PORT?ids=1,2[&baud=...&protocol=...]")
    port, _, query = rest.partition("?")
    if not port:
        raise ValueError(f"{uri!r}: no serial port before '?'")
    params = dict(parse_qsl(query, keep_blank_values=True))
    unknown = sorted(set(params) - set(_URI_KEYS))
    if unknown:
        raise ValueError(f"{uri!r}: unknown key(s) {', '.join(unknown)}; known: {', '.join(_URI_KEYS)}")
    if not params.get("ids"):
        raise ValueError(f"{uri!r}: key 'ids' is required, e.g. ids=1,2")
    try:
        ids = [int(x, 0) for x in params["ids"].split(",")]
    except ValueError:
        raise ValueError(f"{uri!r}: key 'ids' must be comma-separated integers") from None
    n = len(ids)

    def scalar(key, conv, default):
        if key not in params:
            return default
        try:
            return conv(params[key])
        except ValueError:
            raise ValueError(f"{uri!r}: key {key!r}: bad value {params[key]!r}") from None

    protocol = scalar("protocol", float, 2.0)
    baud = scalar("baud", int, 1_000_000)
    model = params.get("model") or None
    if model is not None and model not in MODELS:
        raise ValueError(f"{uri!r}: key 'model': unknown {model!r}; known: {sorted(MODELS)}")
    if model is not None and "protocol" not in params:
        protocol = MODELS[model].protocol
    names = _split(params, "names", n, str, uri) or (
        ["pan", "tilt"] if n == 2 else [f"servo{i}" for i in ids])
    directions = _split(params, "directions", n, int, uri) or [1] * n
    offsets = _split(params, "offsets", n, float, uri)
    offsets_deg = _split(params, "offsets_deg", n, float, uri)
    if offsets is not None and offsets_deg is not None:
        raise ValueError(f"{uri!r}: give 'offsets' (raw) or 'offsets_deg', not both")
    limits = _split(params, "limits_deg", n, _limits_deg, uri) or [None] * n
    try:
        bus = DynamixelBus(port, baud=baud, protocol=protocol, read_method=params.get("read"),
                           latency_ms=scalar("latency_ms", float, None))
    except ValueError as exc:
        raise ValueError(f"{uri!r}: {exc}") from None
    conv_model = MODELS[model] if model else next(
        m for m in MODELS.values() if m.protocol == bus.protocol)
    if offsets_deg is not None:
        offsets = [math.radians(d) / conv_model.rad_per_tick for d in offsets_deg]
    offsets = offsets or [0.0] * n
    try:
        specs = [JointSpec(nm, i, d, o, lim)
                 for nm, i, d, o, lim in zip(names, ids, directions, offsets, limits)]
        vel = scalar("profile_velocity_dps", float, None)
        acc = scalar("profile_acceleration_dps2", float, None)
        return DynamixelJoints(
            bus, specs, model=model, safe=params.get("safe", "torque_off"),
            profile_velocity=math.radians(vel) if vel is not None else None,
            profile_acceleration=math.radians(acc) if acc is not None else None,
            max_consecutive_errors=scalar("max_errors", int, 5))
    except ValueError as exc:
        raise ValueError(f"{uri!r}: {exc}") from None


#: Alias: the rig config calls openers ``open_uri``.
open_uri = from_uri
