"""Rate- and acceleration-limited slerp toward a moving target orientation.

The commanded orientation ``q`` moves along the great arc (slerp) toward the target, at an
angular speed ``ω`` that never exceeds ``max_rate`` and changes by at most
``max_accel · dt`` per step. The speed follows the classic trapezoidal profile: it
accelerates at ``max_accel`` up to the smaller of ``max_rate`` and the braking speed
``sqrt(2 · max_accel · θ)`` for the remaining angle ``θ``, so it cruises at constant angular
velocity along the arc and arrives without overshoot. A target that moves re-aims the arc
each step; the bound applies to the speed along the arc (turning the arc's direction is
not limited — the controller's targets change smoothly).
"""

from __future__ import annotations

import math

from gimbalkit.control.kinematics import _qnormalize


def _slerp_toward(q, target, step_angle: float, theta: float):
    """Rotate q toward target by ``step_angle`` (rad) out of the remaining ``theta``."""
    if theta <= 1e-12 or step_angle >= theta:
        return target
    w1, x1, y1, z1 = q
    w2, x2, y2, z2 = target
    dot = w1 * w2 + x1 * x2 + y1 * y2 + z1 * z2
    if dot < 0.0:  # shortest arc: q and -q are the same rotation
        w2, x2, y2, z2, dot = -w2, -x2, -y2, -z2, -dot
    # Half-angle slerp: the rotation angle θ is twice the quaternion arc Ω.
    omega = 0.5 * theta
    frac = step_angle / theta
    s = math.sin(omega)
    a = math.sin((1.0 - frac) * omega) / s
    b = math.sin(frac * omega) / s
    return _qnormalize((a * w1 + b * w2, a * x1 + b * x2, a * y1 + b * y2, a * z1 + b * z2))


def rotation_angle(p, q) -> float:
    """Angle, rad in [0, π], of the rotation taking p to q (unit 4-tuples)."""
    # Angle of p* ⊗ q from atan2(|vector part|, |scalar part|): accurate for small angles,
    # where 2·acos(dot) loses half the digits.
    w = p[0] * q[0] + p[1] * q[1] + p[2] * q[2] + p[3] * q[3]
    x = p[0] * q[1] - p[1] * q[0] - p[2] * q[3] + p[3] * q[2]
    y = p[0] * q[2] + p[1] * q[3] - p[2] * q[0] - p[3] * q[1]
    z = p[0] * q[3] - p[1] * q[2] + p[2] * q[1] - p[3] * q[0]
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))


class SlerpTrajectory:
    """Bounded-rate, bounded-acceleration slerp of a commanded orientation.

    Parameters
    ----------
    max_rate : float
        Angular speed bound, rad/s (> 0).
    max_accel : float
        Angular acceleration bound along the arc, rad/s² (> 0).
    """

    def __init__(self, max_rate: float, max_accel: float):
        if not (math.isfinite(max_rate) and max_rate > 0):
            raise ValueError(f"max_rate must be > 0 rad/s, got {max_rate!r}")
        if not (math.isfinite(max_accel) and max_accel > 0):
            raise ValueError(f"max_accel must be > 0 rad/s², got {max_accel!r}")
        self.max_rate = float(max_rate)
        self.max_accel = float(max_accel)
        self.q = None
        self.speed = 0.0

    def reset(self, q=None) -> None:
        """Start over at orientation ``q`` (or uninitialised) at rest."""
        self.q = None if q is None else _qnormalize(tuple(float(c) for c in q))
        self.speed = 0.0

    def step(self, target, dt: float):
        """Advance by ``dt`` seconds toward ``target`` and return the commanded orientation.

        Parameters
        ----------
        target : sequence of 4 floats
            Target orientation (unit quaternion).
        dt : float
            Time step, s (≥ 0).

        Returns
        -------
        tuple of 4 floats
            The new commanded orientation. The first call jumps to the target.
        """
        target = tuple(target)
        if self.q is None:
            self.q = _qnormalize(target)
            self.speed = 0.0
            return self.q
        if dt <= 0.0:
            return self.q
        theta = rotation_angle(self.q, target)
        brake = math.sqrt(2.0 * self.max_accel * theta)
        wanted = min(self.max_rate, brake)
        if wanted > self.speed:
            self.speed = min(wanted, self.speed + self.max_accel * dt)
        else:
            # Braking: stay on the braking curve (never slower than the bound allows).
            self.speed = max(wanted, self.speed - self.max_accel * dt)
        step = self.speed * dt
        if step >= theta:
            self.q = target
            self.speed = min(self.speed, theta / dt) if theta > 0 else 0.0
            if theta == 0.0:
                self.speed = 0.0
        else:
            self.q = _slerp_toward(self.q, target, step, theta)
        return self.q


__all__ = ["SlerpTrajectory", "rotation_angle"]
