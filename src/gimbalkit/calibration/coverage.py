"""How much of the sphere of directions a calibration's data cover.

The sphere is cut into 100 regions of equal area, laid out as in Stoffregen's MotionCal
(``quality.c``): one polar cap on each side beyond ±78.52° latitude, 15 regions on each
side between 42.84° and 78.52°, and 34 on each side within ±42.84°. Each region spans
0.02 of a hemisphere's area (sin 78.52° ≈ 0.980, sin 42.84° ≈ 0.680: 0.020 / 15 × 0.300 /
34 × 0.680 per region). *Coverage* is the share of regions that hold at least one
direction: 1.0 for a complete tumble, about 0.3 for a level turn with small tilts. Latitude
and longitude are those of the direction in the sensor frame (``z`` the pole).
"""

from __future__ import annotations

import math

import numpy as np

from gimbalkit.errors import GimbalkitError

__all__ = ["AXES", "REGIONS", "InsufficientCoverage", "coverage", "missing_axes", "region_counts"]

#: Number of equal-area regions.
REGIONS = 100
_CAP = math.radians(78.52)
_MID = math.radians(42.84)
_N_MID, _N_LOW = 15, 34

#: The six sensor-axis directions that :func:`missing_axes` checks, by name.
AXES = {
    "+x": (1.0, 0.0, 0.0),
    "-x": (-1.0, 0.0, 0.0),
    "+y": (0.0, 1.0, 0.0),
    "-y": (0.0, -1.0, 0.0),
    "+z": (0.0, 0.0, 1.0),
    "-z": (0.0, 0.0, -1.0),
}


class InsufficientCoverage(GimbalkitError, ValueError):
    """The data do not cover enough directions (or poses) to fit a calibration.

    Attributes
    ----------
    missing : list of str
        The sensor-axis directions (``"+x"`` ... ``"-z"``) with no data near them.
    coverage : float
        The share of the sphere covered, in [0, 1].
    """

    def __init__(self, message: str, missing: list[str] | None = None, coverage: float = 0.0):
        super().__init__(message)
        self.missing = list(missing or [])
        self.coverage = float(coverage)


def region_index(directions: np.ndarray) -> np.ndarray:
    """The region (0..99) each direction falls in.

    Parameters
    ----------
    directions : numpy.ndarray, shape (N, 3)
        Non-zero vectors in the sensor frame (need not be unit).

    Returns
    -------
    numpy.ndarray of int, shape (N,)
    """
    d = np.asarray(directions, dtype=np.float64)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    lat = np.arcsin(np.clip(d[:, 2], -1.0, 1.0))
    lon = np.mod(np.arctan2(d[:, 1], d[:, 0]), 2.0 * math.pi)
    north = lat >= 0.0
    a = np.abs(lat)
    idx = np.empty(len(d), dtype=np.int64)
    # Per hemisphere: 0 = cap, 1..15 = middle band, 16..49 = low band.
    cap = a > _CAP
    mid = (a > _MID) & ~cap
    low = ~(cap | mid)
    idx[cap] = 0
    idx[mid] = 1 + np.minimum((lon[mid] / (2 * math.pi) * _N_MID).astype(np.int64), _N_MID - 1)
    idx[low] = 1 + _N_MID + np.minimum((lon[low] / (2 * math.pi) * _N_LOW).astype(np.int64), _N_LOW - 1)
    return np.where(north, idx, idx + REGIONS // 2)


def region_counts(directions: np.ndarray) -> np.ndarray:
    """How many directions fall in each of the :data:`REGIONS` regions, shape (100,)."""
    return np.bincount(region_index(directions), minlength=REGIONS)


def coverage(directions: np.ndarray) -> float:
    """The share of the sphere's equal-area regions holding at least one direction, in [0, 1].

    Parameters
    ----------
    directions : numpy.ndarray, shape (N, 3)
        Non-zero vectors in the sensor frame.
    """
    if len(directions) == 0:
        return 0.0
    return float(np.count_nonzero(region_counts(directions))) / REGIONS


def missing_axes(directions: np.ndarray, within_deg: float = 45.0) -> list[str]:
    """The sensor-axis directions (``"+x"`` … ``"-z"``) with no direction within ``within_deg``.

    Parameters
    ----------
    directions : numpy.ndarray, shape (N, 3)
        Non-zero vectors in the sensor frame.
    within_deg : float
        Angular radius, degrees.
    """
    d = np.asarray(directions, dtype=np.float64)
    if len(d) == 0:
        return list(AXES)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    cos_lim = math.cos(math.radians(within_deg))
    return [name for name, axis in AXES.items() if not np.any(d @ np.asarray(axis) >= cos_lim)]
