"""Device clocks: unwrap a wrapping microsecond counter, and map device time to host time.

A microcontroller stamps each sample at data-ready with its own clock; the host receives
it later, after a variable delay (UART, USB polling every 1 ms or the FTDI latency timer's
16 ms, scheduler), often in bursts. Stamping samples with the host's receive time puts
that jitter into every dt. Instead, :class:`DeviceClockMapper` estimates the line

    host_time ≈ device_time + offset + drift · (device_time − d₀)

from the *smallest* observed delays, which are the ones closest to the true transfer time:
each block of observations contributes its minimum ``host − device``, and the line is the
lower envelope of those minima chosen as by Moon, Skelly & Towsley, "Estimation and removal
of clock skew from network delay measurements", IEEE INFOCOM 1999 (the edge of the lower
convex hull that spans the mean device time, which solves their linear program). Mapped
times then follow the device's own spacing, smooth whatever the transport does.
"""

from __future__ import annotations

from collections import deque


class ClockUnwrapper:
    """Turn a wrapping unsigned counter into a monotonic unbounded one.

    Parameters
    ----------
    bits : int
        Counter width (32 for the bridge's ``t_us``: wraps every 2³² µs ≈ 71.6 min).

    Notes
    -----
    Each step is taken as the signed difference modulo 2^bits, so a wrap between two
    readings is unwrapped as long as readings come less than half a period apart, and a
    small step backwards (a frame stamped slightly earlier than the previous) stays small.
    """

    def __init__(self, bits: int = 32) -> None:
        self._mod = 1 << bits
        self._half = 1 << (bits - 1)
        self._last_raw: int | None = None
        self._value = 0

    def reset(self) -> None:
        """Forget the history (after a device reset); the next reading starts afresh."""
        self._last_raw = None
        self._value = 0

    def unwrap(self, raw: int) -> int:
        """Unwrapped value of counter reading ``raw`` (same units as the counter)."""
        if self._last_raw is None:
            self._value = raw
        else:
            delta = ((raw - self._last_raw + self._half) % self._mod) - self._half
            self._value += delta
        self._last_raw = raw
        return self._value


def lower_envelope_line(points: list[tuple[float, float]]) -> tuple[float, float]:
    """Line under all ``points`` minimising the summed vertical distance to them.

    Parameters
    ----------
    points : list of (x, y)
        At least one point, sorted by x, distinct x.

    Returns
    -------
    (slope, intercept) : tuple of float
        ``y ≈ intercept + slope · x`` with every point on or above the line.

    Notes
    -----
    Moon et al. (1999): the optimum of ``min Σ (yᵢ − a xᵢ − b)`` subject to
    ``yᵢ ≥ a xᵢ + b`` lies on the lower convex hull, on the edge whose x-range contains
    the mean of the xᵢ. With one point the slope is 0.
    """
    if len(points) == 1:
        return 0.0, points[0][1]
    hull: list[tuple[float, float]] = []
    for p in points:  # Andrew's monotone chain, lower half
        while len(hull) >= 2:
            (x1, y1), (x2, y2) = hull[-2], hull[-1]
            if (x2 - x1) * (p[1] - y1) - (y2 - y1) * (p[0] - x1) <= 0:
                hull.pop()
            else:
                break
        hull.append(p)
    if len(hull) == 1:
        return 0.0, hull[0][1]
    mean_x = sum(p[0] for p in points) / len(points)
    for (x1, y1), (x2, y2) in zip(hull, hull[1:]):  # noqa: B007 (the segment found is used after the loop)
        if x2 >= mean_x:
            break
    slope = (y2 - y1) / (x2 - x1)
    return slope, y1 - slope * x1


class DeviceClockMapper:
    """Map device timestamps to host time by minimum-delay tracking with drift estimation.

    Parameters
    ----------
    block_s : float
        Device-time length of one block; each block contributes its minimum delay.
    window_s : float
        Blocks older than this (device time) are forgotten, so the estimate follows a
        drift that itself changes with temperature.
    min_span_s : float
        Drift is estimated only once the blocks span this long; before that it is 0.
    max_drift : float
        Bound on the estimated drift (dimensionless; 0.01 = 1 %, since Uno-class boards
        run on a ceramic resonator rated ±0.5 %).
    max_slew : float
        Rate (seconds per second of device time) at which a change of the estimate is
        folded into the output, so that mapped times stay smooth when the estimate moves.

    Notes
    -----
    Mapped times never decrease, and never lie after the host time given with the same
    sample (a sample cannot arrive before it was taken) unless keeping them in order
    requires it.
    """

    def __init__(
        self,
        block_s: float = 0.5,
        window_s: float = 30.0,
        min_span_s: float = 1.0,
        max_drift: float = 0.01,
        max_slew: float = 1e-3,
    ) -> None:
        self.block_s = block_s
        self.window_s = window_s
        self.min_span_s = min_span_s
        self.max_drift = max_drift
        self.max_slew = max_slew
        self.reset()

    def reset(self) -> None:
        """Forget everything (after a device reset or a reconnect)."""
        self._blocks: deque[tuple[float, float]] = deque()
        self._block_start: float | None = None
        self._block_min: tuple[float, float] | None = None
        self._slope = 0.0
        self._intercept = 0.0
        self._have_line = False
        self._correction = 0.0
        self._last_device: float | None = None
        self._last_out: float | None = None

    @property
    def ready(self) -> bool:
        """True once at least one observation has been made."""
        return self._have_line

    @property
    def drift(self) -> float:
        """Estimated host-minus-device clock rate difference (0.0001 = 100 ppm)."""
        return self._slope

    @property
    def offset(self) -> float:
        """Estimated ``host − device`` at the last observed device time, seconds."""
        if self._last_device is None:
            return 0.0
        return self._line(self._last_device)

    def _line(self, device_s: float) -> float:
        return self._intercept + self._slope * device_s

    def _refit(self) -> None:
        pts = list(self._blocks)
        if self._block_min is not None:
            pts.append(self._block_min)
        if pts[-1][0] - pts[0][0] < self.min_span_s:
            # Too short to see drift: a level line at the smallest delay.
            d_min = min(pts, key=lambda p: p[1])
            slope, intercept = 0.0, d_min[1]
        else:
            slope, intercept = lower_envelope_line(pts)
            if abs(slope) > self.max_drift:
                slope = max(-self.max_drift, min(self.max_drift, slope))
                intercept = min(y - slope * x for x, y in pts)
        self._slope, self._intercept = slope, intercept

    def map(self, device_s: float, host_s: float) -> float:
        """Observe one (device, host receive) time pair and return the mapped host time.

        Parameters
        ----------
        device_s : float
            Unwrapped device timestamp, seconds.
        host_s : float
            Host time at which the frame was received, seconds (same clock as the output).
            For a frame that arrived in a burst, pass the burst's arrival time minus the
            device time between this frame and the burst's newest one.

        Returns
        -------
        float
            Host time at which the sample was taken, seconds.
        """
        r = host_s - device_s
        refit = False
        if self._block_start is None:
            self._block_start = device_s
        if device_s - self._block_start >= self.block_s:
            if self._block_min is not None:
                self._blocks.append(self._block_min)
            self._block_start = device_s
            self._block_min = None
            while self._blocks and device_s - self._blocks[0][0] > self.window_s:
                self._blocks.popleft()
            refit = True
        if self._block_min is None or r < self._block_min[1]:
            self._block_min = (device_s, r)
            if not self._have_line or r < self._line(device_s):
                refit = True
        if refit:
            old = self._line(device_s) if self._have_line else r
            self._refit()
            if self._have_line:
                # Keep the output continuous; the step is paid off by the slew below.
                self._correction += old - self._line(device_s)
            self._have_line = True
        if self._last_device is not None:
            allowed = self.max_slew * max(0.0, device_s - self._last_device)
            c = self._correction
            self._correction = c - allowed if c > allowed else (c + allowed if c < -allowed else 0.0)
        out = device_s + self._line(device_s) + self._correction
        if out > host_s:
            # Causality: the sample was taken before it arrived.
            self._correction -= out - host_s
            out = host_s
        if self._last_out is not None and out < self._last_out:
            out = self._last_out
        self._last_device = device_s
        self._last_out = out
        return out

    def to_host(self, device_s: float) -> float:
        """Host time of device time ``device_s`` by the current estimate (no observation)."""
        return device_s + self._line(device_s) + self._correction
