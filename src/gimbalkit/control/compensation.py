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
  inverse kinematics one small step along the predicted motion), plus those of the
  commanded pointing's own motion (a moving target: its change over the last cycle),
  lead the position goal by ``lead`` seconds per joint, so the servo's lag is cancelled
  instead of showing up as pointing error.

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


#: Documented per-part defaults (``rig.toml`` ``[servos.tuning]`` may override), as
#: ``gimbalkit tune --part KEY`` measures them at 200 Hz with a 120 g camera 15 mm off the
#: axis and the gains of :data:`PART_GAINS`. Lead: the steady lag behind a ramp, less the
#: loop's hold and the bus delay or mean pulse-frame wait. Its order of magnitude is the
#: proportional loop's ``1/Kv``: on a Dynamixel X ``885 / (ω0 · KPP · 651.9 ticks/rad)``
#: (no-load ω0 at 12 V from the e-Manual, KPP = P/128: 42 ms at the XL430's factory P
#: 640, 11 ms at P 2400), on the AX-12A its Compliance Slope of 32 ticks (26 ms), on a
#: hobby servo its full-drive error over the datasheet's no-load speed (s/60°). Latency:
#: the host's delays (IMU sample age and compute, ~2 ms; the hold over one period,
#: 2.5 ms), the bus (~1.2 ms) or the mean wait for the next 20 ms pulse frame (10 ms), and
#: the servo's phase at 4 Hz beyond the lead (its second-order part).
PART_DEFAULTS: dict[str, Compensation] = {
    "xl430": Compensation(latency=0.0071, lead=(0.0117, 0.0117)),
    "xm430": Compensation(latency=0.0072, lead=(0.0154, 0.0154)),
    "ax12": Compensation(latency=0.0191, lead=(0.0266, 0.0266)),
    "sg90": Compensation(latency=0.0145, lead=(0.0259, 0.0259)),
    "mg996r": Compensation(latency=0.0145, lead=(0.0165, 0.0165)),
    "digital-hs": Compensation(latency=0.0152, lead=(0.0004, 0.0004)),
}

#: Recommended position-loop gains on a gimbal (X series, raw control-table units), as
#: ``gimbalkit tune`` proposes them on the simulated servo with a 120 g camera: P 2400
#: and D 3200 give a −3 dB bandwidth of ~13 Hz against ~5 Hz for the factory P 640 /
#: D 0, with about 1 % step overshoot. The AX-12A and hobby servos have no PID gains.
PART_GAINS: dict[str, dict[str, int]] = {
    "xl430": {"position_p_gain": 2400, "position_d_gain": 3200},
    "xm430": {"position_p_gain": 2400, "position_d_gain": 3200},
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
        self.compensation = compensation
        self.step_s = float(step)
        self.rate = (0.0, 0.0, 0.0)
        #: Last joint-rate feed-forward applied (pan, tilt), rad/s.
        self.joint_rate = (0.0, 0.0)
        self._prev_commanded: tuple | None = None

    @property
    def joints(self):
        """The inner controller's joints (rad)."""
        return self.inner.joints

    @property
    def mode(self):
        """The inner controller's mode; setting it switches the inner controller (the manual
        pilot and the ROS 2 mode topic switch modes through whichever controller the loop has)."""
        return self.inner.mode

    @mode.setter
    def mode(self, mode) -> None:
        self.inner.mode = mode

    def set_rate(self, rate) -> None:
        """The base's bias-corrected gyro rate, sensor frame, rad/s, shape (3,)."""
        self.rate = (float(rate[0]), float(rate[1]), float(rate[2]))

    def reset(self, joints=(0.0, 0.0)) -> None:
        """As :meth:`PointingController.reset`; forgets the rate."""
        self.inner.reset(joints)
        self.rate = (0.0, 0.0, 0.0)
        self.joint_rate = (0.0, 0.0)
        self._prev_commanded = None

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
        prev, self._prev_commanded = self._prev_commanded, out.commanded
        if ik.singular or ik.clamped:
            self.joint_rate = (0.0, 0.0)
            return out
        rp = math.remainder(ik.pan - out.pan, 2.0 * math.pi) / h
        rt = (ik.tilt - out.tilt) / h
        if prev is not None and dt > 0.0:
            # The commanded pointing's own motion (a moving target): the joints that held
            # last cycle's command at this attitude, differenced over the cycle.
            ik0 = self.rig.point_in_world(self.rig.base_in_world(q_pred), prev, (out.pan, out.tilt))
            if not (ik0.singular or ik0.clamped):
                rp += math.remainder(out.pan - ik0.pan, 2.0 * math.pi) / dt
                rt += (out.tilt - ik0.tilt) / dt
        self.joint_rate = (rp, rt)
        pan = self.rig.pan_range.clamp(out.pan + lead_pan * rp)
        tilt = self.rig.tilt_range.clamp(out.tilt + lead_tilt * rt)
        return ControlOutput(pan, tilt, self.rig.to_servo(pan, tilt), out.target, out.commanded, out.ik)


__all__ = ["CompensatedController", "Compensation", "PART_DEFAULTS", "PART_GAINS", "predict_attitude"]
