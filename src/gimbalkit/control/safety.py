"""Failsafe policy of the control loop: what happens when the IMU or the servos are lost.

The policy follows a flight stack's failsafes: the loop first *holds* (no new command),
then escalates after a timeout, and every failsafe is recorded as an event
``{t, reason, action}`` in the loop's report and in the log.

IMU lost (no sample for the source's stale timeout)
    hold at once; after ``failsafe_timeout`` s still without samples, one of

    * ``park``: ramp the joints to the park angles at ``park_rate`` and stay there;
    * ``torque-off``: switch the servos' torque off (``sink.torque_off()``, else the
      sink's configured safe state);
    * ``exit``: end the run (the sink goes to its safe state as on every exit);
    * ``hold``: never escalate.

    When samples flow again the loop resumes (torque back on first after ``torque-off``,
    the trajectory restarted from where the joints were sent) and records a ``resume``.

Servo read-back lost or a hardware alert
    ``max_servo_errors`` consecutive failed read-backs (or writes), or one hardware alert
    (e.g. overload: the servo goes limp), end the run: the rig goes to its safe state and
    the report says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Escalations of a lost IMU after the failsafe timeout.
IMU_LOST_ACTIONS = ("hold", "park", "torque-off", "exit")


@dataclass(frozen=True)
class SafetyPolicy:
    """Failsafe settings of one run (``[safety]`` in ``rig.toml``).

    Attributes
    ----------
    imu_lost : str
        Escalation after ``failsafe_timeout`` s without IMU samples: one of
        :data:`IMU_LOST_ACTIONS`.
    failsafe_timeout : float
        s of holding (counted from the last sample) before the escalation.
    park : tuple of float or None
        Park positions in the sink's (servo) radians; None: every joint at 0.
    park_rate : float
        Largest park ramp speed, rad/s.
    max_servo_errors : int
        Consecutive failed servo read-backs (timeouts, corrupt replies) or failed writes
        that end the run; a hardware alert ends it at once.
    safe_state_timeout : float
        s the safe-state attempt at the end of a run may take; past it the run ends
        anyway and reports the safe state as not confirmed.
    """

    imu_lost: str = "park"
    failsafe_timeout: float = 2.0
    park: tuple[float, ...] | None = None
    park_rate: float = 0.5
    max_servo_errors: int = 10
    safe_state_timeout: float = 2.0

    def __post_init__(self):
        if self.imu_lost not in IMU_LOST_ACTIONS:
            raise ValueError(f"imu_lost must be one of {', '.join(IMU_LOST_ACTIONS)}, got {self.imu_lost!r}")
        for name in ("failsafe_timeout", "park_rate", "safe_state_timeout"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if int(self.max_servo_errors) < 1:
            raise ValueError(f"max_servo_errors must be >= 1, got {self.max_servo_errors!r}")


@dataclass(frozen=True)
class FailsafeEvent:
    """One failsafe: when (loop clock, s), why, and what the loop did."""

    t: float
    reason: str
    action: str

    def as_dict(self) -> dict:
        """``{"t", "reason", "action"}``, JSON-ready (t rounded to 1 ms)."""
        return {"t": round(self.t, 3), "reason": self.reason, "action": self.action}


__all__ = ["FailsafeEvent", "IMU_LOST_ACTIONS", "SafetyPolicy"]
