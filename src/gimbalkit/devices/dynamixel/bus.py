"""One serial port of Dynamixel servos over the real ``dynamixel-sdk``.

:class:`DynamixelBus` pings and checks models, switches torque, sets the operating mode
and motion profile, and per control cycle sends ONE ``GroupSyncWrite`` of goal positions
and (Protocol 2.0) ONE ``GroupSyncRead`` of present positions (Protocol 1.0: per-servo
reads, or ``GroupBulkRead`` where the servos support it). Every SDK result code and status
error becomes a :class:`~gimbalkit.devices.dynamixel.errors.DynamixelError` naming the
servo, the operation and the SDK's own text, and is counted per servo in
:attr:`DynamixelBus.errors`.
"""

from __future__ import annotations

import math
import termios
import threading
import time
from collections.abc import Iterable, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import dynamixel_sdk as _sdk
from dynamixel_sdk.robotis_def import INST_PING as _INST_PING

from gimbalkit.devices.dynamixel.control_table import (
    MODELS,
    OPERATING_MODES,
    Register,
    ServoModel,
    describe_model,
    model_by_number,
    to_signed,
    to_unsigned,
)
from gimbalkit.devices.dynamixel.errors import (
    ALERT_BIT,
    AX_HARDWARE_MASK,
    AX_STATUS_BITS,
    COMM_NOT_AVAILABLE,
    COMM_PORT_BUSY,
    COMM_RX_CORRUPT,
    COMM_RX_FAIL,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    COMM_TX_FAIL,
    RESULT_NAMES,
    DynamixelCommError,
    DynamixelError,
    DynamixelHardwareError,
    DynamixelModelError,
    DynamixelStatusError,
    hardware_fault_names,
)

#: What a vanished or broken port raises from inside the SDK (pyserial's SerialException
#: is an OSError; termios.error comes from tcflush on a port whose device is gone).
_PORT_ERRORS = (OSError, termios.error)

#: Baud rates the SDK's PortHandler.setBaudRate accepts (anything else returns False).
SDK_BAUDS = (
    9600,
    19200,
    38400,
    57600,
    115200,
    230400,
    460800,
    500000,
    576000,
    921600,
    1000000,
    1152000,
    2000000,
    2500000,
    3000000,
    3500000,
    4000000,
)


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
        self.missing: set[int] = set()
        self.last_result = False
        if not self.data_dict:
            return COMM_NOT_AVAILABLE
        first_failure = COMM_SUCCESS
        for dxl_id in self.data_dict:
            length = self._length_of(dxl_id)
            data, result, error = self.ph.readRx(self.port, dxl_id, length)
            short = result == COMM_SUCCESS and len(data) < length
            if short and not error:
                result = COMM_RX_CORRUPT  # a status shorter than the data requested
            self.results[dxl_id] = (result, error)
            if result == COMM_SUCCESS and not short:
                self._store(dxl_id, data)
            elif short:
                # An error status carries no data: keep its error byte, store nothing
                # (isAvailable is then False and nobody indexes the missing bytes).
                self.missing = getattr(self, "missing", set())
                self.missing.add(dxl_id)
            elif first_failure == COMM_SUCCESS:
                first_failure = result
        self.last_result = any(r == COMM_SUCCESS for r, _ in self.results.values())
        return first_failure

    def isAvailable(self, dxl_id, address, data_length):
        ok = getattr(self, "results", {}).get(dxl_id, (COMM_RX_FAIL, 0))[0] == COMM_SUCCESS
        ok = ok and dxl_id not in getattr(self, "missing", ())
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
    class BoundedPortHandler(_sdk.PortHandler):
        """PortHandler whose every transmit is bounded in time, and whose status timeout
        may allow ``latency_ms`` of adapter latency instead of the SDK's module-wide
        LATENCY_TIMER (same formula otherwise).

        The stock ``setupPort`` opens pyserial with ``timeout=0`` (non-blocking reads: a
        status wait is bounded by the SDK's own packet timeout) but no ``write_timeout``:
        a bus whose far end stops draining (a stalled adapter, a stopped simulator)
        blocks ``write`` for ever while the caller holds the bus. Here every port the SDK
        opens (it reopens on each ``setBaudRate``) gets ``write_timeout``; a transmit that
        cannot complete raises ``serial.SerialTimeoutException`` (an OSError).
        """

        def __init__(self, port_name, latency_ms=None, write_timeout=0.1):
            super().__init__(port_name)
            self.latency_ms = None if latency_ms is None else float(latency_ms)
            self.write_timeout = float(write_timeout)

        def setupPort(self, cflag_baud):
            ok = super().setupPort(cflag_baud)
            self.ser.write_timeout = self.write_timeout
            return ok

        def setPacketTimeout(self, packet_length):
            if self.latency_ms is None:
                return super().setPacketTimeout(packet_length)
            self.packet_start_time = self.getCurrentTime()
            self.packet_timeout = self.tx_time_per_byte * packet_length + 2.0 * self.latency_ms + 2.0

    return BoundedPortHandler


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
        missing servo costs ~34 ms, dynamixel-sdk ``port_handler.py``); with the FTDI latency timer set to 1,
        ``latency_ms=1`` finds a missing servo in ~4 ms. None keeps the SDK's value.
    write_timeout : float
        s a transmit may block before it fails (pyserial ``write_timeout``, set on every
        port the SDK opens). Reads never block: the SDK polls a non-blocking port until
        its packet timeout (see ``latency_ms``).
    lock_timeout : float
        s an exchange waits for the bus (held by another thread's exchange) before it
        fails with a :class:`DynamixelCommError` instead of waiting for ever.
    port_handler : dynamixel_sdk.PortHandler, optional
        An already built (e.g. subclassed) port handler; its port name wins (and it
        keeps whatever write timeout it was given).

    Attributes
    ----------
    errors : dict
        ``{servo id: ServoErrors}``, filled as servos are used.
    models : dict
        ``{servo id: ServoModel}`` of every servo pinged so far.

    Notes
    -----
    Not thread-safe across processes; within one process every exchange holds a lock
    (the SDK marks the port busy between a packet and its reply, ``is_using``).
    Every exchange is bounded in time: at most ``lock_timeout`` waiting for the bus, then
    ``write_timeout`` per transmit and the SDK's packet timeout per status.
    """

    def __init__(
        self,
        port: str,
        *,
        baud: int = 1_000_000,
        protocol: float = 2.0,
        read_method: str | None = None,
        latency_ms: float | None = None,
        write_timeout: float = 0.1,
        lock_timeout: float = 2.0,
        port_handler=None,
    ) -> None:
        protocol = float(protocol)
        if protocol not in (1.0, 2.0):
            raise ValueError(f"Dynamixel protocol must be 1.0 or 2.0, got {protocol}")
        if int(baud) not in SDK_BAUDS:
            raise ValueError(
                f"baud {baud} is not one the dynamixel-sdk accepts: {', '.join(map(str, SDK_BAUDS))}"
            )
        read_method = read_method or ("sync" if protocol == 2.0 else "each")
        if read_method not in ("sync", "bulk", "each"):
            raise ValueError(f"read_method must be 'sync', 'bulk' or 'each', got {read_method!r}")
        if read_method == "sync" and protocol == 1.0:
            raise ValueError("read_method 'sync' needs Protocol 2.0 (GroupSyncRead is 2.0 only)")
        if read_method == "bulk" and protocol == 1.0:
            # Protocol 1.0 BULK_READ exists on the MX series only (the AX-12A lacks it,
            # ROBOTIS e-manual), and the SDK's 1.0 GroupBulkRead fails on every read.
            raise ValueError("read_method 'bulk' needs Protocol 2.0; use 'each' on Protocol 1.0")
        for name, value in (("write_timeout", write_timeout), ("lock_timeout", lock_timeout)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0 s, got {value}")
        self.port_name = port
        self.baud = int(baud)
        self.protocol = protocol
        self.read_method = read_method
        if latency_ms is not None and not (math.isfinite(latency_ms) and latency_ms >= 0):
            raise ValueError(f"latency_ms must be finite and >= 0, got {latency_ms}")
        self.latency_ms = latency_ms
        self.write_timeout = float(write_timeout)
        self.lock_timeout = float(lock_timeout)
        if port_handler is None:
            port_handler = _port_handler_class()(port, latency_ms, self.write_timeout)
        self._port = port_handler
        #: time.monotonic() of the last instruction sent (any exchange), for the watchdog.
        self.last_tx = -math.inf
        self._ph = _sdk.PacketHandler(protocol)
        self._lock = threading.RLock()
        self._is_open = False
        self.errors: dict[int, ServoErrors] = {}
        self.models: dict[int, ServoModel] = {}
        self._sync_write: dict[tuple[int, int], Any] = {}  # the SDK's GroupSyncWrite (untyped)
        self._group_read: Any = None  # the SDK's GroupSyncRead or GroupBulkRead
        self._group_key: tuple | None = None

    # -- lifecycle ------------------------------------------------------------------

    def open(self) -> DynamixelBus:
        """Open the port at :attr:`baud`; returns ``self``."""
        with self._lock:
            if self._is_open:
                return self
            try:
                ok = self._port.openPort() and self._port.setBaudRate(self.baud)
            except Exception as exc:  # serial.SerialException, OSError
                raise DynamixelError(None, f"open {self.port_name}", str(exc)) from exc
            if not ok:
                raise DynamixelError(None, f"open {self.port_name}", f"the SDK refused baud {self.baud}")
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

    def __enter__(self) -> DynamixelBus:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    # -- error accounting ------------------------------------------------------------

    @contextmanager
    def _exchange(self, servo_ids: list[int], operation: str):
        """Hold the bus for one exchange; turn port I/O failures into DynamixelCommError.

        The SDK marks the port busy between a packet and its status (``is_using``): an
        exchange cut short (port vanished, Ctrl-C) would leave every later call failing
        with PORT_BUSY, so the mark is cleared on the way out of a failed exchange.
        """
        if not self._lock.acquire(timeout=self.lock_timeout):
            err = DynamixelCommError(
                None,
                operation,
                f"bus {self.port_name} still busy after {self.lock_timeout:g} s (another exchange is stuck)",
                result=COMM_PORT_BUSY,
            )
            for sid in servo_ids:
                c = self._counts(sid)
                c.comm += 1
                c.consecutive += 1
                c.last = str(err)
            raise err
        try:
            self.last_tx = time.monotonic()
            try:
                yield
            except _PORT_ERRORS as exc:
                self._port.is_using = False
                first = None
                for sid in servo_ids:
                    err = DynamixelCommError(
                        sid, operation, f"port I/O error on {self.port_name}: {exc}", result=COMM_TX_FAIL
                    )
                    c = self._counts(sid)
                    c.comm += 1
                    c.consecutive += 1
                    c.last = str(err)
                    first = first or err
                raise (first or DynamixelCommError(None, operation, str(exc), result=COMM_TX_FAIL)) from exc
            except BaseException:
                self._port.is_using = False
                raise
        finally:
            self._lock.release()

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
        for sid in [servo_id] if servo_id is not None else list(self.models):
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

    def _status_problem(
        self, servo_id: int, operation: str, error: int, address: int | None = None
    ) -> DynamixelError | None:
        """Turn a status error byte into an exception (counted), or None when clean.

        A hardware alert (2.0 bit 0x80) triggers a read of Hardware Error Status
        (address 70, ROBOTIS e-manual) so that the exception names the fault.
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
                exc: DynamixelError = DynamixelStatusError(
                    servo_id, operation, f"{text} (error {number})", error=error
                )
                c.status += 1
                c.consecutive += 1
                c.last = str(exc)
                return exc
            bits = self._hardware_status_unlocked(servo_id)
            c.hardware += 1
            c.hardware_status = bits
            faults = hardware_fault_names(bits, 2.0)
            text = (
                f"hardware alert, Hardware Error Status 0x{bits:02X} "
                f"({', '.join(faults) or 'no bits set'}); reboot the servo to clear it"
            )
        else:
            hw = error & AX_HARDWARE_MASK
            other = error & ~AX_HARDWARE_MASK
            if other:
                names = [n for b, n in sorted(AX_STATUS_BITS.items()) if other & (1 << b)]
                exc = DynamixelStatusError(
                    servo_id, operation, f"status error 0x{error:02X} ({', '.join(names)})", error=error
                )
                c.status += 1
                c.consecutive += 1
                c.last = str(exc)
                return exc
            bits = hw
            c.hardware += 1
            c.hardware_status = bits
            faults = hardware_fault_names(bits, 1.0)
            text = f"hardware error 0x{bits:02X} ({', '.join(faults)})"
        exc = DynamixelHardwareError(
            servo_id, operation, text, hardware_status=bits, faults=faults, error=error
        )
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
            if self.protocol == 1.0:
                number, result, error = self._ping_v1(servo_id)
            else:
                number, result, error = self._ph.ping(self._port, servo_id)
            if result != COMM_SUCCESS:
                raise self._comm_error(servo_id, "ping", result)
            exc = self._status_problem(
                servo_id, "ping", error & ~ALERT_BIT if self.protocol == 2.0 else error & ~AX_HARDWARE_MASK
            )
            if exc is not None:
                raise exc
            self._ok(servo_id)
            return number

    def _ping_v1(self, servo_id: int) -> tuple[int, int, int]:
        """Protocol 1.0 PING, then Model Number (address 0, 2 bytes), as the SDK's ping
        does, without its IndexError when the read's status carries an error and no data."""
        _, result, error = self._ph.txRxPacket(self._port, [0, 0, servo_id, 2, _INST_PING, 0])
        if result != COMM_SUCCESS:
            return 0, result, error
        reg = Register(0, 2)
        raw, result, error = self._read_raw(servo_id, reg)
        if result == COMM_SUCCESS and self._data_invalid(error):
            # the servo answered, but with a status error instead of its Model Number
            raise self._status_problem(servo_id, "ping", error) or self._comm_error(
                servo_id, "ping", COMM_RX_CORRUPT
            )
        return raw, result, error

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
            want = MODELS[expected] if isinstance(expected, str) else model_by_number(expected)
            want_number = want.number if want else int(expected)
            if number != want_number:
                raise DynamixelModelError(
                    servo_id,
                    "model check",
                    f"found model {describe_model(number)}, expected {describe_model(want_number)}",
                )
        model = model_by_number(number)
        supported = [f"{m.name} ({m.number})" for m in MODELS.values() if m.protocol == self.protocol]
        if model is None or model.protocol != self.protocol:
            raise DynamixelModelError(
                servo_id,
                "model check",
                f"found model {describe_model(number)}, expected one of {', '.join(supported)} "
                f"on Protocol {self.protocol}",
            )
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
            if not error or not self._data_invalid(error):
                result = COMM_RX_CORRUPT  # short data and no error that explains it
            return 0, result, error
        return (
            (int.from_bytes(bytes(data[: reg.size]), "little") if result == COMM_SUCCESS else 0),
            result,
            error,
        )

    def write(self, servo_id: int, item: str, value: int) -> None:
        """Write ``value`` (signed allowed where the item is signed) to ``item``, waiting
        for the status; raises a :class:`DynamixelError` subclass on any error."""
        self._require_open(f"write {item}")
        reg = self._model_of(servo_id).register(item)
        op = f"write {item} = {value}"
        raw = to_unsigned(int(value), reg.size)
        fn = {1: self._ph.write1ByteTxRx, 2: self._ph.write2ByteTxRx, 4: self._ph.write4ByteTxRx}[reg.size]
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
        value, result, _ = self._ph.read1ByteTxRx(
            self._port, servo_id, MODELS["xl430"].register("hardware_error_status").address
        )
        return value if result == COMM_SUCCESS else 0

    def hardware_error_status(self, servo_id: int) -> int:
        """Hardware Error Status (address 70, 2.0 only; bit0 voltage, 2 overheat,
        3 encoder, 4 shock, 5 overload, ROBOTIS e-manual); 0 on Protocol 1.0."""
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
            raise DynamixelError(
                servo_id,
                "set operating mode",
                "Protocol 1.0 servos have no Operating Mode item "
                "(AX joint/wheel mode is set by the angle limits)",
            )
        value = OPERATING_MODES[mode] if isinstance(mode, str) else int(mode)
        if value not in OPERATING_MODES.values():
            raise ValueError(f"servo {servo_id}: operating mode {mode!r} is not one of {OPERATING_MODES}")
        self.write(servo_id, "operating_mode", value)

    def set_profile(
        self, servo_id: int, velocity: int | None = None, acceleration: int | None = None
    ) -> None:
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
                raise DynamixelError(servo_id, "set profile", "the AX-12A has no acceleration profile")
            if velocity is not None:
                self.write(servo_id, "moving_speed", velocity)

    #: Bus Watchdog unit, s (X series address 98: 1-127 x 20 ms, ROBOTIS e-manual).
    WATCHDOG_UNIT = 0.02

    def set_watchdog(self, servo_ids: Iterable[int], seconds: float) -> int:
        """Arm the X series Bus Watchdog (address 98) of each servo, or disarm it (0).

        The servo stops by itself when no instruction packet reaches it for the set time,
        then reads -1 there and refuses Goal writes (range error) until the item is
        written 0 (ROBOTIS e-manual, XL430-W250 / XM430-W350 "Bus Watchdog"). Writing 0
        first clears a tripped watchdog, then the new value arms it.

        Parameters
        ----------
        servo_ids : iterable of int
        seconds : float
            Silence after which the servo stops, s: rounded up to 20 ms units, 0.02 to
            2.54 s; 0 disarms.

        Returns
        -------
        int
            The register value written (units of 20 ms).
        """
        if self.protocol != 2.0:
            raise DynamixelError(
                None, "set bus watchdog", "the Bus Watchdog is an X series (Protocol 2.0) item"
            )
        if not (math.isfinite(seconds) and 0 <= seconds <= 127 * self.WATCHDOG_UNIT):
            raise ValueError(
                f"bus watchdog must be 0 (off) or up to {127 * self.WATCHDOG_UNIT:g} s, got {seconds}"
            )
        value = 0 if seconds == 0 else min(127, max(1, math.ceil(seconds / self.WATCHDOG_UNIT - 1e-9)))
        for sid in servo_ids:
            self.write(sid, "bus_watchdog", 0)
            if value:
                self.write(sid, "bus_watchdog", value)
        return value

    def watchdog_tripped(self, servo_id: int) -> bool:
        """True when the servo's Bus Watchdog fired (address 98 reads -1)."""
        return self.read(servo_id, "bus_watchdog") == -1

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
                    self._port, self._ph, reg.address, reg.size
                )
            group.clearParam()
            for sid, ticks in goals.items():
                raw = to_unsigned(int(ticks), reg.size)
                group.addParam(sid, list(raw.to_bytes(reg.size, "little")))
            result = group.txPacket()
            if result != COMM_SUCCESS:
                errors = [self._comm_error(sid, op, result) for sid in goals]
                raise errors[0]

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
        The SDK's GroupSyncRead returns 0 for every ID when one fails (dynamixel-sdk ``group_sync_read.py``);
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
                    missing = result == COMM_SUCCESS and self._data_invalid(error)
                    self._collect(sid, op, result, error, None if missing else raw, reg, positions, failures)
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
                value: int | None = 0
                if res == COMM_SUCCESS:
                    if group.isAvailable(sid, reg.address, reg.size):
                        value = group.getData(sid, reg.address, reg.size)
                    elif error:
                        value = None  # an error status without the data: the error is reported
                    else:
                        res = COMM_RX_CORRUPT
                self._collect(sid, op, res, error, value, reg, positions, failures)
        return positions, failures

    def _collect(self, sid, op, result, error, raw, reg, positions, failures) -> None:
        if result != COMM_SUCCESS:
            failures[sid] = self._comm_error(sid, op, result)
            return
        exc = self._status_problem(sid, op, error, reg.address)
        if raw is None and exc is None:
            exc = self._comm_error(sid, op, COMM_RX_CORRUPT)
        if raw is not None and (exc is None or isinstance(exc, DynamixelHardwareError)):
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


__all__ = ["DynamixelBus", "SDK_BAUDS", "ServoErrors"]
