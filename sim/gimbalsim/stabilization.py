"""The stabilisation bench: the whole control chain against servo physics, in simulated time.

Everything runs in one process on one :class:`SubstepClock` (no ptys, no threads, no
wall clock), so a run is deterministic given its seed and much faster than real time:

- the base's motion (:data:`SCENARIOS`: the demo's handheld walk, vehicle vibration,
  a fast target sweep; plus the sine and ramp motions of the rejection and speed
  measurements), sampled by an in-process IMU with the MPU-6050-class noise and bias;
- the real filter, controller (ours, ours without feed-forward / latency compensation,
  or the naive Euler baseline) and :class:`~gimbalkit.control.loop.ControlLoop`;
- Dynamixel presets through :class:`~gimbalsim.dynamixel_sim.SimServo` (the control
  table, the profile and :class:`~gimbalsim.actuators.DynamixelActuator`) behind a bus
  delay, or hobby presets through the real PCA9685 driver on the fake SMBus, whose
  outputs drive :class:`~gimbalsim.actuators.HobbyServo` models;
- the payload's reaction on the moving base (:class:`gimbalsim.rig.PayloadCoupling`) and
  the true pointing error (:class:`gimbalsim.rig.PointingErrorMeter`).

``benchmarks/stabilization.py`` runs the whole table; ``gimbalkit tune`` measures the
servos' step and ramp response here.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from gimbalsim.actuators import DYNAMIXEL_PARTS, HOBBY_PARTS, HobbyServo, Payload
from gimbalsim.rig import HandheldMotion

#: Servo presets: Dynamixel model keys and hobby part keys.
PRESETS = (*DYNAMIXEL_PARTS, *HOBBY_PARTS)
#: Controller variants: ours (feed-forward, latency compensation, the part's recommended
#: gains), the same without the compensation, the naive Euler baseline (both on the same
#: servos), and ours on the factory gains (X series: what the tuning buys).
CONTROLLERS = ("ours", "ours-no-comp", "euler", "ours-factory")
#: Rate feed-forward lead on the factory gains (XL430 P 640, D 0; XM430 P 800, D 4000),
#: s: the XL430's as ``gimbalkit tune`` measures its ramp lag there, the XM430's
#: ``885 / (ω0 · KPP · 651.9 ticks/rad)`` = 885 / (4.82 · 6.25 · 651.9).
FACTORY_LEAD = {"xl430": 0.0428, "xm430": 0.0450}
#: Scenarios of the table.
SCENARIOS = ("handheld", "vibration", "sweep")
#: The default payload: a 120 g camera, its centre of mass 15 mm off each axis.
DEFAULT_PAYLOAD = Payload(0.12, 0.015)
#: Bus delay of a Dynamixel sync write, s: ~20 bytes at 1 Mbps (0.2 ms) behind a USB
#: adapter with its latency timer at 1 ms (FTDI default 16 ms, set to 1).
BUS_DELAY = 0.0012


class SubstepClock:
    """A simulated clock whose jumps are cut into sub-steps, each notifying the listeners.

    Same interface as :class:`gimbalkit.control.loop.SimulatedClock`.

    Parameters
    ----------
    t0 : float
        s.
    substep : float
        Longest jump between notifications, s.
    """

    def __init__(self, t0: float = 0.0, substep: float = 0.0005):
        self.t = float(t0)
        self.substep = float(substep)
        self._listeners: list = []

    def now(self) -> float:
        """Current simulated time, s."""
        return self.t

    def advance(self, dt: float) -> None:
        """Move time forward by ``dt`` s."""
        self.sleep_until(self.t + dt)

    def sleep_until(self, t: float) -> None:
        """Step to ``t`` in sub-steps, notifying every listener after each."""
        while self.t < t - 1e-12:
            self.t = min(float(t), self.t + self.substep)
            for fn in self._listeners:
                fn(self.t)

    def on_advance(self, fn) -> None:
        """Call ``fn(t)`` after every sub-step."""
        self._listeners.append(fn)


class VibrationMotion(HandheldMotion):
    """A base on a vehicle: broadband angular vibration (5–30 Hz) on a slow heading drift.

    Parameters
    ----------
    seed : int
    amplitude : float
        RMS angle per axis, rad (default 0.15°).
    low, high : float
        Band, Hz.
    components : int
        Sines per axis (random frequencies in the band, random phases).
    """

    def __init__(
        self,
        seed: int = 1,
        amplitude: float = math.radians(0.15),
        low: float = 5.0,
        high: float = 30.0,
        components: int = 24,
        rest: float = 2.0,
        ramp: float = 1.0,
    ):
        super().__init__(seed=seed, rest=rest, ramp=ramp, scale=0.0)
        rng = np.random.default_rng(seed + 1000)
        a = amplitude * math.sqrt(2.0 / components)  # RMS of the sum = amplitude
        self._comps = [
            [
                (a, float(f), float(p))
                for f, p in zip(rng.uniform(low, high, components), rng.uniform(0, 6.3, components))
            ]
            for _ in range(3)
        ]
        self._comps[0].append((math.radians(5.0), 0.05, float(rng.uniform(0, 6.3))))  # slow heading drift
        self._lin = [
            (0.8, float(f), float(p)) for f, p in zip(rng.uniform(low, high, 6), rng.uniform(0, 6.3, 6))
        ]

    def angles(self, t: float):
        e, de = self._env(t)
        tt = max(0.0, t - self.rest)
        out, rates = [], []
        for comps in self._comps:
            v, dv = self._sum(comps, tt)
            out.append(e * v)
            rates.append(de * v + e * dv)
        out[0] += self.heading
        return tuple(out), tuple(rates)

    def _linear(self, t: float) -> tuple:
        e, _ = self._env(t)
        tt = max(0.0, t - self.rest)
        z = sum(a * math.sin(2 * math.pi * f * tt + p) for a, f, p in self._lin)
        return (0.0, 0.0, e * z)


class SineMotion(HandheldMotion):
    """A base turning sinusoidally about yaw and pitch (a quarter period apart), for the
    rejection-versus-frequency sweep: the base's forward axis circles at ``amplitude``.

    Parameters
    ----------
    frequency : float
        Hz.
    amplitude : float
        rad.
    """

    def __init__(
        self, frequency: float, amplitude: float = math.radians(2.0), rest: float = 2.0, ramp: float = 0.5
    ):
        super().__init__(seed=1, rest=rest, ramp=ramp, scale=0.0)
        self._sine = [
            [(amplitude, frequency, 0.0)],
            [(amplitude, frequency, math.pi / 2)],
            [],
        ]

    def angles(self, t: float):
        e, de = self._env(t)
        tt = max(0.0, t - self.rest)
        out, rates = [], []
        for comps in self._sine:
            v, dv = self._sum(comps, tt)
            out.append(e * v)
            rates.append(de * v + e * dv)
        out[0] += self.heading
        return tuple(out), tuple(rates)

    def _linear(self, t: float) -> tuple:
        return (0.0, 0.0, 0.0)


class TargetSweep:
    """A target that sweeps fast: azimuth ± ``amplitude`` about the base's first heading
    with period ``period``, elevation ± amplitude/3 at 0.7 of that frequency
    (a :class:`~gimbalkit.control.modes.Mode`).

    Parameters
    ----------
    t_start : float
        Clock time the sweep starts (after the rest), s.
    amplitude : float
        rad.
    period : float
        s.
    """

    name = "target-sweep"

    def __init__(self, t_start: float, amplitude: float = math.radians(60.0), period: float = 4.0):
        self.t_start, self.amplitude, self.period = float(t_start), float(amplitude), float(period)
        self.az0: float | None = None

    def reset(self) -> None:
        self.az0 = None

    def target(self, t: float, q_world_base) -> tuple:
        from gimbalkit.control.targets import direction_from_az_el, heading_of

        if self.az0 is None:
            self.az0 = heading_of(q_world_base)
        tt = max(0.0, t - self.t_start)
        w = 2 * math.pi / self.period
        az = self.az0 + self.amplitude * math.sin(w * tt)
        el = self.amplitude / 3.0 * math.sin(0.7 * w * tt)
        return direction_from_az_el(az, el)


class RateSweep:
    """The max-speed target: from rest, ``axis`` ("pan" or "tilt") moves at ``rate``
    rad/s across ``span`` rad about the start (a Mode)."""

    name = "rate-sweep"

    def __init__(self, t_start: float, axis: str, rate: float, span: float):
        self.t_start, self.axis, self.rate, self.span = float(t_start), axis, float(rate), float(span)
        self.az0: float | None = None

    def reset(self) -> None:
        self.az0 = None

    def target(self, t: float, q_world_base) -> tuple:
        from gimbalkit.control.targets import direction_from_az_el, heading_of

        if self.az0 is None:
            self.az0 = heading_of(q_world_base)
        x = min(self.span, max(0.0, t - self.t_start) * self.rate) - self.span / 2.0
        if self.axis == "pan":
            return direction_from_az_el(self.az0 + x, 0.0)
        return direction_from_az_el(self.az0, x)


@dataclass
class BenchRig:
    """An assembled bench: the loop, its meter and the servos (see :func:`build`)."""

    clock: SubstepClock
    loop: Any
    meter: Any
    truth: Any
    servos: tuple
    controller: Any
    preset: str


class _DelayedSink:
    """A JointSink whose writes reach the servos ``delay`` s later (the bus transfer)."""

    def __init__(self, inner, clock: SubstepClock, delay: float):
        self.inner, self.clock, self.delay = inner, clock, float(delay)
        self.names = inner.names
        self.limits = inner.limits
        self._queue: deque = deque()
        clock.on_advance(self._due)

    def _due(self, t: float) -> None:
        while self._queue and self._queue[0][0] <= t + 1e-12:
            self.inner.write(self._queue.popleft()[1])

    def open(self):
        self.inner.open()
        return self

    def write(self, positions_rad) -> None:
        pos = self.inner.check_limits(positions_rad)
        if self.delay <= 0:
            self.inner.write(pos)
        else:
            self._queue.append((self.clock.now() + self.delay, pos))

    def read(self):
        return self.inner.read()

    def safe_state(self) -> None:
        self._queue.clear()
        self.inner.safe_state()

    def close(self) -> None:
        self.inner.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class HobbyServoJoints:
    """Hobby servos driven through the real PCA9685 driver on the fake SMBus.

    The driver writes the chip model's registers; every clock sub-step each
    :class:`~gimbalsim.actuators.HobbyServo` reads its channel's pulse width from the
    model (what the wire would carry) and steps its physics.

    Parameters
    ----------
    part : str
        Hobby preset.
    clock : SubstepClock
    limits : sequence of JointLimits
        Servo-side limits, rad.
    payload : Payload
    seed : int
    """

    def __init__(self, part: str, clock: SubstepClock, limits, payload: Payload, seed: int = 0):
        from gimbalkit.devices.i2c.pca9685 import PCA9685, PCA9685Joints, ServoChannel
        from gimbalsim.smbus import FakeSMBus, PCA9685Model

        self.clock = clock
        self.bus = FakeSMBus(clock=_FakeBusClock(clock))
        self.model = self.bus.attach(PCA9685Model())
        pca = PCA9685(self.bus, sleep=clock.advance)
        # ±90° over 1000-2000 µs (SG90 / MG996R datasheets); limits within that.
        channels = [ServoChannel(0), ServoChannel(1)]
        self.sink = PCA9685Joints(pca, channels, names=("pan", "tilt"), limits=limits)
        self.names, self.limits = self.sink.names, self.sink.limits
        self.servos = [HobbyServo(part, payload=payload, seed=seed + i) for i in range(2)]
        self.loads: list = [None, None]
        self._t = clock.now()
        clock.on_advance(self._step)

    def _step(self, t: float) -> None:
        dt = t - self._t
        self._t = t
        for ch, s in enumerate(self.servos):
            s.command(self.model.pulse_us(ch))
            ext, alpha = self.loads[ch](t) if self.loads[ch] is not None else (0.0, 0.0)
            s.step(dt, ext, alpha)

    def horn_angles(self) -> tuple[float, float]:
        """True horn angles (pan, tilt), rad."""
        return (self.servos[0].horn, self.servos[1].horn)

    def open(self):
        self.sink.open()
        return self

    def check_limits(self, positions_rad):
        return self.sink.check_limits(positions_rad)

    def write(self, positions_rad) -> None:
        self.sink.write(positions_rad)

    def read(self):
        return self.sink.read()

    def safe_state(self) -> None:
        self.sink.safe_state()

    def close(self) -> None:
        self.sink.close()


class _FakeBusClock:
    """Adapter: the fake SMBus's clock (``now()``, ``sleep(s)``) over a SubstepClock."""

    def __init__(self, clock: SubstepClock):
        self._clock = clock

    def now(self) -> float:
        return self._clock.now()

    def sleep(self, s: float) -> None:
        self._clock.advance(s)


def default_compensation(preset: str, loop_rate: float = 200.0):
    """The documented per-part :class:`~gimbalkit.control.compensation.Compensation`."""
    from gimbalkit.control.compensation import PART_DEFAULTS

    return PART_DEFAULTS[preset]


def build(
    scenario: str = "handheld",
    preset: str = "xl430",
    controller: str = "ours",
    *,
    seed: int = 1,
    motion=None,
    mode=None,
    payload: Payload = DEFAULT_PAYLOAD,
    compensation=None,
    servo_model: str = "realistic",
    rate: float = 200.0,
    imu_rate: float = 500.0,
    max_rate: float = math.radians(180.0),
    max_accel: float = math.radians(720.0),
    gains: dict | None = None,
) -> BenchRig:
    """Assemble one bench run.

    Parameters
    ----------
    scenario : str
        One of :data:`SCENARIOS` (its motion and target), unless ``motion`` / ``mode``.
    preset : str
        One of :data:`PRESETS`.
    controller : str
        One of :data:`CONTROLLERS`.
    motion : HandheldMotion-like, optional
        Overrides the scenario's base motion.
    mode : callable (t_start) -> Mode, optional
        Overrides the scenario's target.
    payload : Payload
    compensation : Compensation, optional
        For ``ours`` (default: the part's documented defaults).
    servo_model : {"realistic", "ideal"}
        Dynamixel presets only (hobby servos are always their physics).
    rate, imu_rate : float
        Loop and IMU rates, Hz.
    max_rate, max_accel : float
        Trajectory bounds, rad/s and rad/s².
    gains : dict, optional
        Control-table items written to both Dynamixels before the run (name -> raw);
        default the part's :data:`~gimbalkit.control.compensation.PART_GAINS` (none with
        ``ours-factory``).
    """
    from gimbalkit import filters
    from gimbalkit.control.compensation import PART_GAINS, CompensatedController, Compensation
    from gimbalkit.control.loop import ControlLoop, LoopSettings
    from gimbalkit.control.modes import PointingController, Stabilise
    from gimbalkit.control.trajectory import SlerpTrajectory
    from gimbalsim.dynamixel_sim import SimServo
    from gimbalsim.rig import (
        EulerBaselineController,
        MotionImuSource,
        PayloadCoupling,
        PointingErrorMeter,
        RigTruth,
        SimServoJoints,
        build_scenario,
        joint_limits,
    )

    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; known: {', '.join(PRESETS)}")
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}; known: {', '.join(CONTROLLERS)}")
    scen = build_scenario("handheld", seed=seed)
    rig = scen.rig
    if preset in HOBBY_PARTS:
        # A hobby servo turns ±90° (1000-2000 µs): the rig's joints stay inside ±85°.
        from dataclasses import replace

        from gimbalkit.control.kinematics import JointRange

        lim = math.radians(85.0)
        rig = replace(rig, pan_range=JointRange(-lim, lim), tilt_range=JointRange(-lim, lim))
    if motion is None:
        if scenario == "handheld":
            motion = scen.motion
        elif scenario == "vibration":
            motion = VibrationMotion(seed=seed)
        elif scenario == "sweep":
            motion = HandheldMotion(seed=seed, scale=0.3)
        else:
            raise ValueError(f"unknown scenario {scenario!r}; known: {', '.join(SCENARIOS)}")
    if mode is None:
        mode = (lambda t0: TargetSweep(t0 + 2.0)) if scenario == "sweep" else (lambda t0: Stabilise())
    if gains is None:
        gains = {} if controller == "ours-factory" else PART_GAINS.get(preset, {})
    if controller == "ours-factory" and compensation is None:
        lead = FACTORY_LEAD.get(preset)
        base = default_compensation(preset, rate)
        compensation = Compensation(base.latency, (lead, lead)) if lead is not None else base
    clock = SubstepClock(0.0)
    limits = joint_limits(rig)
    servos: tuple[Any, ...]
    sink: Any
    if preset in DYNAMIXEL_PARTS:
        servos = tuple(
            SimServo(preset, i + 1, clock=clock.now, servo_model=servo_model, payload=payload, seed=seed + i)
            for i in range(2)
        )
        for s in servos:
            for k, v in (gains or {}).items():
                s.set(k, int(v))
        truth = RigTruth(rig, motion, lambda: (servos[0].position_rad, servos[1].position_rad))
        coupling = PayloadCoupling(truth, payload, lambda: (servos[0].horn_rad, servos[1].horn_rad))
        if servo_model == "realistic":
            servos[0].load, servos[1].load = coupling.pan, coupling.tilt
        sink = _DelayedSink(SimServoJoints(servos, limits, safe="hold"), clock, BUS_DELAY)
    else:
        hobby = HobbyServoJoints(preset, clock, limits, payload, seed=seed)
        servos = tuple(hobby.servos)
        truth = RigTruth(rig, motion, hobby.horn_angles)
        coupling = PayloadCoupling(truth, payload, hobby.horn_angles)
        hobby.loads = [coupling.pan, coupling.tilt]
        sink = hobby
    # MPU-6050-class gyro: 0.005 °/s/√Hz noise density (InvenSense MPU-6000/6050 product
    # specification rev 3.4) at 500 Hz ≈ 0.002 rad/s per sample, and a 0.5 °/s bias.
    source = MotionImuSource(
        truth,
        clock,
        rate=imu_rate,
        gyro_bias=(0.004, -0.006, 0.003),
        gyro_noise=0.002,
        acc_noise=0.03,
        seed=seed + 7,
    ).open()
    filt = filters.create(filters.DEFAULT, imu_rate)
    m = mode(0.0)
    ctrl: object
    if controller == "euler":
        ctrl = EulerBaselineController(rig, m)
    else:
        inner = PointingController(rig, m, SlerpTrajectory(max_rate, max_accel))
        comp = Compensation()
        if controller in ("ours", "ours-factory"):
            comp = compensation if compensation is not None else default_compensation(preset, rate)
        ctrl = CompensatedController(inner, comp)
    # A moving target is measured against its own path at each instant (a latency-
    # compensated command leads it by design, and each controller's trajectory differs).
    moving = scenario == "sweep" or isinstance(m, RateSweep)
    reference = (lambda t: m.target(t, None)) if moving else None
    meter = PointingErrorMeter(truth, warmup=3.0, t_start=0.0, reference=reference)
    loop = ControlLoop(
        source,
        filt,
        ctrl,
        sink.open(),
        clock,
        LoopSettings(rate_hz=rate, threaded_sink=False, read_every=0.0, stale_timeout=0.1, freeze_gc=False),
        observers=[meter],
    )
    return BenchRig(clock, loop, meter, truth, servos, ctrl, preset)


def bandwidth(freqs, ratios, level: float = 1.0 / math.sqrt(2.0)) -> float | None:
    """The −3 dB bandwidth of the rejection: the lowest frequency (Hz) at which the
    residual / disturbance ratio reaches ``level``, log-interpolated between the sweep's
    points; None when it never does (the bandwidth is above the sweep's top).

    Parameters
    ----------
    freqs : sequence of float
        Hz, increasing.
    ratios : sequence of float
        Residual / disturbance at each frequency.
    level : float
        Default 1/√2 (−3 dB).
    """
    for i, (f, r) in enumerate(zip(freqs, ratios)):
        if r >= level:
            if i == 0:
                return float(f)
            f0, r0 = freqs[i - 1], ratios[i - 1]
            x = (math.log(level) - math.log(r0)) / (math.log(r) - math.log(r0))
            return float(math.exp(math.log(f0) + x * (math.log(f) - math.log(f0))))
    return None


def run(duration: float = 20.0, **kw) -> dict:
    """Build (keywords of :func:`build`) and run for ``duration`` s of simulated time;
    returns the meter's summary (RMS, max, vibration range, deg) and the loop's counts."""
    b = build(**kw)
    b.loop.run(duration=duration)
    out = b.meter.summary()
    out["cycles"] = b.loop.stats.cycles
    out["servo_errors"] = b.loop.stats.servo_errors
    out["errors_deg"] = b.meter.errors
    return out


__all__ = [
    "BUS_DELAY",
    "BenchRig",
    "CONTROLLERS",
    "DEFAULT_PAYLOAD",
    "HobbyServoJoints",
    "PRESETS",
    "RateSweep",
    "SCENARIOS",
    "SineMotion",
    "SubstepClock",
    "TargetSweep",
    "VibrationMotion",
    "bandwidth",
    "build",
    "default_compensation",
    "run",
]
