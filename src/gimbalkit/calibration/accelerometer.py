"""Accelerometer calibration from a stream held still in many orientations, no equipment.

Model (Tedaldi, Pretto, Menegatti, ICRA 2014, doi:10.1109/ICRA.2014.6907297):

    a_cal = matrix @ (a_raw − offset)

with ``matrix`` upper triangular: scale factors on the diagonal and the axes'
non-orthogonality above it. At rest ``‖a_cal‖ = g``, one equation per pose; nine unknowns
(3 offsets, 3 scales, 3 misalignments) need at least nine poses spread over the sphere of
gravity directions. The triangular form fixes the rotation the norm cannot see: the
calibrated x axis is the raw x axis, y lies in the raw x–y plane (Tedaldi's convention).
The poses are the means of the still intervals (:func:`~gimbalkit.calibration.rest.still_intervals`),
each one equation; for the count of *distinct* poses, intervals whose gravity directions lie
within :data:`MIN_POSE_SEPARATION_DEG` of an earlier one count once. Levenberg–Marquardt
minimises ``Σ (‖a_cal,k‖ − g)²``, started from the identity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gimbalkit.calibration.coverage import InsufficientCoverage, missing_axes
from gimbalkit.calibration.inputs import vectors
from gimbalkit.calibration.levenberg import levenberg_marquardt
from gimbalkit.calibration.rest import still_intervals

__all__ = ["GRAVITY", "MIN_POSES", "MIN_POSE_SEPARATION_DEG", "AccelCalibration", "fit_accelerometer"]

#: Standard gravity, m/s² (pass the local value as ``gravity=``: a 0.5 % error in g is a
#: 0.5 % error in every scale factor).
GRAVITY = 9.80665
#: Fewest distinct still poses accepted (nine unknowns, one equation per pose).
MIN_POSES = 9
#: Poses whose gravity directions are closer than this, degrees, count as one.
MIN_POSE_SEPARATION_DEG = 10.0
_UPPER = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


@dataclass
class AccelCalibration:
    """A fitted accelerometer calibration.

    Attributes
    ----------
    offset : numpy.ndarray, shape (3,)
        Zero-g offset, m/s², sensor frame.
    matrix : numpy.ndarray, shape (3, 3)
        Upper-triangular scale/misalignment matrix; ``a_cal = matrix @ (a_raw − offset)``.
    gravity : float
        The g it was fitted to, m/s².
    poses : numpy.ndarray, shape (P, 3)
        Mean raw specific force of each still interval used, m/s².
    intervals : list of (int, int)
        Sample ranges ``[start, stop)`` of those still intervals.
    residual : float
        RMS of ``‖a_cal‖ − g`` over the poses, m/s².
    """

    offset: np.ndarray
    matrix: np.ndarray
    gravity: float = GRAVITY
    poses: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    intervals: list = field(default_factory=list)
    residual: float = 0.0

    def apply(self, acc) -> np.ndarray:
        """Calibrated specific force, m/s², for raw ``acc`` of shape ``(..., 3)``."""
        a = np.asarray(acc, dtype=np.float64)
        if a.shape[-1:] != (3,):
            raise ValueError(f"acc must have shape (..., 3), got {a.shape}")
        return (a - self.offset) @ self.matrix.T


def distinct_poses(poses: np.ndarray) -> int:
    """How many of the pose directions lie at least MIN_POSE_SEPARATION_DEG from every earlier
    distinct one."""
    cos_sep = math.cos(math.radians(MIN_POSE_SEPARATION_DEG))
    seen: list[np.ndarray] = []
    for p in poses:
        d = p / np.linalg.norm(p)
        if all(d @ other < cos_sep for other in seen):
            seen.append(d)
    return len(seen)


def _residuals(poses: np.ndarray, g: float):
    def fun(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        o = theta[:3]
        t = np.zeros((3, 3))
        for k, (i, j) in enumerate(_UPPER):
            t[i, j] = theta[3 + k]
        d = poses - o
        u = d @ t.T
        rho = np.linalg.norm(u, axis=1)
        jac = np.empty((len(poses), 9))
        jac[:, :3] = -(u @ t) / rho[:, None]
        for k, (i, j) in enumerate(_UPPER):
            jac[:, 3 + k] = u[:, i] * d[:, j] / rho
        return (rho - g) / g, jac / g

    return fun


def fit_accelerometer(acc, *, rate: float, gyr=None, gravity: float = GRAVITY) -> AccelCalibration:
    """Fit offset and scale/misalignment from a stream held still in at least nine poses.

    Parameters
    ----------
    acc : array_like, shape (N, 3)
        Raw specific force, m/s², sensor frame.
    rate : float
        Sample rate, Hz.
    gyr : array_like, shape (N, 3), optional
        Angular rate, rad/s, sample-aligned; sharpens the still detection.
    gravity : float
        Local gravity, m/s².

    Returns
    -------
    AccelCalibration

    Raises
    ------
    InsufficientCoverage
        Fewer than :data:`MIN_POSES` distinct still poses, naming the gravity directions
        not yet visited.
    ValueError
        Wrong shapes, empty input, a bad rate; the message names the argument.
    """
    a = vectors(acc, "acc")
    g_arr = None if gyr is None else vectors(gyr, "gyr", rows=len(a), aligned_with="acc")
    if not (np.isfinite(rate) and rate > 0):
        raise ValueError(f"rate must be a positive number of Hz, got {rate!r}")
    if not (np.isfinite(gravity) and gravity > 0):
        raise ValueError(f"gravity must be a positive number of m/s², got {gravity!r}")
    intervals = still_intervals(a, float(rate), g_arr)
    poses = np.array([a[start:stop].mean(axis=0) for start, stop in intervals]).reshape(-1, 3)
    distinct = distinct_poses(poses)
    if distinct < MIN_POSES:
        missing = missing_axes(poses) if len(poses) else ["+x", "-x", "+y", "-y", "+z", "-z"]
        raise InsufficientCoverage(
            f"acc: found {distinct} distinct still poses (of {len(intervals)} still intervals ≥ 1 s), "
            f"need at least {MIN_POSES} at least {MIN_POSE_SEPARATION_DEG:.0f}° apart; hold the sensor "
            f"still for 2 s in more orientations"
            + (f", including with {', '.join(missing)} pointing up" if missing else ""),
            missing,
        )
    theta0 = np.concatenate([np.zeros(3), [1.0, 0.0, 0.0, 1.0, 0.0, 1.0]])
    res = levenberg_marquardt(_residuals(poses, float(gravity)), theta0, max_iter=200)
    t = np.zeros((3, 3))
    for k, (i, j) in enumerate(_UPPER):
        t[i, j] = res.x[3 + k]
    if np.any(np.diag(t) < 0):  # ‖T d‖ is blind to a row's sign: keep positive scales
        t = np.diag(np.sign(np.diag(t))) @ t
    cal = AccelCalibration(
        offset=res.x[:3], matrix=t, gravity=float(gravity), poses=poses, intervals=intervals
    )
    cal.residual = float(np.sqrt(np.mean((np.linalg.norm(cal.apply(poses), axis=1) - gravity) ** 2)))
    return cal
