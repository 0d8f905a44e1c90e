"""Feed-forward and latency compensation around the pointing controller.

A servo does not reach its goal when it is written: the goal takes effect after the
IMU→servo delay (the sample's age, the loop's phase, the bus write, the servo's return
delay or the hobby servo's 20 ms pulse frame), and a position servo then trails a moving
goal by its own lag (for a proportional loop, the goal's speed times the loop's time
constant). Both errors grow with the base's angular rate, which the gyro measures:

- **latency compensation** computes the command for the time it will take effect: the
  base's attitude is predicted over the delay ``latency`` with the bias-corrected gyro,
  ``q(t + τ) = q(t) ⊗ exp(ω τ / 2)`` (body rate, composed on the right), and the pointing
  controller runs on the prediction;
- **rate feed-forward** counter-rotates the joints with the base's rate directly: the
  joint rates that keep the commanded pointing still while the base turns at ω (from the
  inverse kinematics one small step along the predicted motion) lead the position goal by
  ``lead`` seconds per joint, so the servo's lag is cancelled instead of showing up as
  pointing error.

:class:`CompensatedController` wraps a :class:`~gimbalkit.control.modes.PointingController`
(same ``step`` / ``reset``); the loop feeds it the gyro through :meth:`set_rate`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gimbalkit.quat import from_rotvec_s, mul_s, normalize_s


def predict_attitude(q, rate, horizon: float) -> tuple:
    """Attitude ``horizon`` s ahead at a constant body rate.

    Parameters
    ----------
    q : sequence of 4 floats
        Orientation (sensor-to-world, ``[w, x, y, z]``).
    rate : sequence of 3 floats
        Angular rate in the same body (sensor) frame, rad/s, bias removed.
    horizon : float
        s (0 returns ``q``).

    Returns
    -------
    tuple of 4 floats
        ``q ⊗ exp(rate · horizon)``, normalised.
    """
    if horizon == 0.0:
        return tuple(float(c) for c in q)
    wx, wy, wz = (float(c) * horizon for c in rate)
    return normalize_s(mul_s(tuple(float(c) for c in q), from_rotvec_s((wx, wy, wz))))


@dataclass(frozen=True)
class Compensation:
    """How much to compensate.

    Attributes
    ----------
    latency : float
        IMU→servo delay predicted over, s (>= 0).
    lead : tuple of 2 floats
        Rate feed-forward per joint (pan, tilt): the joint-rate lead, s (>= 0); the
        servo's velocity-lag time constant.
    """

    latency: float = 0.0
    lead: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        if not (math.isfinite(self.latency) and 0.0 <= self.latency <= 0.5):
            raise ValueError(f"latency must be 0..0.5 s, got {self.latency!r}")
        if len(self.lead) != 2 or not all(math.isfinite(x) and 0.0 <= x <= 0.5 for x in self.lead):
            raise ValueError(f"lead must be two values 0..0.5 s, got {self.lead!r}")

    @property
    def active(self) -> bool:
        """Whether anything is compensated."""
        return self.latency > 0.0 or any(x > 0.0 for x in self.lead)


#: Documented per-part defaults (``rig.toml`` ``[servos.*]`` may override; ``gimbalkit
#: tune`` measures them). Latency: the IMU sample's mean age (1 ms at 500 Hz), the serial
#: frame and the loop's compute (~1 ms), the command's hold over one 200 Hz period (mean
#: 2.5 ms), then per part: a Dynamixel sync write behind a 1 ms USB latency timer
#: (~1.2 ms) and half its 1 ms firmware period; a hobby servo's wait for the next 20 ms
#: pulse frame (mean 10 ms) and the pulse itself (~1.5 ms). Lead: a proportional position
#: loop trails a ramp by ``1/Kv``; on a Dynamixel X, ``Kv = ω0 · KPP · ticks/rad / 885``
#: (no-load speed ω0 at 12 V from the e-Manual, ``KPP = P/128`` with the P of
#: :data:`PART_GAINS`), on the AX-12A its Compliance Slope of 32 ticks, on a hobby servo
#: ``full-drive error / ω0`` (ω0 = 60° per the datasheet's s/60°). The X series' latency
#: is 2 ms above the sum (8 ms): the servo's second-order response adds phase that the
#: first-order lead leaves; ``gimbalkit tune`` measured the best value there.
PART_DEFAULTS: dict[str, Compensation] = {
    # 885 / (6.39 rad/s · 1600/128 · 651.9) = 17 ms
    "xl430": Compensation(latency=0.008, lead=(0.017, 0.017)),
    # 885 / (4.82 rad/s · 1600/128 · 651.9) = 23 ms
    "xm430": Compensation(latency=0.008, lead=(0.023, 0.023)),
    # 32 ticks / (6.18 rad/s · 195.6 ticks/rad) = 26 ms
    "ax12": Compensation(latency=0.006, lead=(0.026, 0.026)),
    # 8° / 600 °/s (0.10 s/60°) = 13 ms
    "sg90": Compensation(latency=0.016, lead=(0.013, 0.013)),
    # 6° / 429 °/s (0.14 s/60°) = 14 ms
    "mg996r": Compensation(latency=0.016, lead=(0.014, 0.014)),
    # 2° / 750 °/s (0.08 s/60°) = 3 ms
    "digital-hs": Compensation(latency=0.016, lead=(0.003, 0.003)),
}


#: Recommended position-loop gains on a gimbal (X series, raw control-table units), as
#: ``gimbalkit tune`` proposes them on the simulated servo with a 120 g camera: P 1600
#: and D 1600 roughly double the factory loop's bandwidth (P 640 / 800) with under 10 %
#: step overshoot. The AX-12A and hobby servos have no PID gains to set.
PART_GAINS: dict[str, dict[str, int]] = {
    "xl430": {"position_p_gain": 1600, "position_d_gain": 1600},
    "xm430": {"position_p_gain": 1600, "position_d_gain": 1600},
}


class CompensatedController:
    """A pointing controller with latency compensation and rate feed-forward.

    Parameters
    ----------
    inner : gimbalkit.control.modes.PointingController
    compensation : Compensation
    step : float
        Look-ahead of the joint-rate estimate, s (a small step of the predicted motion).
    """

    def __init__(self, inner, compensation: Compensation, step: float = 0.005):
        self.inner = inner
        self.rig = inner.rig
        self.mode = inner.mode
        self.compensation = compensation
        self.step_s = float(step)
        self.rate = (0.0, 0.0, 0.0)
        #: Last joint-rate feed-forward applied (pan, tilt), rad/s.
        self.joint_rate = (0.0, 0.0)

    @property
    def joints(self):
        """The inner controller's joints (rad)."""
        return self.inner.joints

    def set_rate(self, rate) -> None:
        """The base's bias-corrected gyro rate, sensor frame, rad/s, shape (3,)."""
        self.rate = (float(rate[0]), float(rate[1]), float(rate[2]))

    def reset(self, joints=(0.0, 0.0)) -> None:
        """As :meth:`PointingController.reset`; forgets the rate."""
        self.inner.reset(joints)
        self.rate = (0.0, 0.0, 0.0)
        self.joint_rate = (0.0, 0.0)

    def step(self, t: float, dt: float, q_world_sensor):
        """One cycle: the inner step on the predicted attitude, then the joint lead.

        Parameters and return as :meth:`PointingController.step`.
        """
        from gimbalkit.control.modes import ControlOutput

        c = self.compensation
        q_pred = predict_attitude(q_world_sensor, self.rate, c.latency)
        out = self.inner.step(t + c.latency, dt, q_pred)
        lead_pan, lead_tilt = c.lead
        if lead_pan == 0.0 and lead_tilt == 0.0:
            return out
        h = self.step_s
        q_next = predict_attitude(q_pred, self.rate, h)
        ik = self.rig.point_in_world(self.rig.base_in_world(q_next), out.commanded, (out.pan, out.tilt))
        if ik.singular or ik.clamped:
            self.joint_rate = (0.0, 0.0)
            return out
        rp = math.remainder(ik.pan - out.pan, 2.0 * math.pi) / h
        rt = (ik.tilt - out.tilt) / h
        self.joint_rate = (rp, rt)
        pan = self.rig.pan_range.clamp(out.pan + lead_pan * rp)
        tilt = self.rig.tilt_range.clamp(out.tilt + lead_tilt * rt)
        return ControlOutput(pan, tilt, self.rig.to_servo(pan, tilt), out.target, out.commanded, out.ik)


__all__ = ["CompensatedController", "Compensation", "PART_DEFAULTS", "PART_GAINS", "predict_attitude"]
