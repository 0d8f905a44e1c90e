"""Pulse-width calibration of a hobby (RC) servo: the linear map between joint angle and
pulse width that the PCA9685 and bridge-board servo sinks share.

A hobby servo's horn angle is, to first order, linear in the width of its 50 Hz control
pulse; the calibration is the pulse width at each end of the travel and the joint angle
there (swap the angles for a servo mounted reversed).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from gimbalkit.devices.sink import JointLimits


class PulseCalibration:
    """Mixin for a servo description with the fields ``min_pulse_us``, ``max_pulse_us``
    (µs), ``angle_at_min_rad``, ``angle_at_max_rad`` (rad) and ``park_pulse_us`` (µs or
    None); gives the angle/pulse map and one validation of those fields."""

    min_pulse_us: float
    max_pulse_us: float
    angle_at_min_rad: float
    angle_at_max_rad: float
    park_pulse_us: float | None

    def _check_calibration(self, label: str, max_allowed_us: float = math.inf) -> None:
        """Raise ValueError, prefixed with ``label`` (which servo), on an unusable calibration."""
        if not 0 < self.min_pulse_us < self.max_pulse_us <= max_allowed_us:
            bound = "" if math.isinf(max_allowed_us) else f" <= {max_allowed_us:g}"
            raise ValueError(
                f"{label}: need 0 < min_pulse_us < max_pulse_us{bound}, "
                f"got {self.min_pulse_us}, {self.max_pulse_us}"
            )
        if self.angle_at_min_rad == self.angle_at_max_rad or not (
            math.isfinite(self.angle_at_min_rad) and math.isfinite(self.angle_at_max_rad)
        ):
            raise ValueError(f"{label}: the angles at min and max pulse must be finite and differ")
        if self.park_pulse_us is not None and not (
            self.min_pulse_us <= self.park_pulse_us <= self.max_pulse_us
        ):
            raise ValueError(
                f"{label}: park pulse {self.park_pulse_us} µs is outside "
                f"{self.min_pulse_us}-{self.max_pulse_us} µs"
            )

    @property
    def angle_range(self) -> tuple[float, float]:
        """(lowest, highest) reachable joint angle, rad."""
        return (
            min(self.angle_at_min_rad, self.angle_at_max_rad),
            max(self.angle_at_min_rad, self.angle_at_max_rad),
        )

    def pulse_for(self, angle_rad: float) -> float:
        """Pulse width, µs, for a joint angle, rad (linear between the calibrated ends)."""
        f = (angle_rad - self.angle_at_min_rad) / (self.angle_at_max_rad - self.angle_at_min_rad)
        return self.min_pulse_us + f * (self.max_pulse_us - self.min_pulse_us)

    def angle_for(self, pulse_us: float) -> float:
        """Joint angle, rad, that a pulse width commands (inverse of :meth:`pulse_for`)."""
        f = (pulse_us - self.min_pulse_us) / (self.max_pulse_us - self.min_pulse_us)
        return self.angle_at_min_rad + f * (self.angle_at_max_rad - self.angle_at_min_rad)


def joint_limits_within(
    names: Sequence[str], servos: Sequence[PulseCalibration], limits: Sequence[JointLimits] | None
) -> tuple[JointLimits, ...]:
    """Commanded-position limits for hobby servos, checked against their calibration.

    Parameters
    ----------
    names : sequence of str
        Joint names, one per servo (for the messages).
    servos : sequence of PulseCalibration
        The servos' calibrations.
    limits : sequence of JointLimits or None
        Limits, rad; None gives each servo its full calibrated angle range.

    Returns
    -------
    tuple of JointLimits

    Raises
    ------
    ValueError
        A count that does not match the servos, or limits outside a servo's range.
    """
    if limits is None:
        limits = [JointLimits(*s.angle_range) for s in servos]
    limits = tuple(limits)
    if len(limits) != len(servos):
        raise ValueError(f"{len(limits)} limits for {len(servos)} servos")
    for name, servo, lim in zip(names, servos, limits):
        lo, hi = servo.angle_range
        if lim.lower < lo - 1e-12 or lim.upper > hi + 1e-12:
            raise ValueError(
                f"joint {name!r}: its limits need servo travel {math.degrees(lim.lower):.1f}.."
                f"{math.degrees(lim.upper):.1f}°, the servo spans only "
                f"{math.degrees(lo):.1f}..{math.degrees(hi):.1f}° (widen range_deg "
                "or narrow the joint's limits)"
            )
    return limits
