"""Servo dynamics: the physics of Dynamixel smart servos and hobby servos, in simulated time.

Two families, both pure functions of their state stepped by :meth:`step` with an explicit
``dt`` (no clock, no threads), deterministic given a seed:

- :class:`DynamixelActuator` (XL430-W250, XM430-W350, AX-12A): the servo firmware's
  position loop, computed from the control table's gains as the ROBOTIS e-Manual gives
  them (X series "Position PID Gain" and "Feedforward 1st/2nd Gain": the output PWM is
  ``KPP·e + KPI·Σe + KPD·Δe + KFF1·v_d + KFF2·a_d`` with ``KPP = P/128``,
  ``KPI = I/65536``, ``KPD = D/16``, ``KFF1 = FF1/4``, ``KFF2 = FF2/4``, limited by PWM
  Limit; AX-12A: Compliance Margin/Slope and Punch), a DC motor on its torque–speed line
  at the supply voltage, the payload's inertia and the external torques on it, gear
  backlash and the encoder's resolution (the loop sees quantised positions).
- :class:`HobbyServo` (presets :data:`HOBBY_PARTS`: SG90, MG996R, a digital high-speed
  servo): a new pulse width takes effect at the next 20 ms frame, the amplifier ignores
  errors inside its deadband, drives the motor with a saturated proportional loop (full
  drive = the rated no-load speed, s/60°), and the gears have backlash.

Numbers come from the parts' datasheets and e-Manual pages, cited next to each; a few
that no datasheet gives (rotor inertia, backlash of the X series) are estimates and say
so. Angles are rad at the output shaft, rates rad/s, torques N·m, times s.

Model choices (the datasheets are silent on them):

- The X-series loop runs every :attr:`DynamixelPart.control_period` (1 ms); its
  derivative and feed-forward terms take the error difference per period and the
  profile's velocity (ticks per period) and acceleration (ticks per period²).
- Backlash is a play operator: the horn follows the gear train only once the train has
  taken up the play; the encoder (on the output shaft on X and AX) reads the horn.
- The motor is the linear DC-motor model: ``τ = τ_stall(V)·(u − ω/ω_0(V))`` with ``u``
  the PWM duty (−1..1) and ``τ_stall``, ``ω_0`` proportional to the supply voltage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: Standard gravity, m/s².
GRAVITY = 9.81
#: One kgf·cm in N·m (hobby-servo datasheets quote torque in kgf·cm).
KGF_CM = 0.0980665


def _rpm(x: float) -> float:
    return x * 2.0 * math.pi / 60.0


@dataclass(frozen=True)
class MotorLine:
    """A motor's torque–speed line at the output shaft, at a nominal voltage.

    Attributes
    ----------
    stall_torque : float
        N·m at ``voltage`` (speed 0, full duty).
    no_load_speed : float
        rad/s at ``voltage`` (torque 0, full duty).
    voltage : float
        The datasheet's voltage for both figures, V.
    """

    stall_torque: float
    no_load_speed: float
    voltage: float

    def at(self, volts: float) -> tuple[float, float]:
        """(stall torque N·m, no-load speed rad/s) at supply ``volts`` (both ∝ voltage)."""
        k = float(volts) / self.voltage
        return self.stall_torque * k, self.no_load_speed * k


@dataclass(frozen=True)
class Payload:
    """What a joint carries: a camera of given mass with its centre off the axis.

    Attributes
    ----------
    mass : float
        kg.
    offset : float
        Distance of the centre of mass from the joint axis, m.
    own_inertia : float
        Inertia about the centre of mass, kg·m² (default: a 40 mm cube of that mass).
    """

    mass: float = 0.0
    offset: float = 0.0
    own_inertia: float | None = None

    def __post_init__(self):
        if not (math.isfinite(self.mass) and self.mass >= 0):
            raise ValueError(f"payload mass must be >= 0 kg, got {self.mass!r}")
        if not (math.isfinite(self.offset) and self.offset >= 0):
            raise ValueError(f"payload offset must be >= 0 m, got {self.offset!r}")

    @property
    def inertia(self) -> float:
        """Inertia about the joint axis, kg·m² (parallel-axis theorem)."""
        own = self.own_inertia if self.own_inertia is not None else self.mass * 0.04**2 / 6.0
        return own + self.mass * self.offset**2


@dataclass(frozen=True)
class DynamixelGains:
    """The control-table items that shape a Dynamixel's position loop (raw table units).

    X series: Position P/I/D Gain (84/82/80), Feedforward 1st/2nd Gain (90/88), Profile
    Velocity (112, 0.229 rpm) and Acceleration (108, 214.577 rev/min²), Moving Threshold
    (24, 0.229 rpm), PWM Limit (36, 885 = 100 %). AX-12A: Compliance Margin (26/27),
    Compliance Slope (28/29), Punch (48), Torque Limit (34, 1023 = 100 %).
    """

    p: int = 640
    i: int = 0
    d: int = 0
    ff1: int = 0
    ff2: int = 0
    profile_velocity: int = 0
    profile_acceleration: int = 0
    moving_threshold: int = 10
    pwm_limit: int = 885
    compliance_margin: int = 1
    compliance_slope: int = 32
    punch: int = 32


@dataclass(frozen=True)
class DynamixelPart:
    """One Dynamixel model's physical figures.

    Attributes
    ----------
    key, name : str
    motor : MotorLine
    gear_ratio : float
    rotor_inertia : float
        Motor and gear train inertia reflected to the output shaft, kg·m².
    backlash : float
        Total play at the output, rad.
    ticks_per_rev : float
        Encoder counts per revolution.
    pwm_full : int
        Raw PWM value of 100 % duty.
    protocol : float
        2.0 (X series: PID loop) or 1.0 (AX: compliance loop).
    control_period : float
        s, the firmware's loop period (model choice, see the module docstring).
    defaults : DynamixelGains
        Factory values of the gains.
    """

    key: str
    name: str
    motor: MotorLine
    gear_ratio: float
    rotor_inertia: float
    backlash: float
    ticks_per_rev: float
    pwm_full: int
    protocol: float
    control_period: float = 0.001
    defaults: DynamixelGains = field(default_factory=DynamixelGains)


#: Dynamixel parts by the twin's model key.
DYNAMIXEL_PARTS: dict[str, DynamixelPart] = {
    # ROBOTIS e-Manual, XL430-W250 specifications: stall torque 1.5 N·m and no-load speed
    # 61 rpm at 12.0 V; gear ratio 258.5:1; 4096 pulse/rev; PWM Limit 885 = 100 %;
    # control-table defaults Position P 640, I 0, D 0, Moving Threshold 10.
    "xl430": DynamixelPart(
        "xl430",
        "XL430-W250",
        MotorLine(1.5, _rpm(61.0), 12.0),
        258.5,
        # Estimate (no datasheet figure): a mechanical time constant J·ω0/τs of ~15 ms,
        # typical of coreless motors behind a 258:1 train.
        0.015 * 1.5 / _rpm(61.0),
        # Estimate: the e-Manual gives no backlash for the XL430; 0.25° is typical of
        # its class of spur-gear servos (ROBOTIS quotes 0.25° for the XM540 series).
        math.radians(0.25),
        4096.0,
        885,
        2.0,
        defaults=DynamixelGains(p=640, i=0, d=0),
    ),
    # ROBOTIS e-Manual, XM430-W350 specifications: stall torque 4.1 N·m and no-load speed
    # 46 rpm at 12.0 V; gear ratio 353.5:1; 4096 pulse/rev; control-table defaults
    # Position P 800, I 0, D 4000.
    "xm430": DynamixelPart(
        "xm430",
        "XM430-W350",
        MotorLine(4.1, _rpm(46.0), 12.0),
        353.5,
        0.015 * 4.1 / _rpm(46.0),  # estimate, as for the XL430
        math.radians(0.25),  # estimate, as for the XL430
        4096.0,
        885,
        2.0,
        defaults=DynamixelGains(p=800, i=0, d=4000),
    ),
    # ROBOTIS e-Manual, AX-12A specifications: stall torque 1.5 N·m and no-load speed
    # 59 rpm at 12 V; gear ratio 254:1; 0.29° resolution (1024 over 300°); Compliance
    # Margin 1, Slope 32, Punch 32, Torque Limit 1023 (control table defaults).
    "ax12": DynamixelPart(
        "ax12",
        "AX-12A",
        MotorLine(1.5, _rpm(59.0), 12.0),
        254.0,
        0.015 * 1.5 / _rpm(59.0),  # estimate, as for the XL430
        # Estimate: the e-Manual gives none; plastic-cased metal spur gears, ~0.5°.
        math.radians(0.5),
        1024.0 * 360.0 / 300.0,
        1023,
        1.0,
        defaults=DynamixelGains(),
    ),
}


def _play(out: float, drive: float, half: float) -> float:
    """The play operator: ``out`` stays put until ``drive`` is more than ``half`` away."""
    if drive - out > half:
        return drive - half
    if out - drive > half:
        return drive + half
    return out


class DynamixelActuator:
    """A Dynamixel's position loop, motor and mechanics, stepped in simulated time.

    Parameters
    ----------
    part : DynamixelPart or str
    payload : Payload, optional
        What the horn carries (adds inertia; its gravity and reaction torques come in
        through ``external_torque`` of :meth:`step`).
    supply_voltage : float
        V (the torque–speed line scales with it).
    position : float
        Initial horn angle, rad.
    gains : DynamixelGains, optional
        Default: the part's factory values.
    seed : int
        Seeds where in the backlash the train starts.
    """

    #: Physics sub-step, s (two per firmware period; the fastest mode, ~40 rad/s, is
    #: resolved 50 times per period).
    SUBSTEP = 0.0005

    def __init__(
        self,
        part: DynamixelPart | str,
        payload: Payload | None = None,
        supply_voltage: float = 12.0,
        position: float = 0.0,
        gains: DynamixelGains | None = None,
        seed: int = 0,
    ):
        self.part = DYNAMIXEL_PARTS[part] if isinstance(part, str) else part
        self.payload = payload or Payload()
        if not (math.isfinite(supply_voltage) and supply_voltage > 0):
            raise ValueError(f"supply voltage must be > 0 V, got {supply_voltage!r}")
        self.supply_voltage = float(supply_voltage)
        self.gains = gains or self.part.defaults
        self.stall, self.w0 = self.part.motor.at(self.supply_voltage)
        self.inertia = self.part.rotor_inertia + self.payload.inertia
        rng = np.random.default_rng(seed)
        half = 0.5 * self.part.backlash
        #: Gear-train angle (drive side of the play), horn angle, train speed.
        self.train = float(position) + float(rng.uniform(-half, half))
        self.horn = float(position)
        self.speed = 0.0
        self._integral = 0.0
        self._last_err: float | None = None
        self._pwm = 0.0
        self._phase = 0.0  # time since the last firmware period, s
        self.rad_per_tick = 2.0 * math.pi / self.part.ticks_per_rev

    # -- what the firmware sees -------------------------------------------------------
    def encoder(self) -> int:
        """Present Position the encoder reports, ticks from 0 rad (rounded to a count)."""
        return int(round(self.horn / self.rad_per_tick))

    @property
    def pwm(self) -> float:
        """Last PWM output, raw units (−pwm_limit..pwm_limit)."""
        return self._pwm

    def _control(self, goal: float, v_des: float, a_des: float) -> float:
        """One firmware period: PWM from goal (rad), profile velocity (rad/s), accel (rad/s²)."""
        g, p = self.gains, self.part
        err = round(goal / self.rad_per_tick) - self.encoder()  # ticks, both quantised
        T = p.control_period
        if p.protocol == 2.0:
            self._integral += err
            d_err = 0.0 if self._last_err is None else err - self._last_err
            self._last_err = err
            per = T / self.rad_per_tick  # ticks per period per rad/s
            pwm = (
                g.p / 128.0 * err
                + g.i / 65536.0 * self._integral
                + g.d / 16.0 * d_err
                + g.ff1 / 4.0 * v_des * per
                + g.ff2 / 4.0 * a_des * per * T
            )
            lim = min(g.pwm_limit, p.pwm_full)
        else:
            # AX-12A compliance: no torque inside the margin; outside it the output rises
            # from Punch to the Torque Limit over Slope ticks (e-Manual, "Compliance").
            e = abs(err)
            if e <= g.compliance_margin:
                pwm = 0.0
            else:
                ramp = (e - g.compliance_margin) / max(1, g.compliance_slope)
                pwm = math.copysign(min(p.pwm_full, g.punch + ramp * p.pwm_full), err)
            lim = p.pwm_full
        self._pwm = max(-lim, min(lim, pwm))
        return self._pwm

    def step(
        self,
        dt: float,
        goal: float,
        v_des: float = 0.0,
        a_des: float = 0.0,
        external_torque: float = 0.0,
        base_acceleration: float = 0.0,
        torque_on: bool = True,
    ) -> None:
        """Advance the servo by ``dt`` s toward the profile point ``goal``.

        Parameters
        ----------
        dt : float
            s (any length: split into firmware periods and physics sub-steps).
        goal : float
            The profile's desired horn angle, rad.
        v_des, a_des : float
            The profile's velocity (rad/s) and acceleration (rad/s²), for the feed-forward.
        external_torque : float
            Torque on the payload about the joint axis, N·m (gravity, the base's linear
            acceleration), positive in the joint's direction.
        base_acceleration : float
            The base's angular acceleration about the joint axis, rad/s²: the payload's
            inertia resists it (the reaction of the payload on a moving base).
        torque_on : bool
            False: the motor is off and the gear train holds (no drive, no reaction).
        """
        remaining = float(dt)
        T = self.part.control_period
        half = 0.5 * self.part.backlash
        while remaining > 1e-12:
            h = min(self.SUBSTEP, remaining, T - self._phase if self._phase > 0 else T)
            if self._phase <= 1e-12:
                self._control(goal, v_des, a_des)
            if torque_on:
                u = self._pwm / self.part.pwm_full
                tau = self.stall * (u - self.speed / self.w0)
                # Relative to the base: J (θ'' + α_base) = τ_motor + τ_ext; only the
                # payload's share of the inertia sits in the inertial frame.
                acc = (tau + external_torque - self.payload.inertia * base_acceleration) / self.inertia
                self.speed += acc * h
                self.train += self.speed * h
                self.horn = _play(self.horn, self.train, half)
            else:
                self.speed = 0.0
            remaining -= h
            self._phase += h
            if self._phase >= T - 1e-12:
                self._phase = 0.0

    def place(self, position: float) -> None:
        """Put the horn (and the train) at ``position`` rad, at rest."""
        self.train = self.horn = float(position)
        self.speed = 0.0
        self._integral = 0.0
        self._last_err = None


# ---------------------------------------------------------------------------- hobby ---


@dataclass(frozen=True)
class HobbyPart:
    """One hobby servo's datasheet figures.

    Attributes
    ----------
    key, name : str
    seconds_per_60deg : float
        Rated speed at ``voltage``, s per 60° (no load).
    stall_torque : float
        N·m at ``voltage``.
    voltage : float
        V of both figures.
    deadband_us : float
        Dead band width, µs.
    frame_s : float
        The pulse frame the servo is driven at, s (20 ms: 50 Hz).
    full_drive_error : float
        Position error, rad, at which the amplifier's proportional drive saturates.
    backlash : float
        rad.
    us_per_rad : float
        Pulse-width change per radian of horn (1000-2000 µs for -90°..+90° on these parts).
    digital : bool
        Digital amplifier (drives the motor continuously between pulses).
    """

    key: str
    name: str
    seconds_per_60deg: float
    stall_torque: float
    voltage: float
    deadband_us: float
    frame_s: float = 0.020
    full_drive_error: float = math.radians(6.0)
    backlash: float = math.radians(0.5)
    us_per_rad: float = 1000.0 / math.pi
    digital: bool = False

    @property
    def no_load_speed(self) -> float:
        """rad/s at the rated voltage (60° in ``seconds_per_60deg``)."""
        return (math.pi / 3.0) / self.seconds_per_60deg

    @property
    def deadband(self) -> float:
        """Dead band width as an angle, rad."""
        return self.deadband_us / self.us_per_rad


#: Hobby servo presets.
HOBBY_PARTS: dict[str, HobbyPart] = {
    # TowerPro SG90 datasheet: 0.1 s/60° and 1.8 kgf·cm at 4.8 V, dead band width 10 µs,
    # 20 ms (50 Hz) PWM period, 1-2 ms pulse for -90°..+90°. Backlash: estimate (plastic
    # gears, no datasheet figure), 1°.
    "sg90": HobbyPart(
        "sg90",
        "TowerPro SG90",
        0.10,
        1.8 * KGF_CM,
        4.8,
        10.0,
        full_drive_error=math.radians(8.0),
        backlash=math.radians(1.0),
    ),
    # TowerPro MG996R datasheet: 0.14 s/60° and 11 kgf·cm at 6 V, dead band width 5 µs,
    # 20 ms period. Backlash: estimate (metal gears), 0.5°.
    "mg996r": HobbyPart(
        "mg996r",
        "TowerPro MG996R",
        0.14,
        11.0 * KGF_CM,
        6.0,
        5.0,
        full_drive_error=math.radians(6.0),
        backlash=math.radians(0.5),
    ),
    # Savöx SC-1258TG (digital, "high speed") spec sheet: 0.08 s/60° and 12 kgf·cm at
    # 6 V. Dead band: estimate, 2 µs (typical of digital amplifiers; not on the sheet);
    # backlash estimate 0.3° (titanium gears).
    "digital-hs": HobbyPart(
        "digital-hs",
        "Savöx SC-1258TG (digital high-speed)",
        0.08,
        12.0 * KGF_CM,
        6.0,
        2.0,
        full_drive_error=math.radians(2.0),
        backlash=math.radians(0.3),
        digital=True,
    ),
}


class HobbyServo:
    """A hobby servo behind a 50 Hz pulse train, stepped in simulated time.

    The servo samples the pulse width once per frame (a new width written mid-frame
    takes effect at the next frame edge); its amplifier compares the commanded angle with
    its potentiometer and drives the motor with ``u = clamp(e / full_drive_error, ±1)``,
    nothing inside the dead band (an analog amplifier also lets the motor coast while it
    waits for the next pulse: it drives only for ``drive_fraction`` of each frame).

    Parameters
    ----------
    part : HobbyPart or str
    payload : Payload, optional
    supply_voltage : float, optional
        V (default the datasheet's).
    position : float
        Initial horn angle, rad (0 = 1500 µs).
    seed : int
        Seeds the phase of the frame edges and where in the backlash the train starts.
    framed : bool
        Latch :meth:`command` at the servo's own 20 ms frame edges (True), or only act on
        :meth:`receive_pulse` (a real pulse train drives it).
    """

    SUBSTEP = 0.0005

    def __init__(
        self,
        part: HobbyPart | str,
        payload: Payload | None = None,
        supply_voltage: float | None = None,
        position: float = 0.0,
        seed: int = 0,
        framed: bool = True,
    ):
        self.part = HOBBY_PARTS[part] if isinstance(part, str) else part
        self.framed = bool(framed)
        self.payload = payload or Payload()
        v = self.part.voltage if supply_voltage is None else float(supply_voltage)
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"supply voltage must be > 0 V, got {supply_voltage!r}")
        k = v / self.part.voltage
        self.stall = self.part.stall_torque * k
        self.w0 = self.part.no_load_speed * k
        # Estimate: a 10 ms mechanical time constant (no datasheet figure).
        self.inertia = 0.010 * self.stall / self.w0 + self.payload.inertia
        rng = np.random.default_rng(seed)
        half = 0.5 * self.part.backlash
        self.train = float(position) + float(rng.uniform(-half, half))
        self.horn = float(position)
        self.speed = 0.0
        self._frame_phase = float(rng.uniform(0.0, self.part.frame_s))
        self._pending: float | None = None  # pulse width written, µs
        self.pulse_us: float | None = None  # pulse width the servo is acting on
        self._target = float(position)
        self.t = 0.0

    def angle_of(self, pulse_us: float) -> float:
        """Horn angle, rad, that a pulse width (µs) commands (1500 µs = 0)."""
        return (float(pulse_us) - 1500.0) / self.part.us_per_rad

    def command(self, pulse_us: float | None) -> None:
        """Write a pulse width, µs (None: no pulses, the servo goes limp)."""
        self._pending = None if pulse_us is None else float(pulse_us)

    def _frame_edge(self) -> None:
        self.pulse_us = self._pending
        if self.pulse_us is not None:
            self._target = self.angle_of(self.pulse_us)

    def receive_pulse(self, pulse_us: float) -> None:
        """A pulse of ``pulse_us`` µs arrives now: the amplifier acts on it from here on.

        For twins that produce the real pulse train (the bridge firmware in simavr);
        construct the servo with ``framed=False`` so its own 20 ms frame edges do not
        also latch :meth:`command` values.
        """
        self._pending = float(pulse_us)
        self._frame_edge()

    def step(self, dt: float, external_torque: float = 0.0, base_acceleration: float = 0.0) -> None:
        """Advance by ``dt`` s (torques N·m and base acceleration rad/s² as for
        :meth:`DynamixelActuator.step`)."""
        p = self.part
        remaining = float(dt)
        half_band = 0.5 * p.deadband
        half = 0.5 * p.backlash
        while remaining > 1e-12:
            to_edge = p.frame_s - self._frame_phase
            h = min(self.SUBSTEP, remaining, to_edge)
            if self.pulse_us is None:
                u = 0.0
            else:
                e = self._target - self.horn
                u = 0.0 if abs(e) <= half_band else max(-1.0, min(1.0, e / p.full_drive_error))
            tau = self.stall * (u - self.speed / self.w0) if self.pulse_us is not None else 0.0
            acc = (tau + external_torque - self.payload.inertia * base_acceleration) / self.inertia
            self.speed += acc * h
            self.train += self.speed * h
            self.horn = _play(self.horn, self.train, half)
            remaining -= h
            self.t += h
            self._frame_phase += h
            if self._frame_phase >= p.frame_s - 1e-12:
                self._frame_phase = 0.0
                if self.framed:
                    self._frame_edge()

    def place(self, position: float) -> None:
        """Put the horn at ``position`` rad, at rest, commanded there."""
        self.train = self.horn = self._target = float(position)
        self.speed = 0.0


__all__ = [
    "DYNAMIXEL_PARTS",
    "DynamixelActuator",
    "DynamixelGains",
    "DynamixelPart",
    "GRAVITY",
    "HOBBY_PARTS",
    "HobbyPart",
    "HobbyServo",
    "KGF_CM",
    "MotorLine",
    "Payload",
]
