"""Clocks for the simulated buses: a virtual one for instant tests, a wall clock for demos."""

from __future__ import annotations

import threading
import time


class VirtualClock:
    """Simulated time that only moves when someone sleeps on it.

    Pass ``clock.sleep`` to a driver and ``clock.now`` to a source: a 100 ms reset wait or a
    1 kHz poll loop then costs no real time, and the register models see the waits.

    Parameters
    ----------
    start : float
        Initial time, s.
    """

    def __init__(self, start: float = 0.0) -> None:
        self.t = float(start)
        # A bus twin's serving thread and its client both advance one clock (the Dynamixel
        # twin in fast-forward): ``+=`` is a read and a write, so two threads could lose one.
        self._lock = threading.Lock()

    def now(self) -> float:
        """Current simulated time, s."""
        return self.t

    def sleep(self, seconds: float) -> None:
        """Advance simulated time by ``seconds`` (negative values are ignored)."""
        if seconds > 0:
            with self._lock:
                self.t += float(seconds)

    advance = sleep


class WallClock:
    """Real time (``time.monotonic``) for interactive use of the simulators."""

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def now(self) -> float:
        """Seconds since this clock was made."""
        return time.monotonic() - self._t0

    def sleep(self, seconds: float) -> None:
        """Really sleep."""
        if seconds > 0:
            time.sleep(seconds)
