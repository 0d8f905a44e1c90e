"""Step, ramp and frequency response of one simulated servo, commanded like the loop does.

The goal is written every loop period (``rate`` Hz, held in between), reaches the servo
after the bus delay (Dynamixel) or at its next pulse frame (hobby servo, through the
:class:`~gimbalsim.actuators.HobbyServo` frame logic), and the horn is sampled every
millisecond of simulated time. What ``gimbalkit tune`` measures to propose gains, the
rate feed-forward lead and the latency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from gimbalsim.actuators import DYNAMIXEL_PARTS, HOBBY_PARTS, HobbyServo, Payload


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class ServoUnderTest:
    """One servo of a part, realistic model, its goal in rad written by :meth:`command`.

    Parameters
    ----------
    part : str
        Dynamixel model key or hobby part key.
    gains : dict, optional
        X-series control-table items (name -> raw) written before the test.
    payload : Payload
    bus_delay : float
        s between a write and the Dynamixel receiving it.
    seed : int
    """

    def __init__(
        self, part: str, gains=None, payload: Payload | None = None, bus_delay: float = 0.0012, seed=1
    ):
        self.part = part
        self.payload = payload if payload is not None else Payload(0.12, 0.015)
        self.bus_delay = float(bus_delay)
        self._pending: list[tuple[float, float]] = []
        self.servo: Any = None
        self.hobby: HobbyServo | None = None
        if part in DYNAMIXEL_PARTS:
            from gimbalsim.dynamixel_sim import SimServo

            self.clock = _Clock()
            self.servo = SimServo(part, 1, clock=self.clock, payload=self.payload, seed=seed)
            for k, v in (gains or {}).items():
                self.servo.set(k, int(v))
            self.servo.set("torque_enable", 1)
            self._rpt = self.servo._rad_per_tick
            self._centre = (self.servo.model.position_range[1] + 1) / 2
        elif part in HOBBY_PARTS:
            self.hobby = HobbyServo(part, payload=self.payload, seed=seed)
            self.hobby.command(1500.0)
        else:
            raise ValueError(
                f"unknown servo part {part!r}; known: {', '.join([*DYNAMIXEL_PARTS, *HOBBY_PARTS])}"
            )
        self.t = 0.0

    def command(self, goal: float) -> None:
        """Write a goal angle, rad (relative to the centre)."""
        if self.hobby is not None:
            self.hobby.command(1500.0 + goal * self.hobby.part.us_per_rad)
        else:
            self._pending.append((self.t + self.bus_delay, goal))

    def advance(self, dt: float) -> None:
        """Step the servo by ``dt`` s."""
        if self.hobby is not None:
            self.hobby.step(dt)
            self.t += dt
            return
        end = self.t + dt
        while self._pending and self._pending[0][0] <= end:
            t_due, goal = self._pending.pop(0)
            self.clock.t = max(self.t, t_due)
            self.servo.advance()
            self.servo.set("goal_position", int(round(self._centre + goal / self._rpt)))
        self.clock.t = end
        self.servo.advance()
        self.t = end

    @property
    def horn(self) -> float:
        """True horn angle, rad from the centre."""
        if self.hobby is not None:
            return self.hobby.horn
        return self.servo.horn_rad


def drive(sut: ServoUnderTest, goal_of_t, duration: float, rate: float = 200.0, dt: float = 0.001):
    """Command ``goal_of_t(t)`` (rad) every loop period for ``duration`` s.

    Returns
    -------
    (t, goal, horn) : three numpy arrays, sampled every ``dt`` s
    """
    period = 1.0 / rate
    next_cmd = 0.0
    ts, goals, horns = [], [], []
    goal = goal_of_t(0.0)
    n = int(round(duration / dt))
    for k in range(n):
        t = k * dt
        if t >= next_cmd - 1e-12:
            goal = goal_of_t(t)
            sut.command(goal)
            next_cmd += period
        sut.advance(dt)
        ts.append(t + dt)
        goals.append(goal)
        horns.append(sut.horn)
    return np.asarray(ts), np.asarray(goals), np.asarray(horns)


@dataclass
class StepResponse:
    """A step's figures: 10-90 % rise time (s), overshoot (fraction), 2 % settling (s)."""

    rise: float
    overshoot: float
    settling: float


def step_response(part: str, gains=None, size: float = math.radians(5.0), rate: float = 200.0, seed: int = 1):
    """:class:`StepResponse` of a ``size`` rad step, commanded at ``rate`` Hz."""
    sut = ServoUnderTest(part, gains, seed=seed)
    t, _, x = drive(sut, lambda tt: size if tt >= 0.05 else 0.0, 0.8, rate)
    t = t - 0.05
    x = x - x[t < 0][-1]
    after = t >= 0
    t, x = t[after], x[after]
    t10 = t[np.argmax(x >= 0.1 * size)] if (x >= 0.1 * size).any() else math.inf
    t90 = t[np.argmax(x >= 0.9 * size)] if (x >= 0.9 * size).any() else math.inf
    over = max(0.0, float(x.max() - size) / size)
    outside = np.abs(x - size) > 0.02 * size + 0.0016  # 2 % or one tick + backlash
    settle = float(t[np.nonzero(outside)[0][-1]]) if outside.any() else 0.0
    return StepResponse(float(t90 - t10), over, settle)


def frequency_response(
    part: str, freqs, gains=None, amplitude: float = math.radians(1.0), rate=200.0, seed=1
):
    """Gain and phase (rad, negative = lag) of the horn against a sine goal per frequency.

    Returns
    -------
    list of (frequency Hz, gain, phase rad)
    """
    out = []
    for f in freqs:
        sut = ServoUnderTest(part, gains, seed=seed)
        w = 2 * math.pi * f
        settle = max(0.3, 2.0 / f)
        dur = settle + max(0.5, 3.0 / f)
        t, _, x = drive(sut, lambda tt, w=w: amplitude * math.sin(w * tt), dur, rate)
        keep = t >= settle
        tt, xx = t[keep], x[keep] - np.mean(x[keep])
        c = 2.0 * np.mean(xx * np.cos(w * tt))
        s = 2.0 * np.mean(xx * np.sin(w * tt))
        out.append((float(f), float(math.hypot(c, s) / amplitude), float(math.atan2(c, s))))
    return out


def ramp_lag(
    part: str, gains=None, speed: float = math.radians(30.0), rate: float = 200.0, seed: int = 1
) -> float:
    """Steady lag (s) of the horn behind a goal moving at ``speed`` rad/s: the rate
    feed-forward lead that cancels it."""
    sut = ServoUnderTest(part, gains, seed=seed)
    t, g, x = drive(sut, lambda tt: speed * max(0.0, tt - 0.05), 1.2, rate)
    keep = t >= 0.7
    # The true ramp at the sample time (the held goal lags it by half a period on average;
    # that part is the latency's, not the servo's).
    ramp = speed * np.maximum(0.0, t[keep] - 0.05)
    return float(np.mean(ramp - x[keep]) / speed)


def bandwidth_hz(response) -> float | None:
    """−3 dB bandwidth (Hz) of a :func:`frequency_response`; None above its top."""
    level = 1.0 / math.sqrt(2.0)
    prev = None
    for f, gain, _ in response:
        if gain < level:
            if prev is None:
                return f
            f0, g0 = prev
            x = (g0 - level) / (g0 - gain)
            return float(math.exp(math.log(f0) + x * (math.log(f) - math.log(f0))))
        prev = (f, gain)
    return None


__all__ = [
    "ServoUnderTest",
    "StepResponse",
    "bandwidth_hz",
    "drive",
    "frequency_response",
    "ramp_lag",
    "step_response",
]
