"""PCA9685 16-channel PWM driver over smbus2, and hobby servos on it as a JointSink.

Facts used (PCA9685 datasheet rev. 4):

- address 0x40; MODE1 0x00 (RESTART 0x80, AI 0x20, SLEEP 0x10), MODE2 0x01 (OUTDRV 0x04,
  totem-pole outputs for servo signal lines); channel n at LEDn_ON_L = 0x06 + 4n, ON_H,
  OFF_L, OFF_H, bit 4 of OFF_H = full off; ALL_LED_OFF_H 0xFD; PRE_SCALE 0xFE;
- prescale = round(osc / (4096 · f)) − 1 (121 for 50 Hz at 25 MHz), valid 3-255;
  PRE_SCALE is writable only while SLEEP is set; then clear SLEEP, wait ≥ 500 µs for the
  oscillator, and set RESTART | AI;
- the internal oscillator differs from 25 MHz by a few percent per chip: it is a
  calibration value here (measure the 50 Hz period with a scope, osc = 25 MHz · f_set / f_measured);
- counts = µs · f · 4096 / 10⁶, with f the frequency the chip really runs at (from the
  prescale actually written): 1000/1500/2000 µs → 205/307/410 counts at 50 Hz.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from gimbalkit.devices.i2c.device import RetryingDevice, RetryPolicy
from gimbalkit.devices.i2c.registers import RegisterAccessor, UInt8
from gimbalkit.devices.registry import Scheme, register_scheme
from gimbalkit.devices.servo_pulse import PulseCalibration, joint_limits_within
from gimbalkit.devices.sink import JointLimits, JointSink
from gimbalkit.devices.uri import Param, degrees, integer, listed, number, per_item, word
from gimbalkit.errors import ConfigError

#: The retry policy a PCA9685 uses unless told otherwise (frozen, so one instance serves all).
DEFAULT_RETRY = RetryPolicy()

MODE1_RESTART, MODE1_AI, MODE1_SLEEP = 0x80, 0x20, 0x10
MODE2_OUTDRV = 0x04
LED0_ON_L = 0x06
FULL_BIT = 0x10
NOMINAL_OSC_HZ = 25e6
PRESCALE_MIN, PRESCALE_MAX = 3, 255
WAKE_WAIT_S = 500e-6


def prescale_for(frequency_hz: float, osc_hz: float = NOMINAL_OSC_HZ) -> int:
    """PRE_SCALE value for a PWM frequency: round(osc / (4096 f)) − 1.

    Raises ValueError when the result is outside 3-255 (about 24-1526 Hz at 25 MHz).
    """
    if not frequency_hz > 0:
        raise ValueError(f"PCA9685 frequency must be > 0 Hz, got {frequency_hz}")
    value = round(osc_hz / (4096.0 * frequency_hz)) - 1
    if not PRESCALE_MIN <= value <= PRESCALE_MAX:
        lo = osc_hz / (4096.0 * (PRESCALE_MAX + 1))
        hi = osc_hz / (4096.0 * (PRESCALE_MIN + 1))
        raise ValueError(
            f"PCA9685 frequency {frequency_hz} Hz needs prescale {value}, outside "
            f"{PRESCALE_MIN}-{PRESCALE_MAX} ({lo:.0f}-{hi:.0f} Hz at "
            f"{osc_hz / 1e6:g} MHz)"
        )
    return value


def pulse_counts(pulse_us: float, frequency_hz: float) -> int:
    """Counts (of 4096 per period) for a pulse width: round(µs · f · 4096 / 10⁶)."""
    return int(round(pulse_us * frequency_hz * 4096.0 / 1e6))


class PCA9685(RetryingDevice):
    """PCA9685 driver.

    Parameters
    ----------
    bus : smbus2.SMBus-like
        The injected bus.
    address : int
        7-bit address (default 0x40).
    oscillator_hz : float
        Calibrated oscillator frequency of this chip, Hz (nominal 25 MHz).
    sleep : callable
        ``sleep(seconds)``.
    retry : RetryPolicy
        Transient bus errors are retried; after repeated failures the chip is re-initialised
        (it may have lost power: it then wakes asleep with every output off) and the last
        pulses are written again.
    """

    chip = "PCA9685"

    mode1 = UInt8(0x00)
    mode2 = UInt8(0x01)
    pre_scale = UInt8(0xFE)
    all_led_off_h = UInt8(0xFD)

    def __init__(
        self,
        bus,
        address: int = 0x40,
        *,
        oscillator_hz: float = NOMINAL_OSC_HZ,
        sleep: Callable[[float], None] = time.sleep,
        retry: RetryPolicy = DEFAULT_RETRY,
        bus_label: str | None = None,
    ) -> None:
        if not oscillator_hz > 0:
            raise ValueError(f"PCA9685 oscillator_hz must be > 0, got {oscillator_hz}")
        self.address = address
        self.regs = RegisterAccessor(bus, address)
        self.oscillator_hz = float(oscillator_hz)
        self.sleep = sleep
        self.retry = retry
        self.bus_label = bus_label
        self._init_counters()
        self._frequency = 50.0
        self.prescale: int | None = None
        self._pulses: dict[int, list[int]] = {}  # channel -> 4 register bytes last sent

    @property
    def frequency_hz(self) -> float:
        """The PWM frequency the chip runs at (osc / (4096 · (prescale + 1))), Hz."""
        if self.prescale is None:
            raise RuntimeError("PCA9685 frequency is unknown before begin()")
        return self.oscillator_hz / (4096.0 * (self.prescale + 1))

    def begin(self, frequency_hz: float = 50.0) -> PCA9685:
        """Initialise: outputs off, totem-pole outputs, PWM frequency, running."""
        self._frequency = frequency_hz
        prescale_for(frequency_hz, self.oscillator_hz)  # validate before any write
        self._retrying(self._bring_up, "init", recover=False)
        return self

    def _bring_up(self) -> None:
        self.mode1 = MODE1_AI | MODE1_SLEEP  # asleep: oscillator off, PRE_SCALE writable
        self.all_led_off_h = FULL_BIT  # every output full off
        self.mode2 = MODE2_OUTDRV
        self._set_prescale(prescale_for(self._frequency, self.oscillator_hz))
        for channel, data in self._pulses.items():  # after a re-init: restore outputs
            self.regs.write(LED0_ON_L + 4 * channel, bytes(data))

    def _set_prescale(self, value: int) -> None:
        self.mode1 = MODE1_AI | MODE1_SLEEP
        self.pre_scale = value
        self.mode1 = MODE1_AI  # wake
        self.sleep(WAKE_WAIT_S)  # oscillator needs 500 µs
        self.mode1 = MODE1_RESTART | MODE1_AI
        self.prescale = value

    def set_frequency(self, frequency_hz: float) -> None:
        """Change the PWM frequency (the chip sleeps for a moment; outputs resume)."""
        value = prescale_for(frequency_hz, self.oscillator_hz)
        self._frequency = frequency_hz
        self._retrying(lambda: self._set_prescale(value), "set frequency", recover=True)

    def counts_for(self, pulse_us: float) -> int:
        """Counts for a pulse width at the running frequency; ValueError if it cannot fit."""
        counts = pulse_counts(pulse_us, self.frequency_hz)
        if not 0 < counts < 4096:
            raise ValueError(
                f"PCA9685 pulse {pulse_us} µs is {counts} counts, outside 1-4095 "
                f"at {self.frequency_hz:.2f} Hz"
            )
        return counts

    def set_pulse_us(self, channel: int, pulse_us: float) -> int:
        """Output a pulse of ``pulse_us`` µs each period on ``channel``; returns the counts."""
        counts = self.counts_for(pulse_us)
        self._write_channel(channel, [0, 0, counts & 0xFF, counts >> 8])
        return counts

    def set_off(self, channel: int) -> None:
        """Full off on ``channel`` (no pulses: a hobby servo goes limp)."""
        self._write_channel(channel, [0, 0, 0, FULL_BIT])

    def all_off(self) -> None:
        """Full off on every channel (one write to ALL_LED_OFF_H)."""

        def op():
            self.all_led_off_h = FULL_BIT

        self._retrying(op, "all off", recover=True)
        self._pulses = {ch: [0, 0, 0, FULL_BIT] for ch in self._pulses}

    def _write_channel(self, channel: int, data: list[int]) -> None:
        if not 0 <= channel < 16:
            raise ValueError(f"PCA9685 channel {channel} is not 0-15")
        self._retrying(
            lambda: self.regs.write(LED0_ON_L + 4 * channel, bytes(data)),
            f"channel {channel} write",
            recover=True,
        )
        self._pulses[channel] = data


@dataclass(frozen=True)
class ServoChannel(PulseCalibration):
    """One hobby servo on a PCA9685 channel: its pulse range and the angles at its ends.

    Attributes
    ----------
    channel : int
        PCA9685 output 0-15.
    min_pulse_us, max_pulse_us : float
        Pulse widths at the ends of the travel, µs (nominal 1000-2000; many servos take
        500-2500).
    angle_at_min_rad, angle_at_max_rad : float
        Joint angles at those pulses, rad; swap them for a servo mounted reversed.
    park_pulse_us : float or None
        Pulse held in the safe state; None switches the output off instead.
    """

    channel: int
    min_pulse_us: float = 1000.0
    max_pulse_us: float = 2000.0
    angle_at_min_rad: float = -math.pi / 2
    angle_at_max_rad: float = math.pi / 2
    park_pulse_us: float | None = None

    def __post_init__(self):
        if not 0 <= self.channel < 16:
            raise ValueError(f"servo channel {self.channel} is not 0-15")
        self._check_calibration(f"servo on channel {self.channel}")


class PCA9685Joints(JointSink):
    """Hobby servos on a PCA9685 as position-controlled joints.

    Parameters
    ----------
    pca : PCA9685
        The driver (its bus injected).
    servos : sequence of ServoChannel
        One per joint, in command order.
    names : sequence of str or None
        Joint names (default ``joint0``, ``joint1``, ...).
    limits : sequence of JointLimits or None
        Commanded-position limits, rad; default each servo's full angle range. Must lie
        inside that range.
    frequency_hz : float
        PWM frequency (50 Hz for analogue servos).
    close_bus : bool
        Close the bus on :meth:`close` (when the sink opened it).

    Notes
    -----
    Hobby servos cannot report their position: :meth:`read` returns the last command
    (NaN for joints never commanded).
    """

    def __init__(
        self,
        pca: PCA9685,
        servos: Sequence[ServoChannel],
        *,
        names: Sequence[str] | None = None,
        limits: Sequence[JointLimits] | None = None,
        frequency_hz: float = 50.0,
        close_bus: bool = False,
    ) -> None:
        self.pca = pca
        self.servos = tuple(servos)
        if not self.servos:
            raise ValueError("PCA9685Joints needs at least one servo")
        channels = [s.channel for s in self.servos]
        if len(set(channels)) != len(channels):
            raise ValueError(f"PCA9685Joints: channels {channels} repeat")
        self.names = (
            tuple(names) if names is not None else tuple(f"joint{i}" for i in range(len(self.servos)))
        )
        if len(self.names) != len(self.servos):
            raise ValueError(f"{len(self.names)} names for {len(self.servos)} servos")
        self.limits = joint_limits_within(self.names, self.servos, limits)
        self.frequency_hz = frequency_hz
        self._close_bus = close_bus
        self._last = np.full(len(self.servos), np.nan)
        self._open = False

    def open(self) -> PCA9685Joints:
        if not self._open:
            self.pca.begin(self.frequency_hz)
            self._open = True
        return self

    def pulses_for(self, positions_rad) -> list[float]:
        """Pulse widths, µs, for a command (after the limit check; nothing is sent)."""
        pos = self.check_limits(positions_rad)
        pulses = [s.pulse_for(float(p)) for s, p in zip(self.servos, pos)]
        for name, s, us in zip(self.names, self.servos, pulses):
            # Limits inside the calibrated range imply this; kept as a last guard.
            if not s.min_pulse_us - 1e-9 <= us <= s.max_pulse_us + 1e-9:
                raise ValueError(
                    f"joint {name!r}: pulse {us:.1f} µs outside {s.min_pulse_us}-{s.max_pulse_us} µs"
                )
        return pulses

    def write(self, positions_rad) -> None:
        """Command every joint, rad; limits are checked for all before anything is sent."""
        if not self._open:
            raise RuntimeError("PCA9685Joints.write() before open()")
        pos = self.check_limits(positions_rad)
        pulses = self.pulses_for(pos)
        for us in pulses:
            self.pca.counts_for(us)  # raises for an unrepresentable pulse, before any write
        for s, us in zip(self.servos, pulses):
            self.pca.set_pulse_us(s.channel, us)
        self._last = pos.copy()

    def read(self) -> np.ndarray:
        """The last commanded positions, rad (NaN where never commanded)."""
        return self._last.copy()

    def safe_state(self) -> None:
        """Park pulse where configured, output off elsewhere."""
        for i, s in enumerate(self.servos):
            if s.park_pulse_us is not None:
                self.pca.set_pulse_us(s.channel, s.park_pulse_us)
                self._last[i] = s.angle_for(s.park_pulse_us)
            else:
                self.pca.set_off(s.channel)
                self._last[i] = np.nan

    def close(self) -> None:
        if self._open:
            self._open = False
            try:
                self.safe_state()
            finally:
                if self._close_bus:
                    self.pca.regs.bus.close()


def pca9685_joints(
    bus_id: int | str = 1,
    address: int = 0x40,
    *,
    channels: Sequence[int] | None = None,
    names: Sequence[str] | None = None,
    limits: Sequence[JointLimits] | None = None,
    frequency_hz: float = 50.0,
    oscillator_hz: float = NOMINAL_OSC_HZ,
    min_us=1000.0,
    max_us=2000.0,
    travel=math.pi,
    park_us=None,
    bus=None,
    sleep: Callable[[float], None] = time.sleep,
) -> PCA9685Joints:
    """Build (unopened) hobby-servo joints on PCA9685 channels.

    Per-channel parameters take one value for every channel or one per channel.

    Parameters
    ----------
    bus_id : int or str
        Linux I2C bus number or device path (opened with smbus2 unless ``bus`` is given).
    address : int
        PCA9685 address, default 0x40.
    channels : sequence of int
        PCA9685 outputs, one per joint in command order (required).
    names : sequence of str, optional
        Joint names (default ``joint0``, ``joint1``, ...).
    limits : sequence of JointLimits, optional
        Commanded-position limits, rad (default each servo's full travel).
    frequency_hz : float
        PWM frequency, Hz.
    oscillator_hz : float
        The chip's calibrated oscillator, Hz.
    min_us, max_us : float or sequence of float
        Pulse range, µs.
    travel : float or sequence of float
        Total travel over that pulse range, rad, centred on 0.
    park_us : float, sequence of float or None
        Safe-state pulse, µs (None: output off).
    bus : smbus2.SMBus-like, optional
        An open bus to use (e.g. a ``FakeSMBus``); it is not closed with the joints.
    sleep : callable
        Sleep function (a virtual clock's in tests).

    Raises
    ------
    ConfigError
        No channels, or a per-channel list of the wrong length.
    """
    if not channels:
        raise ConfigError("channels=... is required, e.g. channels=0,1")
    channels = [int(c) for c in channels]
    n = len(channels)
    if names is not None and len(names) != n:
        raise ConfigError(f"names has {len(names)} entries for {n} channels")
    servos = [
        ServoChannel(ch, lo, hi, -t / 2, t / 2, p)
        for ch, lo, hi, t, p in zip(
            channels,
            per_item(min_us, n, "min_us"),
            per_item(max_us, n, "max_us"),
            per_item(travel, n, "range_deg"),
            per_item(park_us, n, "park_us"),
        )
    ]
    own_bus = bus is None
    if own_bus:
        from gimbalkit.devices.i2c.source import open_smbus

        bus = open_smbus(bus_id)
    pca = PCA9685(bus, address, oscillator_hz=oscillator_hz, sleep=sleep, bus_label=str(bus_id))
    return PCA9685Joints(
        pca, servos, names=names, limits=limits, frequency_hz=frequency_hz, close_bus=own_bus
    )


def _target(target: str) -> dict:
    """``BUS[@ADDR]`` -> bus_id and address."""
    bus_part, sep, addr_part = target.partition("@")
    bus_part = bus_part or "1"
    if not (bus_part.isdigit() or bus_part.startswith("/")):
        raise ValueError("pca9685 target must be BUS[@ADDR], e.g. pca9685:1@0x40?channels=0,1")
    try:
        address = int(addr_part, 0) if sep else 0x40
    except ValueError:
        raise ValueError(f"address {addr_part!r} is not a number like 0x40") from None
    return {"bus_id": int(bus_part) if bus_part.isdigit() else bus_part, "address": address}


register_scheme(
    Scheme(
        "pca9685",
        "sink",
        pca9685_joints,
        _target,
        {
            "channels": Param(listed(integer)),
            "names": Param(listed(word)),
            "freq": Param(number, "frequency_hz"),
            "osc": Param(number, "oscillator_hz"),
            "min_us": Param(listed(number)),
            "max_us": Param(listed(number)),
            "range_deg": Param(listed(degrees), "travel"),
            "park_us": Param(listed(number)),
        },
        inject=("bus", "sleep", "limits", "names"),
    )
)

__all__ = ["PCA9685", "PCA9685Joints", "ServoChannel", "pca9685_joints", "prescale_for", "pulse_counts"]
