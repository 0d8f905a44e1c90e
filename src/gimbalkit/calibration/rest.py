"""Still intervals in an IMU stream, for the multi-position accelerometer fit.

A sample is *still* when, over a centred window of :data:`WINDOW_S`, the accelerometer's
variance stays below a threshold and (with the gyro) the rate's magnitude stays below
:data:`GYR_STILL` — the windowed-variance detector of imu_tk (Tedaldi et al., ICRA 2014,
doi:10.1109/ICRA.2014.6907297) with Fusion's gyro gate (3 °/s). Runs of still samples at
least :data:`MIN_STILL_S` long are the intervals.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ACC_STD_STILL", "GYR_STILL", "MIN_STILL_S", "WINDOW_S", "still_intervals"]

#: Window of the variance test, s.
WINDOW_S = 0.5
#: Largest standard deviation of each accelerometer axis over the window, m/s².
ACC_STD_STILL = 0.08
#: Largest angular rate magnitude at rest, rad/s (3 °/s).
GYR_STILL = math.radians(3.0)
#: Shortest still interval kept, s.
MIN_STILL_S = 1.0


def _moving_std(x: np.ndarray, w: int) -> np.ndarray:
    """Per-axis standard deviation over a centred window of ``w`` samples (edges shrink)."""
    n = len(x)
    c1 = np.vstack([np.zeros((1, x.shape[1])), np.cumsum(x, axis=0)])
    c2 = np.vstack([np.zeros((1, x.shape[1])), np.cumsum(x * x, axis=0)])
    half = w // 2
    lo = np.clip(np.arange(n) - half, 0, n)
    hi = np.clip(np.arange(n) + half + 1, 0, n)
    cnt = (hi - lo)[:, None]
    mean = (c1[hi] - c1[lo]) / cnt
    var = (c2[hi] - c2[lo]) / cnt - mean * mean
    return np.sqrt(np.maximum(var, 0.0))


def still_intervals(
    acc: np.ndarray,
    rate: float,
    gyr: np.ndarray | None = None,
    *,
    acc_std: float = ACC_STD_STILL,
    gyr_max: float = GYR_STILL,
    min_duration: float = MIN_STILL_S,
) -> list[tuple[int, int]]:
    """Index ranges ``[start, stop)`` where the sensor was held still.

    Parameters
    ----------
    acc : numpy.ndarray, shape (N, 3)
        Specific force, m/s² (NaN rows count as moving).
    rate : float
        Sample rate, Hz.
    gyr : numpy.ndarray, shape (N, 3), optional
        Angular rate, rad/s.
    acc_std, gyr_max, min_duration : float
        Thresholds (m/s², rad/s, s); defaults as documented in the module.

    Returns
    -------
    list of (int, int)
    """
    w = max(3, int(round(WINDOW_S * rate)))
    finite = np.all(np.isfinite(acc), axis=1)
    a = np.where(finite[:, None], acc, 0.0)
    still = finite & np.all(_moving_std(a, w) < acc_std, axis=1)
    if gyr is not None:
        g = np.linalg.norm(gyr, axis=1)
        still &= np.isfinite(g) & (g < gyr_max)
    # Trim half a window at each end of a run: the window there already sees the motion.
    edges = np.flatnonzero(np.diff(np.concatenate([[0], still.astype(np.int8), [0]])))
    out = []
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        start, stop = start + w // 2, stop - w // 2
        if stop - start >= min_duration * rate:
            out.append((int(start), int(stop)))
    return out
