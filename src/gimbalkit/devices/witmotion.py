"""WitMotion serial IMUs (WT901, HWT901B, JY901 ...): 11-byte 0x55 packets.

Packet: ``0x55, type, 4 × int16 little-endian, checksum`` where the checksum is the low byte
of the sum of the first 10 bytes. Types and scales (WitMotion WT901 manual):

========  ==============  =======================================================
type      content         scale
========  ==============  =======================================================
0x51      acceleration    /32768 · 16 g; 4th word temperature /100 °C
0x52      angular rate    /32768 · 2000 °/s
0x53      angle           roll, pitch, yaw /32768 · 180°
0x54      magnetic field  raw counts; µT per count depends on the model (not in our
                          reference), so it is a parameter here
0x59      quaternion      q0 q1 q2 q3 /32768
========  ==============  =======================================================

The device sends one group of packets per output period, in a fixed order. WitMotion has
no device timestamps here, so a sample's time is the host time at which its group was
completed (``receive`` times, jitter included).
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gimbalkit.devices.registry import Scheme, register_scheme
from gimbalkit.devices.sample import Sample
from gimbalkit.devices.serial_port import SerialStreamSource, port_target
from gimbalkit.devices.uri import Param, flag, integer, number

HEADER = 0x55
PACKET_SIZE = 11
ACC, GYR, ANGLE, MAG, QUAT = 0x51, 0x52, 0x53, 0x54, 0x59
#: Packet types a WitMotion device may send (0x50 time … 0x5A GPS accuracy).
KNOWN_TYPES = frozenset(range(0x50, 0x5B))
STANDARD_GRAVITY = 9.80665
DEG = math.pi / 180.0
_WORDS = struct.Struct("<4h")


@dataclass(frozen=True)
class WitPacket:
    """One checked WitMotion packet.

    Attributes
    ----------
    kind : int
        Packet type, 0x50 … 0x5A.
    words : tuple of 4 int
        The four signed 16-bit values.
    """

    kind: int
    words: tuple[int, int, int, int]


def checksum(data: bytes | bytearray) -> int:
    """Low byte of the sum of ``data`` (the first 10 bytes of a packet)."""
    return sum(data) & 0xFF


def encode_packet(kind: int, words: tuple[int, int, int, int]) -> bytes:
    """The 11 bytes of a packet of type ``kind`` carrying four int16 ``words``."""
    body = bytes([HEADER, kind]) + _WORDS.pack(*words)
    return body + bytes([checksum(body)])


def acc_from_words(words) -> np.ndarray:
    """Acceleration packet words → specific force, m/s² (±16 g full scale)."""
    s = 16.0 * STANDARD_GRAVITY / 32768.0
    return np.array((words[0] * s, words[1] * s, words[2] * s))


def gyr_from_words(words) -> np.ndarray:
    """Angular-rate packet words → rad/s (±2000 °/s full scale)."""
    s = 2000.0 * DEG / 32768.0
    return np.array((words[0] * s, words[1] * s, words[2] * s))


def angle_from_words(words) -> np.ndarray:
    """Angle packet words → roll, pitch, yaw, rad (±180° full scale)."""
    s = 180.0 * DEG / 32768.0
    return np.array((words[0] * s, words[1] * s, words[2] * s))


def quat_from_words(words) -> np.ndarray:
    """Quaternion packet words → [w, x, y, z], normalised (each word /32768)."""
    q = np.array(words, dtype=float) / 32768.0
    n = math.sqrt(float(q @ q))
    return q / n if n > 0 else q


@dataclass
class WitCounters:
    """What a :class:`WitDecoder` has seen.

    Attributes
    ----------
    packets : int
        Valid packets.
    checksum_errors : int
        Packets with a 0x55 header and a known type whose checksum failed.
    skipped_bytes : int
        Bytes discarded while hunting for the next header.
    """

    packets: int = 0
    checksum_errors: int = 0
    skipped_bytes: int = 0


class WitDecoder:
    """Streaming WitMotion packet decoder that never raises on bad bytes.

    There is no delimiter: a packet is a 0x55 header, a known type byte and a correct
    checksum. After a bad checksum the decoder first tries the position one packet on
    (a single damaged packet in an aligned stream), and otherwise hunts byte by byte for
    the next header; a damaged packet is counted once, however many false headers its
    bytes contain.
    """

    def __init__(self) -> None:
        self.counters = WitCounters()
        self._buf = bytearray()
        self._quiet = 0  # failures starting before this index belong to one counted error

    def reset(self) -> None:
        """Drop any partial packet (after reopening the port)."""
        self._buf.clear()
        self._quiet = 0

    def _valid_at(self, j: int) -> bool:
        b = self._buf
        return b[j] == HEADER and b[j + 1] in KNOWN_TYPES and checksum(b[j : j + 10]) == b[j + 10]

    def feed(self, data: bytes | bytearray | memoryview) -> list[WitPacket]:
        """Decode the packets ``data`` completes, oldest first."""
        buf = self._buf
        buf += data
        out: list[WitPacket] = []
        c = self.counters
        i = 0
        n = len(buf)
        while n - i >= PACKET_SIZE:
            if buf[i] != HEADER or buf[i + 1] not in KNOWN_TYPES:
                j = buf.find(HEADER, i + 1)
                j = n if j < 0 else j
                c.skipped_bytes += j - i
                i = j
                continue
            if checksum(buf[i : i + 10]) == buf[i + 10]:
                out.append(WitPacket(buf[i + 1], _WORDS.unpack_from(buf, i + 2)))
                c.packets += 1
                i += PACKET_SIZE
                continue
            if n - i < 2 * PACKET_SIZE:
                break  # decide once the next packet is here
            if i >= self._quiet:
                c.checksum_errors += 1
            if self._valid_at(i + PACKET_SIZE):
                c.skipped_bytes += PACKET_SIZE
                i += PACKET_SIZE
            else:
                self._quiet = max(self._quiet, i + PACKET_SIZE)
                c.skipped_bytes += 1
                i += 1
        del buf[:i]
        self._quiet = max(0, self._quiet - i)
        return out


class WitAssembler:
    """Group WitMotion packets into samples: one sample per output period.

    A group needs acceleration (0x51) and angular rate (0x52); magnetometer (0x54, with
    ``mag_ut_per_lsb`` given), angle (0x53) and quaternion (0x59) are added when present.
    The group ends when a type seen in it comes again; from then on the type that closed
    the first group is known to be the last of each period, so later samples are
    emitted as soon as it arrives rather than one packet late.

    Parameters
    ----------
    mag_ut_per_lsb : float or None
        µT per magnetometer count; None leaves ``Sample.mag`` unset.
    """

    def __init__(self, mag_ut_per_lsb: float | None = None) -> None:
        self.mag_ut_per_lsb = mag_ut_per_lsb
        self._group: dict[int, tuple] = {}
        self._last_kind: int | None = None
        self._closer: int | None = None
        #: The last angle (rad, roll/pitch/yaw) and quaternion the device reported.
        self.angle: np.ndarray | None = None
        self.quaternion: np.ndarray | None = None
        #: Groups that lacked acceleration or angular rate (a packet was lost).
        self.incomplete = 0

    def add(self, packet: WitPacket, t: float) -> Sample | None:
        """Add one packet received at host time ``t`` (s); returns a finished sample."""
        out = None
        if packet.kind in self._group:
            if self._closer is None:
                self._closer = self._last_kind
            out = self._finish(t)
        self._group[packet.kind] = packet.words
        self._last_kind = packet.kind
        if packet.kind == self._closer:
            done = self._finish(t)
            out = out or done
        return out

    def _finish(self, t: float) -> Sample | None:
        g, self._group = self._group, {}
        if not g:
            return None
        if ANGLE in g:
            self.angle = angle_from_words(g[ANGLE])
        if QUAT in g:
            self.quaternion = quat_from_words(g[QUAT])
        if ACC not in g or GYR not in g:
            self.incomplete += 1
            return None
        mag = None
        if MAG in g and self.mag_ut_per_lsb is not None:
            mag = np.array(g[MAG][:3], dtype=float) * self.mag_ut_per_lsb
        return Sample(
            t=t, gyr=gyr_from_words(g[GYR]), acc=acc_from_words(g[ACC]), mag=mag, temp=g[ACC][3] / 100.0
        )


class WitSource(SerialStreamSource):
    """A WitMotion IMU on a serial port as a :class:`~gimbalkit.devices.source.Source`.

    The serial stream, reconnect and read machinery is
    :class:`~gimbalkit.devices.serial_port.SerialStreamSource`'s; this class decodes and
    groups the packets.

    Parameters
    ----------
    port : str
        Serial device path.
    baud : int
        9600 (factory default of many modules), 115200 or 921600.
    mag_ut_per_lsb : float or None
        µT per magnetometer count of your model; None reports no magnetometer.
    rate_hz : float
        Output rate configured on the module, for :attr:`info` (0 = unknown).
    reconnect : bool
        Reopen a vanished port (True) or raise OSError (False).
    reconnect_interval : float
        Seconds between reopen attempts.
    serial_factory : callable or None
        ``factory(port, baud)`` returning an open pyserial-like object with timeout 0.
    clock : callable
        Host clock, seconds.

    Notes
    -----
    Counters: ``frames`` valid packets, ``crc_errors`` checksum failures, ``dropped``
    groups missing their acceleration or rate packet, ``bus_errors`` serial exceptions,
    ``reconnects`` reopened ports.
    """

    ERROR = OSError
    DEVICE = "WitMotion"
    #: A port lost again soon after a reopen is retried ``reconnect_interval`` after
    #: that reopen, not at once.
    RECONNECT_AT_ONCE = False

    def __init__(
        self,
        port: str,
        baud: int = 115200,
        *,
        mag_ut_per_lsb: float | None = None,
        rate_hz: float = 0.0,
        reconnect: bool = True,
        reconnect_interval: float = 0.2,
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
        self.decoder = WitDecoder()
        self.assembler = WitAssembler(mag_ut_per_lsb)
        self.info.chip = "WitMotion"
        self.info.rate_hz = float(rate_hz)
        self.info.ranges = {"gyr": 2000.0 * DEG, "acc": 16.0 * STANDARD_GRAVITY}
        self.info.extra = {"port": port, "baud": self.baud}

    def _connect(self) -> None:
        ser = self._factory(self.port, self.baud)
        ser.reset_input_buffer()
        self._ser = ser
        self.decoder.reset()

    def _on_bytes(self, data: bytes, host_t: float) -> None:
        for packet in self.decoder.feed(data):
            sample = self.assembler.add(packet, host_t)
            if sample is not None:
                self._pending.append(sample)
        self.counters.frames = self.decoder.counters.packets
        self.counters.crc_errors = self.decoder.counters.checksum_errors
        self.counters.dropped = self.assembler.incomplete


register_scheme(
    Scheme(
        "wit",
        "source",
        WitSource,
        port_target("wit", "baud=115200"),
        {
            "baud": Param(integer),
            "mag_scale": Param(number, "mag_ut_per_lsb"),
            "rate": Param(number, "rate_hz"),
            "reconnect": Param(flag),
        },
        inject=("serial_factory", "clock"),
    )
)
