"""``log:`` sources: replay a recording (MCAP, CSV, BROAD) through the Source interface.

``log:run.mcap`` replays at the recorded rate (samples become available when their time
comes, relative to when the source was opened); ``log:run.mcap?speed=4`` four times
faster; ``log:run.mcap?speed=max`` as fast as the reader asks. ``?loop=1`` starts over at
the end instead of raising :class:`EOFError`. A truncated log replays up to its cut (the
reader's warning is kept in ``info.extra["warnings"]``).
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from gimbalkit.devices.registry import Scheme, register_scheme
from gimbalkit.devices.sample import Sample
from gimbalkit.devices.source import Source
from gimbalkit.devices.uri import Param, flag, number
from gimbalkit.logs.recording import Recording


class LogSource(Source):
    """Replay a :class:`~gimbalkit.logs.recording.Recording` file as a sample source.

    Parameters
    ----------
    path : str or os.PathLike
        Any file :func:`~gimbalkit.logs.recording.read_recording` reads.
    speed : float
        Replay speed factor (1 = recorded rate); ``math.inf`` = as fast as possible.
    loop : bool
        Start over at the end instead of ending.
    clock : callable, optional
        Monotonic time source, s (default :func:`time.monotonic`); injected in tests.
    batch : int
        At most this many samples per :meth:`read` when replaying as fast as possible.
    """

    def __init__(self, path, speed: float = 1.0, loop: bool = False, clock=None, batch: int = 64):
        super().__init__()
        if not (speed > 0):
            raise ValueError(f"log replay speed must be > 0 (or 'max'), got {speed!r}")
        self.path = path
        self.speed = float(speed)
        self.loop = bool(loop)
        self.clock = clock or time.monotonic
        self.batch = int(batch)
        self._rec: Recording | None = None
        self._i = 0
        self._t_open = 0.0
        self._t_shift = 0.0

    def open(self) -> LogSource:
        from gimbalkit.logs.recording import read_recording

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # kept in info below
            rec = self._rec = read_recording(self.path)
        self.info.chip = "log"
        self.info.rate_hz = float(rec.rate)
        self.info.extra = {"path": str(self.path), "samples": len(rec), "warnings": list(rec.warnings)}
        self._i = 0
        self._t_open = self.clock()
        self._t_shift = self._t_open - float(rec.t[0])
        return self

    def close(self) -> None:
        self._rec = None

    def _opened(self) -> Recording:
        """The recording of an opened source."""
        if self._rec is None:
            raise EOFError("log source is closed")
        return self._rec

    def _sample(self, i: int) -> Sample:
        rec = self._opened()
        mag = None
        if rec.mag is not None and np.all(np.isfinite(rec.mag[i])):
            mag = rec.mag[i].copy()
        return Sample(
            t=float(rec.t[i]) + self._t_shift, gyr=rec.gyr[i].copy(), acc=rec.acc[i].copy(), mag=mag, seq=i
        )

    def _due(self, i: int) -> float:
        """Clock time at which sample i becomes available."""
        rec = self._opened()
        return self._t_open + (float(rec.t[i]) - float(rec.t[0])) / self.speed

    def read(self, timeout: float | None = None) -> list[Sample]:
        if self._rec is None:
            raise EOFError("log source is closed")
        n = len(self._rec)
        if self._i >= n:
            if not self.loop:
                raise EOFError(f"{self.path}: end of log ({n} samples)")
            # Start over, continuing the time line one sample period later.
            rec = self._opened()
            span = float(rec.t[-1] - rec.t[0]) + 1.0 / rec.rate
            self._t_shift += span
            self._t_open += span / self.speed
            self._i = 0
        if math.isinf(self.speed):
            j = min(n, self._i + self.batch)
        else:
            now = self.clock()
            if self._due(self._i) > now:
                if timeout == 0:
                    return []
                wait = self._due(self._i) - now
                if timeout is not None:
                    wait = min(wait, timeout)
                time.sleep(max(0.0, wait))
                now = self.clock()
            t_rel = (now - self._t_open) * self.speed + float(self._opened().t[0])
            j = int(np.searchsorted(self._opened().t, t_rel, side="right"))
            j = max(j, self._i) if self._due(self._i) <= now else self._i
        out = [self._sample(i) for i in range(self._i, j)]
        self.counters.frames += len(out)
        self._i = j
        return out


def _log_target(target: str) -> dict:
    if not target:
        raise ValueError("log source needs a file: log:PATH[?speed=1|max]")
    return {"path": target}


def _speed(text: str) -> float:
    """A replay speed: a positive number, or ``max`` (as fast as read)."""
    if text == "max":
        return math.inf
    speed = number(text)
    if not speed > 0:
        raise ValueError("expected a positive number or 'max'")
    return speed


register_scheme(
    Scheme(
        "log",
        "source",
        LogSource,
        _log_target,
        {"speed": Param(_speed), "loop": Param(flag)},
        inject=("clock",),
    )
)

__all__ = ["LogSource"]
