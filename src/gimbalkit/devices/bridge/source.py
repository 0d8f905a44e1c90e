"""Sample source for the gimbalkit firmware bridge board over a serial port (pyserial).

URI: ``serial:PORT[?baud=1000000&rate=HZ&info_timeout=S&reconnect=1]``, e.g.
``serial:/dev/ttyUSB0?baud=1000000``.

What :class:`BridgeSource` does on top of the frame codec
(:mod:`gimbalkit.devices.bridge.protocol`):

* **open**: opening the port toggles DTR, which resets Uno-class boards; the source flushes
  what arrived before, resynchronises at the next frame delimiter, and waits for the
  board's INFO frame (sent at boot), asking for it with REQUEST_INFO when a board that did
  not reset stays silent. No INFO within ``info_timeout`` is a :class:`BridgeTimeoutError`
  that says what, if anything, was received.
* **samples**: raw counts are scaled to SI with the scales INFO reports; sample times are
  the device's data-ready timestamps (unwrapped) mapped to host time by
  :class:`~gimbalkit.devices.bridge.clock.DeviceClockMapper`.
* **faults**: rejected frames go to ``counters.crc_errors`` (every kind: CRC, COBS, short,
  magic, length, long), ``seq`` gaps and the device's own dropped-sample count to
  ``counters.dropped``, serial exceptions to ``counters.bus_errors``. A device reset
  (boot INFO, clock restarting) restarts the clock mapping.
* **reconnect**: when the port vanishes (USB unplug) :meth:`read` keeps returning empty
  lists while it retries the port every ``reconnect_interval`` seconds, and carries on
  (``counters.reconnects`` + 1) when the port reappears.
* **commands**: :meth:`set_rate`, :meth:`request_info`, :meth:`request_status`,
  :meth:`set_servos` send a command and wait for the ACK carrying its ``seq``; samples
  that arrive meanwhile are kept for the next :meth:`read`.

The source is not thread-safe: call its methods from one thread.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gimbalkit.devices.bridge.clock import ClockUnwrapper, DeviceClockMapper
from gimbalkit.devices.bridge.protocol import (
    INFO_HAS_MAG,
    INFO_HAS_SERVOS,
    INFO_SENSOR_FAULT,
    Ack,
    AckResult,
    FrameDecoder,
    FrameType,
    Info,
    Received,
    RequestInfo,
    RequestStatus,
    Sample6,
    Sample9,
    SetRate,
    SetServos,
    Status,
    encode_frame,
)
from gimbalkit.devices.registry import Scheme, register_scheme
from gimbalkit.devices.sample import Sample
from gimbalkit.devices.serial_port import SerialStreamSource, port_target
from gimbalkit.devices.uri import Param, flag, integer, number
from gimbalkit.errors import DeviceError

#: Standard gravity, m/s² (CGPM 1901), for the accelerometer's LSB-per-g scale.
STANDARD_GRAVITY = 9.80665
DEG = math.pi / 180.0

#: WHO_AM_I values (register 0x75) of the InvenSense parts a bridge board may carry.
CHIP_NAMES = {0x68: "MPU-6050", 0x70: "MPU-6500", 0x71: "MPU-9250", 0x73: "MPU-9255"}


class BridgeError(DeviceError, RuntimeError):
    """The bridge board or its port misbehaved (message names the port)."""


class BridgeTimeoutError(BridgeError, TimeoutError):
    """No INFO, ACK or reply within the allowed time."""


class BridgeCommandError(BridgeError):
    """The device refused a command (ACK result 2, 3 or 4).

    Attributes
    ----------
    ack : Ack
        The device's acknowledgement.
    """

    def __init__(self, message: str, ack: Ack) -> None:
        super().__init__(message)
        self.ack = ack


@dataclass(frozen=True)
class Scales:
    """SI value of one count, from an INFO frame.

    Attributes
    ----------
    acc : float
        m/s² per accelerometer count.
    gyr : float
        rad/s per gyroscope count.
    mag : float or None
        µT per magnetometer count; None without a magnetometer.
    """

    acc: float
    gyr: float
    mag: float | None


def scales_from_info(info: Info) -> Scales:
    """SI scale factors from an INFO frame.

    Parameters
    ----------
    info : Info
        Device INFO frame.

    Returns
    -------
    Scales

    Raises
    ------
    ValueError
        When the accelerometer or gyroscope scale is 0 (no usable sensor).
    """
    if info.acc_lsb_per_g == 0 or info.gyr_lsb_per_dps_x10 == 0:
        raise ValueError(
            f"INFO reports acc_lsb_per_g={info.acc_lsb_per_g}, "
            f"gyr_lsb_per_dps_x10={info.gyr_lsb_per_dps_x10}: 0 means no "
            f"usable sensor (chip_id 0x{info.chip_id:02x}, flags "
            f"0x{info.flags:02x})"
        )
    mag = None
    if info.flags & INFO_HAS_MAG and info.mag_lsb_per_ut_x100:
        mag = 100.0 / info.mag_lsb_per_ut_x100
    return Scales(
        acc=STANDARD_GRAVITY / info.acc_lsb_per_g, gyr=10.0 * DEG / info.gyr_lsb_per_dps_x10, mag=mag
    )


def sample_from_frame(frame: Sample6 | Sample9, scales: Scales, t: float, seq: int | None = None) -> Sample:
    """Scale a raw sample frame to a :class:`Sample` in SI units (sensor frame).

    Parameters
    ----------
    frame : Sample6 or Sample9
        Raw counts.
    scales : Scales
        From the device's INFO.
    t : float
        Sample time, host seconds.
    seq : int or None
        Unwrapped sequence number to record.

    Returns
    -------
    Sample
        gyr rad/s, acc m/s², mag µT (Sample9 with a magnetometer scale), temp °C
        (MPU-6050 register map §4.18: raw / 340 + 36.53).
    """
    a, g = scales.acc, scales.gyr
    acc = np.array((frame.acc[0] * a, frame.acc[1] * a, frame.acc[2] * a))
    gyr = np.array((frame.gyr[0] * g, frame.gyr[1] * g, frame.gyr[2] * g))
    mag = None
    if isinstance(frame, Sample9) and scales.mag is not None:
        m = scales.mag
        mag = np.array((frame.mag[0] * m, frame.mag[1] * m, frame.mag[2] * m))
    return Sample(t=t, gyr=gyr, acc=acc, mag=mag, temp=frame.temp / 340.0 + 36.53, seq=seq)


def source_info_from(info: Info, port: str) -> dict:
    """SourceInfo fields (chip, rate_hz, ranges, extra) described by an INFO frame."""
    chip = CHIP_NAMES.get(info.chip_id, f"unknown (WHO_AM_I 0x{info.chip_id:02x})")
    ranges = {}
    if info.gyr_lsb_per_dps_x10:
        ranges["gyr"] = 32768 * 10.0 / info.gyr_lsb_per_dps_x10 * DEG
    if info.acc_lsb_per_g:
        ranges["acc"] = 32768 / info.acc_lsb_per_g * STANDARD_GRAVITY
    if info.flags & INFO_HAS_MAG and info.mag_lsb_per_ut_x100:
        ranges["mag"] = 32768 * 100.0 / info.mag_lsb_per_ut_x100
    extra = {
        "port": port,
        "firmware": f"{info.fw_major}.{info.fw_minor}.{info.fw_patch}",
        "chip_id": info.chip_id,
        "reset_cause": info.reset_cause,
        "baud": info.baud_div100 * 100,
        "has_mag": bool(info.flags & INFO_HAS_MAG),
        "has_servos": bool(info.flags & INFO_HAS_SERVOS),
        "sensor_fault": bool(info.flags & INFO_SENSOR_FAULT),
    }
    return {"chip": chip, "rate_hz": float(info.rate_hz), "ranges": ranges, "extra": extra}


class BridgeSource(SerialStreamSource):
    """The firmware bridge board as a :class:`~gimbalkit.devices.source.Source`.

    The serial stream, reconnect and read machinery is
    :class:`~gimbalkit.devices.serial_port.SerialStreamSource`'s; this class decodes the
    bridge's frames, waits for INFO on open and after a reconnect asks for it again.

    Parameters
    ----------
    port : str
        Serial device path (``/dev/ttyUSB0``, ``/dev/serial/by-id/...``, a pty).
    baud : int
        UART baud rate (the firmware's default is 1 000 000).
    rate_hz : int or None
        Sample rate to set after opening (SET_RATE); None keeps the device's.
    info_timeout : float
        Seconds to wait for INFO when opening.
    reconnect : bool
        Retry a vanished port (True) or raise :class:`BridgeError` (False).
    reconnect_interval : float
        Seconds between attempts to reopen a vanished port.
    command_timeout : float
        Default seconds to wait for a command's ACK (and its INFO/STATUS).
    serial_factory : callable or None
        ``factory(port, baud)`` returning an open pyserial-like object with ``timeout=0``
        (``read``, ``write``, ``in_waiting``, ``reset_input_buffer``, ``fileno``,
        ``close``); default :class:`serial.Serial` (``write_timeout`` 1 s).
    clock : callable
        Host clock in seconds (default :func:`time.monotonic`); sample times use it.
    """

    ERROR = BridgeError
    #: A write blocked this long (a wedged USB adapter) raises instead of hanging the loop.
    WRITE_TIMEOUT_S = 1.0

    #: After this long without INFO on open, ask for it (the board may not have reset).
    INFO_REQUEST_AFTER_S = 0.5
    #: A command whose ACK has not come after this long is sent again.
    RETRY_INTERVAL_S = 0.25

    def __init__(
        self,
        port: str,
        baud: int = 1_000_000,
        *,
        rate_hz: int | None = None,
        info_timeout: float = 3.0,
        reconnect: bool = True,
        reconnect_interval: float = 0.2,
        command_timeout: float = 1.0,
        serial_factory: Callable | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__(
            port,
            baud,
            reconnect=reconnect,
            reconnect_interval=reconnect_interval,
            serial_factory=serial_factory,
            clock=clock,
        )
        self.rate_hz = rate_hz
        self.info_timeout = info_timeout
        self.command_timeout = command_timeout
        self.decoder = FrameDecoder(synced=False)
        self._unwrap_t = ClockUnwrapper(32)
        self._unwrap_seq = ClockUnwrapper(16)
        self.clock_map = DeviceClockMapper()
        self._host_seq = 0
        self._scales: Scales | None = None
        #: The last INFO and STATUS frames the device sent (None until then).
        self.device_info: Info | None = None
        self.device_status: Status | None = None
        self._info_count = 0
        self._status_count = 0
        self._acks: dict[tuple[int, int], Ack] = {}
        self._status_dropped_base: int | None = None
        #: Samples that arrived before the first INFO (unscalable), discarded.
        self.discarded_before_info = 0
        #: Pulse range (µs) each servo output accepts, ``[(lo, hi) or None] * 2``;
        #: :meth:`set_servos` refuses nonzero pulses outside it (None: protocol range only).
        self.servo_pulse_limits_us: list[tuple[float, float] | None] = [None, None]
        #: INFO frames whose scales were unusable (ignored), and why the last one was.
        self.bad_info_frames = 0
        self.last_bad_info = ""
        #: Device resets seen (boot INFO or the device clock restarting).
        self.device_resets = 0

    # ------------------------------------------------------------------ lifecycle

    def open(self) -> BridgeSource:
        """Open the port, resynchronise, wait for INFO, and set the rate if asked.

        Raises
        ------
        BridgeError
            The port cannot be opened.
        BridgeTimeoutError
            No INFO frame within ``info_timeout``.
        """
        super().open()
        return self

    def _on_open(self) -> None:
        self._await_info(self.info_timeout)
        if self.rate_hz is not None:
            self.set_rate(self.rate_hz)

    def _connect(self) -> None:
        ser = self._factory(self.port, self.baud)
        try:
            # Whatever arrived before (or during) the board's DTR reset is stale.
            ser.reset_input_buffer()
        except Exception:
            ser.close()
            raise
        self._ser = ser
        self.decoder.resync()
        self.decoder.forget_sender()
        self._restart_clock()

    def _restart_clock(self) -> None:
        self._unwrap_t.reset()
        self._unwrap_seq.reset()
        self.clock_map.reset()
        self._status_dropped_base = None

    def _await_info(self, timeout: float) -> Info:
        start = self._clock()
        deadline = start + timeout
        count0 = self._info_count
        next_request = start + self.INFO_REQUEST_AFTER_S
        while self._info_count == count0:
            if self._scales is None and self.bad_info_frames:
                raise BridgeError(self.last_bad_info)  # the board reports no usable sensor
            now = self._clock()
            if now >= deadline:
                self._pump(0.0)  # a host that stalled past the deadline: what came meanwhile first
                if self._info_count != count0:
                    break
                c = self.decoder.counters
                raise BridgeTimeoutError(
                    f"{self.port}: no INFO frame from the bridge board within {timeout:g} s "
                    f"({c.bytes} bytes received, {c.frames} valid frames, {c.rejected} "
                    f"rejected; last error: {self.decoder.last_error}). Is it a gimbalkit "
                    f"bridge running at {self.baud} baud?"
                )
            if now >= next_request and self._ser is not None:
                # A board that did not reset on open (or whose boot INFO was lost) answers
                # this. One still in its bootloader takes the bytes as a bad sync and
                # starts the application (Optiboot resets by watchdog on a bad frame).
                self._send(RequestInfo(seq=self._next_seq()))
                next_request = now + self.INFO_REQUEST_AFTER_S
            self._pump(min(deadline, next_request) - now)
        return self._answer(self.device_info, "INFO")

    # ------------------------------------------------------------------ reading

    def _on_bytes(self, data: bytes, host_t: float) -> None:
        self._process(self.decoder.feed_detailed(data), host_t)

    def _on_reconnect(self) -> None:
        # A board that did not reset with the reconnect still reports itself.
        try:
            self._send(RequestInfo(seq=self._next_seq()))
        except BridgeError:
            pass  # gone again: counted, and the next read retries

    def _process(self, received: list[Received], host_t: float) -> None:
        c = self.counters
        dc = self.decoder.counters
        c.crc_errors = dc.rejected
        run: list = []  # samples of this read since the last reset: (t_dev, frame, seq)

        def map_run() -> None:
            if not run:
                return
            # All arrived by host_t, and the newest was taken last: an older one was taken
            # at least (t_last - t_dev) before host_t. That bound is its effective arrival
            # time, so a burst carries the newest sample's (shortest) delay throughout.
            cm = self.clock_map
            scales = self._scales
            assert scales is not None  # samples join a run only once INFO gave the scales
            t_last = run[-1][0]
            for t_dev, frm, sq in run:
                t = cm.map(t_dev, host_t - (t_last - t_dev))
                self._pending.append(sample_from_frame(frm, scales, t, sq))
            run.clear()

        for frame, lost, reset in received:
            if reset:
                map_run()
                self.device_resets += 1
                self._restart_clock()
            c.dropped += lost
            c.frames += 1
            seq = self._unwrap_seq.unwrap(frame.seq)
            if isinstance(frame, (Sample6, Sample9)):
                if self._scales is None:
                    self.discarded_before_info += 1
                    continue
                run.append((self._unwrap_t.unwrap(frame.t_us) * 1e-6, frame, seq))
            elif isinstance(frame, Info):
                try:
                    self._on_info(frame)
                except BridgeError as exc:
                    # A checksum-valid INFO with unusable scales: counted and named, the
                    # previous scales kept, and the rest of the batch still delivered.
                    self.bad_info_frames += 1
                    self.last_bad_info = str(exc)
            elif isinstance(frame, Status):
                self._on_status(frame)
            elif isinstance(frame, Ack):
                self._acks[(frame.cmd_type, frame.cmd_seq)] = frame
                if len(self._acks) > 64:  # stale ACKs nobody waited for
                    self._acks.pop(next(iter(self._acks)))
        map_run()

    def _on_info(self, info: Info) -> None:
        try:
            self._scales = scales_from_info(info)
        except ValueError as exc:
            raise BridgeError(f"{self.port}: {exc}") from None
        self.device_info = info
        self._info_count += 1
        if info.seq == 0:
            # The boot INFO: the device's counters start from 0 here.
            self._status_dropped_base = 0
        for k, v in source_info_from(info, self.port).items():
            setattr(self.info, k, v)

    def _on_status(self, status: Status) -> None:
        # Device-side drops are data-ready events that never became a frame, so they
        # leave no seq gap: add their increase to `dropped`.
        if self._status_dropped_base is not None:
            self.counters.dropped += max(0, status.dropped_samples - self._status_dropped_base)
        self._status_dropped_base = status.dropped_samples
        self.device_status = status
        self._status_count += 1
        self.info.extra["status"] = status

    # ------------------------------------------------------------------ commands

    def _next_seq(self) -> int:
        seq = self._host_seq
        self._host_seq = (seq + 1) & 0xFFFF
        return seq

    def _send(self, frame) -> None:
        if self._ser is None:
            raise BridgeError(f"{self.port}: cannot send {type(frame).__name__}: the port is not connected")
        try:
            self._ser.write(encode_frame(frame))
        except Exception as exc:
            self._lost_port(exc)
            raise BridgeError(f"{self.port}: sending {type(frame).__name__} failed: {exc}") from exc

    def _command(self, make: Callable[[int], object], timeout: float | None, then: str | None = None) -> Ack:
        """Send the frame ``make(seq)`` builds and wait for its ACK (and INFO/STATUS).

        Every command is idempotent, so a command whose ACK does not come within the
        retry interval (a frame lost on the line) is sent again under a new ``seq``; an
        ACK to any of the copies counts. A lost INFO/STATUS after the ACK is asked for
        again with REQUEST_INFO / REQUEST_STATUS.
        """
        timeout = self.command_timeout if timeout is None else timeout
        start = self._clock()
        deadline = start + timeout
        interval = max(0.05, min(self.RETRY_INTERVAL_S, timeout / 3))
        info0, status0 = self._info_count, self._status_count
        sent: list = []
        ack = None
        next_send = start
        while ack is None:
            now = self._clock()
            if now >= deadline:
                # A host that stalled past the deadline reads what came meanwhile first:
                # the ACK may be waiting in the port's buffer.
                self._pump(0.0)
                ack = self._ack_to(sent)
                if ack is not None:
                    break
                f = sent[0]
                raise BridgeTimeoutError(
                    f"{self.port}: no ACK to {FrameType(f.TYPE).name} (sent {len(sent)} "
                    f"times, seq {', '.join(str(x.seq) for x in sent)}) within {timeout:g} s"
                )
            if now >= next_send:
                frame = make(self._next_seq())
                self._send(frame)
                sent.append(frame)
                next_send = now + interval
            ack = self._ack_to(sent)
            if ack is None:
                self._pump(min(deadline, next_send) - now)
        name = FrameType(ack.cmd_type).name
        if ack.result not in (AckResult.ACCEPTED, AckResult.CLAMPED):
            try:
                why = AckResult(ack.result).name.lower().replace("_", " ")
            except ValueError:
                why = "unknown result"
            raise BridgeCommandError(
                f"{self.port}: device rejected {name} (seq {ack.cmd_seq}): {why} (ACK result {ack.result})",
                ack,
            )
        if then is not None:
            counter = "_info_count" if then == "INFO" else "_status_count"
            before = info0 if then == "INFO" else status0
            again = RequestInfo if then == "INFO" else RequestStatus
            next_send = self._clock() + interval
            while getattr(self, counter) == before:
                now = self._clock()
                if now >= deadline:
                    self._pump(0.0)  # as above: what came while the host stalled first
                    if getattr(self, counter) != before:
                        break
                    raise BridgeTimeoutError(
                        f"{self.port}: {name} acknowledged but no {then} followed within {timeout:g} s"
                    )
                if now >= next_send:
                    self._send(again(seq=self._next_seq()))
                    next_send = now + interval
                self._pump(min(deadline, next_send) - now)
        return ack

    def _ack_to(self, sent: list) -> Ack | None:
        """The ACK to any of the copies ``sent`` of a command, taken off the received ones."""
        for f in sent:
            ack = self._acks.pop((f.TYPE, f.seq), None)
            if ack is not None:
                return ack
        return None

    def set_rate(self, rate_hz: int, timeout: float | None = None) -> Info:
        """Ask for a sample rate; returns the INFO that reports the rate actually set.

        Parameters
        ----------
        rate_hz : int
            Requested rate, Hz (the device rounds it to its sensor's divider and clamps it
            to the link budget; see ``Info.rate_hz``).
        timeout : float or None
            Seconds to wait for the ACK and INFO (default ``command_timeout``).

        Raises
        ------
        BridgeCommandError
            The device refused the value.
        BridgeTimeoutError
            No answer in time.
        """
        if not 1 <= int(rate_hz) <= 0xFFFF:
            raise ValueError(f"rate_hz={rate_hz!r} must be 1 … 65535 Hz")
        rate = int(rate_hz)
        self._command(lambda seq: SetRate(seq=seq, rate_hz=rate), timeout, "INFO")
        return self._answer(self.device_info, "INFO")

    def _answer(self, frame, what: str):
        """The frame a command was answered with (set by the time the command returns)."""
        if frame is None:
            raise BridgeError(f"{self.port}: the board acknowledged but sent no {what}")
        return frame

    def request_info(self, timeout: float | None = None) -> Info:
        """Ask for INFO and return it (also updates :attr:`info`)."""
        self._command(lambda seq: RequestInfo(seq=seq), timeout, "INFO")
        return self._answer(self.device_info, "INFO")

    def request_status(self, timeout: float | None = None) -> Status:
        """Ask for STATUS and return it (the device's error and drop counters)."""
        self._command(lambda seq: RequestStatus(seq=seq), timeout, "STATUS")
        return self._answer(self.device_status, "STATUS")

    def set_servos(self, pulse0_us: int, pulse1_us: int, timeout: float | None = None) -> Ack:
        """Set both servo outputs' pulse widths, µs (0 turns an output off).

        Each nonzero pulse must lie in :attr:`servo_pulse_limits_us` of its output, when
        set (the ``bridge:`` servo sink sets it to its servos' ranges on open), and always
        in the protocol's 0 … 65535 µs; the board clamps to its own limits as well.

        Returns
        -------
        Ack
            ``result`` 1 (CLAMPED) when the device limited a pulse to its configured range.

        Raises
        ------
        ValueError
            A pulse outside its output's servo range or the protocol's field (nothing sent).
        """
        for i, p in enumerate((pulse0_us, pulse1_us)):
            if not 0 <= int(p) <= 0xFFFF:
                raise ValueError(f"pulse{i}_us={p!r} must be 0 … 65535 µs")
            limits = self.servo_pulse_limits_us[i]
            if limits is not None and int(p) and not limits[0] <= int(p) <= limits[1]:
                raise ValueError(
                    f"pulse{i}_us={p!r} is outside output {i}'s servo pulse range "
                    f"{limits[0]:g} … {limits[1]:g} µs (0 turns the output off)"
                )
        pulses = (int(pulse0_us), int(pulse1_us))
        return self._command(lambda seq: SetServos(seq=seq, pulse_us=pulses), timeout)


register_scheme(
    Scheme(
        "serial",
        "source",
        BridgeSource,
        port_target("serial", "baud=1000000"),
        {
            "baud": Param(integer),
            "rate": Param(integer, "rate_hz"),
            "info_timeout": Param(number),
            "reconnect": Param(flag),
        },
        inject=("serial_factory", "clock"),
    )
)
