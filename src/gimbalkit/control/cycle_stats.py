"""Per-cycle times in fixed memory: exact count, mean and max, percentiles from a histogram.

A loop that keeps one float per cycle grows without bound (23 MB/h at 200 Hz, 8 bytes
per cycle plus the list's own pointer). :class:`CycleTimes` keeps a fixed, log-spaced
histogram instead: bins grow by :data:`RATIO` (2 %) from :data:`LOW` (0.1 µs) to
:data:`HIGH` (100 s), ~1050 int64 counters (8.4 kB) whatever the run's length. A
percentile is reported as its bin's geometric centre, so it is within ±1 % of the true
value for every time inside the range (times below 0.1 µs count in the first bin, above
100 s in the last); the mean and the max are exact.
"""

from __future__ import annotations

import math

import numpy as np

#: Lowest and highest bin edges, s, and the ratio between neighbouring edges.
LOW = 1e-7
HIGH = 100.0
RATIO = 1.02
_LOG_RATIO = math.log(RATIO)
_NBINS = int(math.ceil(math.log(HIGH / LOW) / _LOG_RATIO))


class CycleTimes:
    """Streaming summary of durations (s): count, mean, max and percentiles.

    Examples
    --------
    >>> c = CycleTimes()
    >>> for d in (1e-3, 2e-3, 3e-3):
    ...     c.add(d)
    >>> c.count, round(c.mean, 6), c.max
    (3, 0.002, 0.003)
    """

    #: Relative resolution of :meth:`percentile` (half a bin).
    RESOLUTION = (RATIO - 1.0) / 2.0

    def __init__(self) -> None:
        self.counts = np.zeros(_NBINS, dtype=np.int64)
        self.count = 0
        self.total = 0.0
        self.max = 0.0

    def add(self, seconds: float) -> None:
        """Count one duration, s (negative or NaN durations count as 0)."""
        d = seconds if seconds > 0.0 else 0.0
        self.count += 1
        self.total += d
        if d > self.max:
            self.max = d
        k = int(math.log(d / LOW) / _LOG_RATIO) if d > LOW else 0
        self.counts[k if k < _NBINS else _NBINS - 1] += 1

    @property
    def mean(self) -> float:
        """Mean duration, s (NaN before the first)."""
        return self.total / self.count if self.count else math.nan

    def percentile(self, p: float) -> float:
        """The ``p``-th percentile (0-100), s, within :attr:`RESOLUTION` (NaN if empty)."""
        if not self.count:
            return math.nan
        rank = max(1, math.ceil(p / 100.0 * self.count))
        k = int(np.searchsorted(np.cumsum(self.counts), rank))
        centre = LOW * RATIO ** (k + 0.5)
        return min(centre, self.max)

    def summary_us(self) -> dict:
        """``compute_median_us``, ``compute_p99_us``, ``compute_mean_us``, ``compute_max_us``
        (None before the first cycle)."""
        if not self.count:
            return {
                k: None for k in ("compute_median_us", "compute_p99_us", "compute_mean_us", "compute_max_us")
            }
        return {
            "compute_median_us": self.percentile(50) * 1e6,
            "compute_p99_us": self.percentile(99) * 1e6,
            "compute_mean_us": self.mean * 1e6,
            "compute_max_us": self.max * 1e6,
        }


__all__ = ["CycleTimes", "HIGH", "LOW", "RATIO"]
