"""The dead-man rule as a state machine: no input for a timeout while moving → hold.

No clock of its own: the caller passes the loop's time (s) to every call, so a run on a
simulated clock trips at the same cycle every time.
"""

from __future__ import annotations

import math


class DeadMan:
    """Trips once when a non-zero rate has had no input for ``timeout`` s.

    Parameters
    ----------
    timeout : float
        s without input after which a moving camera is stopped (> 0).

    Attributes
    ----------
    trips : int
        How many times it has tripped.
    tripped : bool
        True from a trip until the next input.
    """

    def __init__(self, timeout: float):
        if not (math.isfinite(timeout) and timeout > 0):
            raise ValueError(f"dead-man timeout must be > 0 s, got {timeout!r}")
        self.timeout = float(timeout)
        self.last_input: float | None = None
        self.trips = 0
        self.tripped = False

    def touch(self, t: float) -> None:
        """Input arrived at time ``t`` (s): restart the timer, clear a trip."""
        self.last_input = float(t)
        self.tripped = False

    def check(self, t: float, moving: bool) -> bool:
        """Whether the rule trips at time ``t`` (s): True once per silence, while ``moving``.

        Parameters
        ----------
        t : float
            Now, s, on the same clock as :meth:`touch`.
        moving : bool
            Whether a non-zero rate is commanded (a still camera needs no dead-man).
        """
        if not moving or self.tripped:
            return False
        if self.last_input is None:
            self.last_input = float(t)  # moving before any input: count from now
            return False
        if t - self.last_input >= self.timeout:
            self.tripped = True
            self.trips += 1
            return True
        return False


__all__ = ["DeadMan"]
