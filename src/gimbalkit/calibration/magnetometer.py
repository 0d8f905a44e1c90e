"""Magnetometer calibration: hard and soft iron from a tumble of the sensor.

Model (the one Adafruit's, Magneto's and NXP's tools store; see Ozyagcilar, NXP AN4246):

    m_cal = soft_iron @ (m_raw − hard_iron)

``hard_iron`` (µT) is the field fixed to the board (magnetised parts, the sensor's own
offset); ``soft_iron`` (3×3, symmetric positive definite, dimensionless) undoes the
induced distortion, scale errors and non-orthogonality. Magnetometer data alone fix only
the norm ``‖m_cal‖``: a rotation of ``m_cal`` would fit as well. The symmetric choice of
``soft_iron`` adds no rotation (the convention of ArduPilot, PX4, NXP and Magneto), and
its scale is chosen so that ``det(soft_iron) = 1`` (the distortion keeps the volume of the
field sphere), unless ``field_uT`` is given (a World Magnetic Model value): then
``‖m_cal‖ ≈ field_uT``.

The fit (:func:`fit_magnetometer`):

1. NaN rows are dropped and counted; a cloud whose smallest principal spread is below
   :data:`MIN_PLANARITY` of its largest (a level spin about one axis) is rejected.
2. Li & Griffiths' ellipsoid-specific algebraic fit on centred, scaled data starts it
   (the plain algebraic fit when that fails).
3. Levenberg–Marquardt refines hard iron and the symmetric shape on the geometric
   residual ``‖W (m − b)‖ − 1`` (maximum likelihood under isotropic noise).
4. Outliers (a disturbance during the dance) — residuals beyond :data:`OUTLIER_SIGMAS`
   robust standard deviations (1.4826 × median absolute deviation) — are removed and the
   fit repeated, at most three times.
5. With ``gyr``, ``acc`` and ``rate`` all given, the flagship filter's 6D orientation
   (gyro and accelerometer only) turns each corrected sample into the world frame, and
   hard iron and shape are refined so that the field's *direction* there stays constant
   (:func:`~gimbalkit.calibration.ellipsoid.direction_refine`). A real room's field
   changes strength from place to place; the norm fits absorb that into a wrong shape,
   the direction fit does not (on BROAD's lab-calibrated trial 02, the norm fit alone
   moves the flagship's 9D mean over all 20 trials from 1.58° to 2.12°, the refined fit
   to 1.88°).
6. The covered share of the sphere of calibrated field directions is checked against
   :data:`MIN_COVERAGE`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gimbalkit.calibration.coverage import InsufficientCoverage, coverage, missing_axes, region_counts
from gimbalkit.calibration.ellipsoid import (
    algebraic_fit,
    direction_refine,
    ellipsoid_specific_fit,
    geometric_refine,
    spd_sqrt,
)
from gimbalkit.calibration.inputs import vectors

__all__ = [
    "MIN_COVERAGE",
    "MIN_PLANARITY",
    "MIN_SAMPLES",
    "OUTLIER_SIGMAS",
    "MagCalibration",
    "fit_magnetometer",
]

#: Fewest valid samples a fit accepts (NXP's full 10-element solver wants 150).
MIN_SAMPLES = 150
#: Smallest accepted ratio of the point cloud's smallest to largest principal variance; a
#: level spin about one axis gives ~0 (noise only), a tumble ~1.
MIN_PLANARITY = 0.02
#: Smallest accepted share of the sphere of field directions (see :mod:`.coverage`): a
#: 30° cap of directions (~0.15) still fits a wrong shape; rotation-rich recordings reach 0.6-0.95.
MIN_COVERAGE = 0.3
#: Residuals beyond this many robust standard deviations are outliers.
OUTLIER_SIGMAS = 4.0
#: Quasi-static samples for the dip estimate: ‖acc‖ within this of g (m/s²) ...
_DIP_ACC_TOL = 0.5
#: ... and ‖gyr‖ below this (rad/s) when the gyro is given.
_DIP_GYR_MAX = 0.35
_G = 9.80665
#: At most this many samples (evenly spaced) enter the direction refinement.
_DIRECTION_SAMPLES = 4000


@dataclass
class MagCalibration:
    """A fitted magnetometer calibration and its quality figures.

    Attributes
    ----------
    hard_iron : numpy.ndarray, shape (3,)
        Offset, µT, sensor frame.
    soft_iron : numpy.ndarray, shape (3, 3)
        Symmetric positive-definite correction; ``m_cal = soft_iron @ (m_raw − hard_iron)``.
    field_uT : float
        Fitted field magnitude, µT: ``‖m_cal‖ ≈ field_uT``.
    coverage : float
        Share of the sphere of calibrated field directions the data cover, in [0, 1]
        (100 equal-area regions, :mod:`gimbalkit.calibration.coverage`).
    residual_pct : float
        Standard deviation of ``‖m_cal‖`` relative to its mean, % (inliers).
    samples : int
        Samples used (after NaN rows and outliers).
    dropped_nan : int
        Rows dropped for NaN.
    outliers : int
        Samples rejected as outliers.
    dip_deg : float or None
        Inclination of the field below the horizontal, degrees, from quasi-static
        samples when ``acc`` was given.
    gyro_consistency_uT_s : float or None
        RMS of ``dm_cal/dt + ω × m_cal`` over the inliers, µT/s, when ``gyr`` and ``rate``
        were given (0 for a perfect calibration of an undisturbed field; independent of
        the field's magnitude).
    region_counts : numpy.ndarray, shape (100,)
        Samples per equal-area region (for coverage displays).
    method : str
        ``"ellipsoid"`` (norm fit only) or ``"ellipsoid+inertial"`` (refined on the
        field's world-frame direction with the gyro and accelerometer).
    """

    hard_iron: np.ndarray
    soft_iron: np.ndarray
    field_uT: float
    coverage: float = 0.0
    residual_pct: float = 0.0
    samples: int = 0
    dropped_nan: int = 0
    outliers: int = 0
    dip_deg: float | None = None
    gyro_consistency_uT_s: float | None = None
    region_counts: np.ndarray = field(default_factory=lambda: np.zeros(100, dtype=np.int64))
    method: str = "ellipsoid"

    def apply(self, mag) -> np.ndarray:
        """Calibrated field, µT, for raw readings ``mag`` of shape ``(..., 3)`` (µT)."""
        m = np.asarray(mag, dtype=np.float64)
        if m.shape[-1:] != (3,):
            raise ValueError(f"mag must have shape (..., 3), got {m.shape}")
        return (m - self.hard_iron) @ self.soft_iron.T

    @classmethod
    def identity(cls, field_uT: float = 50.0) -> MagCalibration:
        """The calibration that changes nothing (no offset, unit matrix)."""
        return cls(np.zeros(3), np.eye(3), float(field_uT))


def _planarity(m: np.ndarray) -> tuple[float, np.ndarray]:
    vals, vecs = np.linalg.eigh(np.cov(m.T))
    return float(vals[0] / vals[-1]) if vals[-1] > 0 else 0.0, vecs[:, 0]


def _axis_text(v: np.ndarray) -> str:
    v = v / np.linalg.norm(v)
    k = int(np.argmax(np.abs(v)))
    name = "xyz"[k]
    if abs(v[k]) > 0.95:
        return f"the sensor's {name} axis"
    return f"[{v[0]:.2f}, {v[1]:.2f}, {v[2]:.2f}] (sensor frame)"


def _initial(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    fit = ellipsoid_specific_fit(m) or algebraic_fit(m)
    if fit is None:
        raise InsufficientCoverage(
            "magnetometer data fit no ellipsoid: the field directions cover too little of the "
            "sphere; turn the sensor through all orientations (a slow tumble)",
            missing_axes(m - m.mean(axis=0)),
            coverage(m - m.mean(axis=0)),
        )
    return fit


def fit_magnetometer(
    mag, *, gyr=None, acc=None, rate: float | None = None, field_uT: float | None = None
) -> MagCalibration:
    """Fit hard and soft iron to a magnetometer stream that tumbles through many orientations.

    Parameters
    ----------
    mag : array_like, shape (N, 3)
        Raw field, µT, sensor frame. Rows with NaN are dropped and counted.
    gyr : array_like, shape (N, 3), optional
        Angular rate, rad/s, sensor frame, sample-aligned with ``mag``: selects quasi-static
        samples for the dip and, with ``rate``, gives ``gyro_consistency_uT_s``.
    acc : array_like, shape (N, 3), optional
        Specific force, m/s², sensor frame, sample-aligned: gives ``dip_deg``.
    rate : float, optional
        Sample rate, Hz (for ``gyro_consistency_uT_s``).
    field_uT : float, optional
        The local field magnitude (World Magnetic Model), µT: scales ``soft_iron`` so that
        ``‖m_cal‖ ≈ field_uT``; by default ``det(soft_iron) = 1``.

    Returns
    -------
    MagCalibration

    Raises
    ------
    InsufficientCoverage
        Planar or too narrow data (a table-top spin), naming the directions missing.
    ValueError
        Wrong shapes, empty or all-NaN input, too few samples; the message names the argument.
    """
    m_all = vectors(mag, "mag")
    n_all = len(m_all)
    gyr_a = None if gyr is None else vectors(gyr, "gyr", rows=n_all)
    acc_a = None if acc is None else vectors(acc, "acc", rows=n_all)
    if rate is not None and not (np.isfinite(rate) and rate > 0):
        raise ValueError(f"rate must be a positive number of Hz, got {rate!r}")
    if field_uT is not None and not (np.isfinite(field_uT) and field_uT > 0):
        raise ValueError(f"field_uT must be a positive number of µT, got {field_uT!r}")
    valid = np.all(np.isfinite(m_all), axis=1)
    dropped = int(n_all - np.count_nonzero(valid))
    if not valid.any():
        raise ValueError(f"mag: all {n_all} rows contain NaN")
    idx = np.flatnonzero(valid)
    if len(idx) < MIN_SAMPLES:
        raise ValueError(f"mag: {len(idx)} valid samples, a fit needs at least {MIN_SAMPLES}")
    m = m_all[idx]
    ratio, normal = _planarity(m)
    if ratio < MIN_PLANARITY:
        centred = m - m.mean(axis=0)
        raise InsufficientCoverage(
            f"magnetometer data lie in one plane (spread ratio {ratio:.3f} < {MIN_PLANARITY}): the "
            f"sensor turned about {_axis_text(normal)} only; tilt it so the field also points along "
            f"and against that axis (a slow tumble through all orientations)",
            missing_axes(centred),
            coverage(centred),
        )
    centre, shape = _initial(m)
    keep = np.ones(len(m), dtype=bool)
    w = spd_sqrt(shape)
    for _ in range(4):
        centre, w, _ = geometric_refine(m[keep], centre, w @ w)
        w = spd_sqrt(w @ w)  # W and −W (or mixed signs) give the same norms: keep the SPD one
        r = np.linalg.norm((m - centre) @ w, axis=1) - 1.0
        med = float(np.median(r[keep]))
        sigma = 1.4826 * float(np.median(np.abs(r[keep] - med)))
        new_keep = np.abs(r - med) <= OUTLIER_SIGMAS * max(sigma, 1e-6)
        if np.array_equal(new_keep, keep):
            break
        keep = new_keep
        if np.count_nonzero(keep) < MIN_SAMPLES:
            raise ValueError(
                f"mag: only {np.count_nonzero(keep)} of {len(m)} samples agree on one "
                "ellipsoid; the field was disturbed during the dance"
            )
    method, h_world = "ellipsoid", None
    if gyr_a is not None and acc_a is not None and rate is not None:
        rot, ok = _orientations(gyr_a, acc_a, float(rate), idx)
        if np.count_nonzero(keep & ok) >= MIN_SAMPLES:
            sel = np.flatnonzero(keep & ok)[:: max(1, int(np.count_nonzero(keep & ok)) // _DIRECTION_SAMPLES)]
            centre, w, h_world, _ = direction_refine(m[sel], rot[sel], centre, w)
            w = spd_sqrt(w @ w)
            method = "ellipsoid+inertial"
    scale = float(np.linalg.det(w)) ** (-1.0 / 3.0) if field_uT is None else float(field_uT)
    soft = scale * w
    cal = (m - centre) @ soft.T
    norms = np.linalg.norm(cal[keep], axis=1)
    cov = coverage(cal[keep])
    if cov < MIN_COVERAGE:
        raise InsufficientCoverage(
            f"magnetometer data cover {cov:.0%} of the sphere of field directions (need "
            f"{MIN_COVERAGE:.0%}); missing: {', '.join(missing_axes(cal[keep])) or 'the gaps between axes'}",
            missing_axes(cal[keep]),
            cov,
        )
    result = MagCalibration(
        hard_iron=centre,
        soft_iron=soft,
        field_uT=float(np.mean(norms)),
        coverage=cov,
        residual_pct=float(100.0 * np.std(norms) / np.mean(norms)),
        samples=int(np.count_nonzero(keep)),
        dropped_nan=dropped,
        outliers=int(len(m) - np.count_nonzero(keep)),
        region_counts=region_counts(cal[keep]),
        method=method,
    )
    rows = idx[keep]
    if h_world is not None:
        result.dip_deg = float(np.degrees(-np.arcsin(np.clip(h_world[2], -1.0, 1.0))))
    elif acc_a is not None:
        result.dip_deg = _dip(
            result.apply(m_all[rows]),
            acc_a[rows],
            None if gyr_a is None else gyr_a[rows],
        )
    if gyr_a is not None and rate is not None:
        result.gyro_consistency_uT_s = _gyro_consistency(result.apply(m_all), gyr_a, float(rate), rows)
    return result


def _orientations(
    gyr: np.ndarray, acc: np.ndarray, rate: float, rows: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Sensor-to-world rotation matrices (the flagship's 6D estimate) at ``rows``, and which
    of them are usable (finite inputs)."""
    from gimbalkit import filters, quat

    q = filters.create(filters.DEFAULT, rate).run(gyr, acc, None)
    ok = np.all(np.isfinite(gyr[rows]), axis=1) & np.all(np.isfinite(acc[rows]), axis=1)
    return quat.to_matrix(q[rows]), ok


def _dip(m_cal: np.ndarray, acc: np.ndarray, gyr: np.ndarray | None) -> float | None:
    """Median inclination, degrees (positive: field below the horizontal), of still samples."""
    a_norm = np.linalg.norm(acc, axis=1)
    still = np.isfinite(a_norm) & (np.abs(a_norm - _G) < _DIP_ACC_TOL)
    if gyr is not None:
        still &= np.linalg.norm(gyr, axis=1) < _DIP_GYR_MAX
    if not still.any():
        return None
    up = acc[still] / a_norm[still, None]  # at rest the accelerometer measures +g, pointing up
    h = m_cal[still] / np.linalg.norm(m_cal[still], axis=1, keepdims=True)
    return float(np.degrees(np.arcsin(np.clip(np.median(-np.sum(up * h, axis=1)), -1.0, 1.0))))


def _gyro_consistency(m_cal: np.ndarray, gyr: np.ndarray, rate: float, rows: np.ndarray) -> float | None:
    """RMS of ``ṁ + ω × m`` (a fixed world field seen from a turning body, µT/s)."""
    # Central differences between neighbouring samples; both neighbours must be inliers.
    inner = rows[(rows > 0) & (rows < len(m_cal) - 1)]
    ok = np.isin(inner - 1, rows) & np.isin(inner + 1, rows)
    inner = inner[ok]
    if inner.size == 0:
        return None
    dm = (m_cal[inner + 1] - m_cal[inner - 1]) * (0.5 * rate)
    r = dm + np.cross(gyr[inner], m_cal[inner])
    r = r[np.all(np.isfinite(r), axis=1)]
    return float(math.sqrt(np.mean(np.sum(r * r, axis=1)))) if len(r) else None
