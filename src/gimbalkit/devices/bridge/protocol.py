"""Codec of the firmware bridge wire protocol, version 1 (``firmware_bridge/PROTOCOL.md``).

Wire frame: ``COBS(header | payload | crc16) 0x00`` with an 8-byte little-endian header
``u8 magic, u8 type, u16 seq, u32 t_us`` and CRC-16/CCITT-FALSE over header + payload,
sent low byte first.

This module is pure: bytes in, typed frames out (and back). It has

* one frozen dataclass per frame type (:class:`Sample6`, :class:`Sample9`, :class:`Info`,
  :class:`Status`, :class:`Ack`, :class:`SetRate`, :class:`RequestInfo`,
  :class:`SetServos`, :class:`RequestStatus`), plus :class:`UnknownFrame` for a valid
  frame of a type this version does not know;
* :func:`encode_frame` / :func:`decode_frame` for one frame, raising :class:`FrameError`
  whose ``kind`` is one of the vector file's error names;
* command builders (:func:`build_set_rate` ...) returning wire bytes;
* :class:`FrameDecoder`, a streaming decoder that never raises on bad bytes: it
  resynchronises at the next 0x00, counts every rejected frame by kind, and tracks the
  sender's ``seq`` to count lost frames and detect a device reset.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from typing import ClassVar, NamedTuple

from gimbalkit.devices.bridge.cobs import COBSDecodeError, cobs_decode, cobs_encode
from gimbalkit.devices.bridge.crc import crc16_ccitt_false
from gimbalkit.errors import ProtocolError

#: Header byte 0: high nibble 0xA = this protocol, low nibble = version 1.
MAGIC = 0xA1
HEADER = struct.Struct("<BBHI")
HEADER_SIZE = HEADER.size  # 8
CRC_SIZE = 2
MIN_BODY = HEADER_SIZE + CRC_SIZE  # 10: a body shorter than this is "short"
MAX_PAYLOAD = 22  # STATUS, the largest payload
#: A receiver drops any frame longer than this before the delimiter (PROTOCOL.md, Framing).
MAX_WIRE_BEFORE_DELIMITER = 64

#: Error kinds, exactly the names used in ``vectors/frames.txt``.
ERROR_KINDS = ("crc", "cobs", "short", "magic", "length", "long")


class FrameType(IntEnum):
    """Frame type byte (header offset 1)."""

    SAMPLE6 = 0x01
    SAMPLE9 = 0x02
    INFO = 0x10
    STATUS = 0x11
    SET_RATE = 0x20
    REQUEST_INFO = 0x21
    SET_SERVOS = 0x22
    REQUEST_STATUS = 0x23
    ACK = 0x30


class AckResult(IntEnum):
    """``ACK.result`` codes."""

    ACCEPTED = 0
    CLAMPED = 1
    BAD_LENGTH = 2
    BAD_VALUE = 3
    UNKNOWN_TYPE = 4


class FrameError(ProtocolError):
    """A frame rejected by the decoder.

    Attributes
    ----------
    kind : str
        One of :data:`ERROR_KINDS`.
    frame_type, seq : int or None
        The header's type and seq when the CRC checked out (``magic`` and ``length``
        errors), so a device can acknowledge a bad command; None otherwise.
    """

    def __init__(
        self, kind: str, message: str, frame_type: int | None = None, seq: int | None = None
    ) -> None:
        super().__init__(f"{kind}: {message}")
        self.kind = kind
        self.frame_type = frame_type
        self.seq = seq


# --------------------------------------------------------------------------- frames


@dataclass(frozen=True, kw_only=True, slots=True)
class Frame:
    """Fields every frame carries (header offsets 2 and 4).

    Attributes
    ----------
    seq : int
        Sender's sequence number, 0 … 65535.
    t_us : int
        Sender's microsecond clock, 0 … 2³²−1 (host→device frames send 0).
    """

    TYPE: ClassVar[int] = -1
    _PAYLOAD: ClassVar[struct.Struct] = struct.Struct("<")

    seq: int = 0
    t_us: int = 0

    @property
    def type(self) -> int:
        """The frame type byte."""
        return self.TYPE

    def payload(self) -> bytes:
        """The payload bytes of this frame (little-endian fields)."""
        return self._PAYLOAD.pack(*self._fields())

    def _fields(self) -> tuple:
        return ()

    @classmethod
    def payload_size(cls) -> int:
        """Required payload length of this frame type, bytes."""
        return cls._PAYLOAD.size

    @classmethod
    def from_payload(cls, seq: int, t_us: int, payload: bytes) -> Frame:
        """Build the frame from its header fields and a payload of the right length."""
        return cls(seq=seq, t_us=t_us)


@dataclass(frozen=True, kw_only=True, slots=True)
class Sample6(Frame):
    """Raw MPU-6050 sample, chip register order: accelerometer, temperature, gyroscope.

    Attributes
    ----------
    acc : tuple of 3 int
        Accelerometer counts x, y, z (scale: ``Info.acc_lsb_per_g``).
    temp : int
        Temperature counts; °C = temp / 340 + 36.53 (MPU-6050 register map §4.18).
    gyr : tuple of 3 int
        Gyroscope counts x, y, z (scale: ``Info.gyr_lsb_per_dps_x10`` / 10).
    """

    TYPE: ClassVar[int] = FrameType.SAMPLE6
    _PAYLOAD: ClassVar[struct.Struct] = struct.Struct("<7h")

    acc: tuple[int, int, int] = (0, 0, 0)
    temp: int = 0
    gyr: tuple[int, int, int] = (0, 0, 0)

    def _fields(self) -> tuple:
        return (*self.acc, self.temp, *self.gyr)

    @classmethod
    def from_payload(cls, seq, t_us, payload):
        v = cls._PAYLOAD.unpack(payload)
        return cls(seq=seq, t_us=t_us, acc=v[0:3], temp=v[3], gyr=v[4:7])


@dataclass(frozen=True, kw_only=True, slots=True)
class Sample9(Frame):
    """:class:`Sample6` followed by raw magnetometer counts in the accelerometer's axes.

    Attributes
    ----------
    acc, temp, gyr
        As in :class:`Sample6`.
    mag : tuple of 3 int
        Magnetometer counts x, y, z (scale: ``Info.mag_lsb_per_ut_x100`` / 100).
    """

    TYPE: ClassVar[int] = FrameType.SAMPLE9
    _PAYLOAD: ClassVar[struct.Struct] = struct.Struct("<10h")

    acc: tuple[int, int, int] = (0, 0, 0)
    temp: int = 0
    gyr: tuple[int, int, int] = (0, 0, 0)
    mag: tuple[int, int, int] = (0, 0, 0)

    def _fields(self) -> tuple:
        return (*self.acc, self.temp, *self.gyr, *self.mag)

    @classmethod
    def from_payload(cls, seq, t_us, payload):
        v = cls._PAYLOAD.unpack(payload)
        return cls(seq=seq, t_us=t_us, acc=v[0:3], temp=v[3], gyr=v[4:7], mag=v[7:10])


INFO_HAS_MAG = 0x01
INFO_HAS_SERVOS = 0x02
INFO_SENSOR_FAULT = 0x04


@dataclass(frozen=True, kw_only=True, slots=True)
class Info(Frame):
    """Device description, sent at boot and in answer to ``REQUEST_INFO``.

    Attributes
    ----------
    chip_id : int
        WHO_AM_I of the sensor (0x68 for an MPU-6050, 0 when none answered).
    flags : int
        Bit 0 magnetometer, bit 1 servo outputs, bit 2 sensor fault.
    rate_hz : int
        Current sample rate, Hz.
    acc_lsb_per_g : int
        16384, 8192, 4096 or 2048.
    gyr_lsb_per_dps_x10 : int
        1310, 655, 328 or 164 (LSB per °/s, times 10).
    mag_lsb_per_ut_x100 : int
        Magnetometer LSB per µT times 100; 0 without a magnetometer.
    fw_major, fw_minor, fw_patch : int
        Firmware version.
    reset_cause : int
        MCUSR at boot: bit 0 power-on, 1 external, 2 brown-out, 3 watchdog.
    baud_div100 : int
        UART baud rate / 100.
    """

    TYPE: ClassVar[int] = FrameType.INFO
    _PAYLOAD: ClassVar[struct.Struct] = struct.Struct("<BBHHHHBBBBH")

    chip_id: int = 0
    flags: int = 0
    rate_hz: int = 0
    acc_lsb_per_g: int = 0
    gyr_lsb_per_dps_x10: int = 0
    mag_lsb_per_ut_x100: int = 0
    fw_major: int = 0
    fw_minor: int = 0
    fw_patch: int = 0
    reset_cause: int = 0
    baud_div100: int = 0

    def _fields(self) -> tuple:
        return (
            self.chip_id,
            self.flags,
            self.rate_hz,
            self.acc_lsb_per_g,
            self.gyr_lsb_per_dps_x10,
            self.mag_lsb_per_ut_x100,
            self.fw_major,
            self.fw_minor,
            self.fw_patch,
            self.reset_cause,
            self.baud_div100,
        )

    @classmethod
    def from_payload(cls, seq, t_us, payload):
        (chip_id, flags, rate_hz, acc, gyr, mag, fw_major, fw_minor, fw_patch, reset_cause, baud) = (
            cls._PAYLOAD.unpack(payload)
        )
        return cls(
            seq=seq,
            t_us=t_us,
            chip_id=chip_id,
            flags=flags,
            rate_hz=rate_hz,
            acc_lsb_per_g=acc,
            gyr_lsb_per_dps_x10=gyr,
            mag_lsb_per_ut_x100=mag,
            fw_major=fw_major,
            fw_minor=fw_minor,
            fw_patch=fw_patch,
            reset_cause=reset_cause,
            baud_div100=baud,
        )


STATUS_SERVOS_PARKED = 0x01
STATUS_TWI_RECOVERED = 0x02
STATUS_SENSOR_FAULT = 0x04


@dataclass(frozen=True, kw_only=True, slots=True)
class Status(Frame):
    """Device error and drop counters, sent once per second and on ``REQUEST_STATUS``.

    Attributes
    ----------
    twi_errors, tx_overruns, dropped_samples, rx_errors : int
        Running counters since boot (u32).
    servo_us : tuple of 2 int
        Pulse width now on each output, µs (0 = off).
    flags : int
        Bit 0 servos parked by host-silence timeout, bit 1 TWI bus recovered since the last
        status, bit 2 sensor fault.
    twi_recoveries : int
        Bus recoveries since boot, saturating at 255.
    """

    TYPE: ClassVar[int] = FrameType.STATUS
    _PAYLOAD: ClassVar[struct.Struct] = struct.Struct("<IIIIHHBB")

    twi_errors: int = 0
    tx_overruns: int = 0
    dropped_samples: int = 0
    rx_errors: int = 0
    servo_us: tuple[int, int] = (0, 0)
    flags: int = 0
    twi_recoveries: int = 0

    def _fields(self) -> tuple:
        return (
            self.twi_errors,
            self.tx_overruns,
            self.dropped_samples,
            self.rx_errors,
            *self.servo_us,
            self.flags,
            self.twi_recoveries,
        )

    @classmethod
    def from_payload(cls, seq, t_us, payload):
        v = cls._PAYLOAD.unpack(payload)
        return cls(
            seq=seq,
            t_us=t_us,
            twi_errors=v[0],
            tx_overruns=v[1],
            dropped_samples=v[2],
            rx_errors=v[3],
            servo_us=v[4:6],
            flags=v[6],
            twi_recoveries=v[7],
        )


@dataclass(frozen=True, kw_only=True, slots=True)
class Ack(Frame):
    """Device's answer to a host command, echoing the command's type and ``seq``.

    Attributes
    ----------
    cmd_type : int
        Type byte of the acknowledged command.
    result : int
        An :class:`AckResult` code.
    cmd_seq : int
        ``seq`` of the acknowledged command.
    """

    TYPE: ClassVar[int] = FrameType.ACK
    _PAYLOAD: ClassVar[struct.Struct] = struct.Struct("<BBH")

    cmd_type: int = 0
    result: int = 0
    cmd_seq: int = 0

    def _fields(self) -> tuple:
        return (self.cmd_type, self.result, self.cmd_seq)

    @classmethod
    def from_payload(cls, seq, t_us, payload):
        cmd_type, result, cmd_seq = cls._PAYLOAD.unpack(payload)
        return cls(seq=seq, t_us=t_us, cmd_type=cmd_type, result=result, cmd_seq=cmd_seq)


@dataclass(frozen=True, kw_only=True, slots=True)
class SetRate(Frame):
    """Host command: set the sample rate (Hz); answered by ACK then INFO."""

    TYPE: ClassVar[int] = FrameType.SET_RATE
    _PAYLOAD: ClassVar[struct.Struct] = struct.Struct("<H")

    rate_hz: int = 0

    def _fields(self) -> tuple:
        return (self.rate_hz,)

    @classmethod
    def from_payload(cls, seq, t_us, payload):
        return cls(seq=seq, t_us=t_us, rate_hz=cls._PAYLOAD.unpack(payload)[0])


@dataclass(frozen=True, kw_only=True, slots=True)
class RequestInfo(Frame):
    """Host command: send INFO; answered by ACK then INFO."""

    TYPE: ClassVar[int] = FrameType.REQUEST_INFO


@dataclass(frozen=True, kw_only=True, slots=True)
class SetServos(Frame):
    """Host command: servo pulse widths in µs, one per output (0 = off); answered by ACK."""

    TYPE: ClassVar[int] = FrameType.SET_SERVOS
    _PAYLOAD: ClassVar[struct.Struct] = struct.Struct("<HH")

    pulse_us: tuple[int, int] = (0, 0)

    def _fields(self) -> tuple:
        return tuple(self.pulse_us)

    @classmethod
    def from_payload(cls, seq, t_us, payload):
        return cls(seq=seq, t_us=t_us, pulse_us=cls._PAYLOAD.unpack(payload))


@dataclass(frozen=True, kw_only=True, slots=True)
class RequestStatus(Frame):
    """Host command: send STATUS; answered by ACK then STATUS."""

    TYPE: ClassVar[int] = FrameType.REQUEST_STATUS


@dataclass(frozen=True, kw_only=True, slots=True)
class UnknownFrame(Frame):
    """A frame with valid framing, CRC and magic but a type this version does not know.

    Attributes
    ----------
    frame_type : int
        The type byte.
    data : bytes
        The raw payload.
    """

    frame_type: int = 0
    data: bytes = b""

    @property
    def type(self) -> int:
        return self.frame_type

    def payload(self) -> bytes:
        return bytes(self.data)


#: type byte -> frame class, for every type this version knows.
FRAME_CLASSES: dict[int, type[Frame]] = {
    cls.TYPE: cls
    for cls in (Sample6, Sample9, Info, Status, Ack, SetRate, RequestInfo, SetServos, RequestStatus)
}


# --------------------------------------------------------------------------- one frame


def encode_body(frame_type: int, seq: int, t_us: int, payload: bytes = b"") -> bytes:
    """Header + payload + CRC (the bytes COBS encodes).

    Parameters
    ----------
    frame_type : int
        Type byte, 0 … 255.
    seq : int
        Sequence number; reduced modulo 65536.
    t_us : int
        Microsecond clock; reduced modulo 2³².
    payload : bytes
        At most :data:`MAX_PAYLOAD` bytes.

    Returns
    -------
    bytes
        The frame body, ``10 + len(payload)`` bytes.
    """
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds the protocol's {MAX_PAYLOAD}-byte maximum")
    head = HEADER.pack(MAGIC, frame_type, seq & 0xFFFF, t_us & 0xFFFFFFFF) + bytes(payload)
    return head + crc16_ccitt_false(head).to_bytes(2, "little")


def encode_raw(frame_type: int, seq: int, t_us: int, payload: bytes = b"") -> bytes:
    """Wire bytes (COBS-encoded body plus the 0x00 delimiter) of a frame given by fields.

    Parameters are those of :func:`encode_body`.
    """
    return cobs_encode(encode_body(frame_type, seq, t_us, payload)) + b"\x00"


def encode_frame(frame: Frame) -> bytes:
    """Wire bytes of ``frame``, including the trailing 0x00 delimiter."""
    return encode_raw(frame.type, frame.seq, frame.t_us, frame.payload())


def parse_body(body: bytes) -> Frame:
    """Check and parse a decoded body (header + payload + CRC).

    Raises
    ------
    FrameError
        kind ``short``, ``crc``, ``magic`` or ``length`` (checked in that order).
    """
    n = len(body)
    if n < MIN_BODY:
        raise FrameError("short", f"body of {n} bytes is under the {MIN_BODY}-byte minimum")
    got = body[-2] | (body[-1] << 8)
    want = crc16_ccitt_false(body[:-2])
    if got != want:
        raise FrameError("crc", f"CRC 0x{got:04x} in frame, 0x{want:04x} computed over {n - 2} bytes")
    magic, frame_type, seq, t_us = HEADER.unpack_from(body)
    if magic != MAGIC:
        raise FrameError("magic", f"magic byte 0x{magic:02x}, expected 0x{MAGIC:02x}", frame_type, seq)
    payload = body[HEADER_SIZE:-2]
    cls = FRAME_CLASSES.get(frame_type)
    if cls is None:
        if len(payload) > MAX_PAYLOAD:
            raise FrameError(
                "length",
                f"unknown type 0x{frame_type:02x} with a {len(payload)}-byte payload (max {MAX_PAYLOAD})",
                frame_type,
                seq,
            )
        return UnknownFrame(seq=seq, t_us=t_us, frame_type=frame_type, data=bytes(payload))
    if len(payload) != cls.payload_size():
        raise FrameError(
            "length",
            f"type 0x{frame_type:02x} ({cls.__name__}) needs a "
            f"{cls.payload_size()}-byte payload, got {len(payload)}",
            frame_type,
            seq,
        )
    return cls.from_payload(seq, t_us, payload)


def decode_frame(wire: bytes | bytearray | memoryview) -> Frame:
    """Decode one wire frame (its trailing 0x00 optional).

    Parameters
    ----------
    wire : bytes-like
        COBS-encoded bytes of exactly one frame.

    Returns
    -------
    Frame
        The typed frame.

    Raises
    ------
    FrameError
        With ``kind`` one of :data:`ERROR_KINDS`.
    """
    wire = bytes(wire)
    if wire.endswith(b"\x00"):
        wire = wire[:-1]
    if len(wire) > MAX_WIRE_BEFORE_DELIMITER:
        raise FrameError(
            "long", f"{len(wire)} bytes before the delimiter, over the {MAX_WIRE_BEFORE_DELIMITER}-byte limit"
        )
    try:
        body = cobs_decode(wire)
    except COBSDecodeError as exc:
        raise FrameError("cobs", str(exc)) from None
    return parse_body(body)


# --------------------------------------------------------------------------- commands


def build_set_rate(seq: int, rate_hz: int) -> bytes:
    """Wire bytes of ``SET_RATE`` (rate in Hz, 1 … 65535)."""
    return encode_frame(SetRate(seq=seq, rate_hz=rate_hz))


def build_request_info(seq: int) -> bytes:
    """Wire bytes of ``REQUEST_INFO``."""
    return encode_frame(RequestInfo(seq=seq))


def build_set_servos(seq: int, pulse0_us: int, pulse1_us: int) -> bytes:
    """Wire bytes of ``SET_SERVOS`` (pulse widths in µs, 0 turns an output off)."""
    return encode_frame(SetServos(seq=seq, pulse_us=(pulse0_us, pulse1_us)))


def build_request_status(seq: int) -> bytes:
    """Wire bytes of ``REQUEST_STATUS``."""
    return encode_frame(RequestStatus(seq=seq))


# --------------------------------------------------------------------------- stream


@dataclass
class DecoderCounters:
    """What a :class:`FrameDecoder` has seen since it was made.

    Attributes
    ----------
    frames : int
        Valid frames returned.
    bytes : int
        Bytes fed.
    crc, cobs, short, magic, length, long : int
        Frames rejected, by error kind.
    unknown_type : int
        Valid frames of a type this version does not know (returned as UnknownFrame).
    skipped_bytes : int
        Bytes discarded while (re)synchronising, before the first delimiter.
    seq_gaps : int
        Times the sender's ``seq`` skipped ahead.
    lost : int
        Frames missing according to ``seq`` (sum of the gap sizes).
    resets : int
        Sender resets detected (boot INFO with seq 0, or the clock running backwards).
    """

    frames: int = 0
    bytes: int = 0
    crc: int = 0
    cobs: int = 0
    short: int = 0
    magic: int = 0
    length: int = 0
    long: int = 0
    unknown_type: int = 0
    skipped_bytes: int = 0
    seq_gaps: int = 0
    lost: int = 0
    resets: int = 0

    @property
    def rejected(self) -> int:
        """Frames rejected, all kinds together."""
        return self.crc + self.cobs + self.short + self.magic + self.length + self.long


class Received(NamedTuple):
    """One frame out of :meth:`FrameDecoder.feed_detailed`.

    Attributes
    ----------
    frame : Frame
        The decoded frame.
    lost : int
        Frames missing just before this one according to ``seq`` (0 normally).
    reset : bool
        True when this frame is the first after a sender reset (its clock and ``seq``
        restarted); ``lost`` is 0 then.
    """

    frame: Frame
    lost: int
    reset: bool


#: A device clock step backwards larger than this (µs) means the device rebooted. Small
#: back-steps are legitimate: a STATUS stamped at send time may precede a sample stamped
#: earlier at data-ready.
RESET_BACKSTEP_US = 10_000


class FrameDecoder:
    """Streaming decoder: bytes in any chunking → frames, never raising on bad input.

    Parameters
    ----------
    synced : bool
        True when the stream starts at a frame boundary (a file, a test vector). False
        discards everything up to the first 0x00 silently (counted in ``skipped_bytes``),
        as after opening a port mid-stream.
    on_error : callable or None
        Called with each :class:`FrameError` as it is counted (a device uses it to
        acknowledge a command of the wrong length).

    Notes
    -----
    A frame longer than :data:`MAX_WIRE_BEFORE_DELIMITER` bytes is dropped as ``long`` as
    soon as it passes the limit, and everything up to the next 0x00 is discarded with it,
    so memory stays bounded on a stream with no delimiters. Empty frames (0x00 0x00) are
    idle fill, not errors.
    """

    def __init__(self, synced: bool = True, on_error: Callable[[FrameError], None] | None = None) -> None:
        self.counters = DecoderCounters()
        self.on_error = on_error
        self.last_error: FrameError | None = None
        self._buf = bytearray()
        self._synced = synced
        self._overlong = False
        self._next_seq: int | None = None
        self._last_t_us: int | None = None

    def resync(self) -> None:
        """Forget any partial frame and skip to the next delimiter (after a port (re)open)."""
        self._buf.clear()
        self._overlong = False
        self._synced = False

    def forget_sender(self) -> None:
        """Forget the sender's last ``seq`` and clock (the next frame counts no gap)."""
        self._next_seq = None
        self._last_t_us = None

    def feed(self, data: bytes | bytearray | memoryview) -> list[Frame]:
        """Decode what ``data`` completes; returns the valid frames, oldest first."""
        return [r.frame for r in self.feed_detailed(data)]

    def feed_detailed(self, data: bytes | bytearray | memoryview) -> list[Received]:
        """As :meth:`feed`, with each frame's ``seq`` gap and reset flag."""
        data = bytes(data)
        c = self.counters
        c.bytes += len(data)
        out: list[Received] = []
        pos = 0
        n = len(data)
        while pos < n:
            end = data.find(b"\x00", pos)
            chunk_end = n if end < 0 else end
            if not self._synced:
                c.skipped_bytes += chunk_end - pos
                if end < 0:
                    break
                self._synced = True
                pos = end + 1
                continue
            if self._overlong:
                if end < 0:
                    break
                self._overlong = False
                pos = end + 1
                continue
            self._buf += data[pos:chunk_end]
            if len(self._buf) > MAX_WIRE_BEFORE_DELIMITER:
                self._reject(
                    FrameError("long", f"more than {MAX_WIRE_BEFORE_DELIMITER} bytes before a delimiter")
                )
                self._buf.clear()
                self._overlong = end < 0
                if end < 0:
                    break
                pos = end + 1
                continue
            if end < 0:
                break
            pos = end + 1
            if not self._buf:
                continue
            wire = bytes(self._buf)
            self._buf.clear()
            try:
                frame = decode_frame(wire)
            except FrameError as exc:
                self._reject(exc)
                continue
            out.append(self._track(frame))
        return out

    def _reject(self, exc: FrameError) -> None:
        self.last_error = exc
        setattr(self.counters, exc.kind, getattr(self.counters, exc.kind) + 1)
        if self.on_error is not None:
            self.on_error(exc)

    def _track(self, frame: Frame) -> Received:
        c = self.counters
        c.frames += 1
        if isinstance(frame, UnknownFrame):
            c.unknown_type += 1
        reset = False
        if self._last_t_us is not None and frame.t_us != 0:
            back = (self._last_t_us - frame.t_us) & 0xFFFFFFFF
            if RESET_BACKSTEP_US < back < 0x80000000:
                reset = True
        if self._next_seq is not None and frame.seq == 0 and self._next_seq != 0 and isinstance(frame, Info):
            # The device's counter starts at 0 at boot, and the boot INFO is its first frame.
            reset = True
        lost = 0
        if reset:
            c.resets += 1
        elif self._next_seq is not None:
            lost = (frame.seq - self._next_seq) & 0xFFFF
            if lost >= 0x8000:
                # seq went backwards without a reset sign: a duplicate or a reset we
                # could not recognise; not a loss.
                lost = 0
            if lost:
                c.seq_gaps += 1
                c.lost += lost
        self._next_seq = (frame.seq + 1) & 0xFFFF
        if frame.t_us != 0:
            self._last_t_us = frame.t_us
        return Received(frame, lost, reset)
