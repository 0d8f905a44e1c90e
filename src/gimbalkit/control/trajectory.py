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

from gimbalkit.quat import angle_between_s, normalize_s, slerp_s

#: Angle, rad in [0, π], of the rotation taking unit 4-tuple ``p`` to ``q``:
#: :func:`gimbalkit.quat.angle_between_s`, ``rotation_angle(p, q)``.
rotation_angle = angle_between_s


def _slerp_toward(q, target, step_angle: float, theta: float):
    """Rotate q toward target by ``step_angle`` (rad) out of the remaining rotation angle ``theta``."""
    if theta <= 1e-12 or step_angle >= theta:
        return target
    # The fraction of the arc is that of the rotation angle (twice the arc on S³).
    return normalize_s(slerp_s(q, target, step_angle / theta))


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
        self.q = None if q is None else normalize_s(tuple(float(c) for c in q))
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
            self.q = normalize_s(target)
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
