"""Verdicts on fitted calibrations: *good*, or *retry* and why, against documented thresholds.

Each threshold is one the open autopilots and calibration tools use (the numbers as read
from their sources), converted to SI units:

Magnetometer (:func:`judge_magnetometer`):

* coverage ≥ :data:`MAG_MIN_COVERAGE` (0.85): MotionCal sends a calibration only when its
  "gaps" figure is below 15 % (Stoffregen, MotionCal ``quality.c``, on the same 100
  equal-area regions as :mod:`gimbalkit.calibration.coverage`);
* residual ≤ :data:`MAG_MAX_RESIDUAL_PCT` (4.5 %): MotionCal's "variance" limit, the
  standard deviation of ``‖m_cal‖`` relative to its mean;
* field magnitude in :data:`MAG_FIELD_RANGE_UT` (22–67 µT): the NXP sensor-fusion
  library's acceptance window for the fitted field (Ozyagcilar, NXP AN4246 / AN5019);
  Earth's surface field lies in it everywhere (WMM: about 23–66 µT);
* hard iron ≤ :data:`MAG_MAX_HARD_IRON_UT` (180 µT): ArduPilot's ``COMPASS_OFFS_MAX``
  default of 1800 mGauss;
* soft iron: with ``det = 1``, every diagonal entry in :data:`MAG_SOFT_DIAG_RANGE`
  (0.2–5) and every off-diagonal below :data:`MAG_SOFT_MAX_OFFDIAG` (1.0): ArduPilot's
  ``fit_acceptable`` limits;
* outliers ≤ :data:`MAG_MAX_OUTLIER_SHARE` (10 %) of the samples: more means the field
  was disturbed during the dance (our choice: the fit's 4σ rejection removes well under
  1 % of an undisturbed Gaussian cloud).

Accelerometer (:func:`judge_accelerometer`):

* distinct poses ≥ :data:`ACC_MIN_POSES` (12): imu_tk's default and Tedaldi et al.'s
  advice (nine unknowns; in practice twelve or more spread over the sphere);
* residual ≤ :data:`ACC_MAX_RESIDUAL` (0.5 % of g): the spread of normal gravity from
  the equator to the poles, so a fit worse than that is worse than not knowing where on
  Earth the sensor is;
* scale factors (the matrix's diagonal) within :data:`ACC_SCALE_RANGE` (0.9–1.1) and
  offsets ≤ :data:`ACC_MAX_OFFSET` (1.5 m/s²): MEMS datasheets give a few percent of
  sensitivity tolerance and ±(50–150) mg of zero-g offset (MPU-6050, PS-MPU-6000A-00
  §6.2: ±3 %, ±50 mg on x and y, ±80 mg on z); a fit far beyond that is a bad fit, not a
  bad chip.

Gyroscope (:func:`judge_gyroscope`):

* at least :data:`GYRO_MIN_SECONDS` (10 s) still: the bias's standard error is
  ``σ / √N``; Fusion's own rest detector waits 3 s before it trusts a rest, and the
  recorded noise figures need longer;
* |bias| ≤ :data:`GYRO_MAX_BIAS` (20 °/s): the MPU-6050's zero-rate output tolerance;
* with a temperature model, a span of at least :data:`GYRO_MIN_TEMP_SPAN_C` (10 °C):
  PX4's ``SYS_CAL_TDEL`` minimum (shorter spans extrapolate).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gimbalkit.calibration.accelerometer import GRAVITY, AccelCalibration, distinct_poses
from gimbalkit.calibration.gyroscope import GyroCalibration
from gimbalkit.calibration.magnetometer import MagCalibration

__all__ = [
    "ACC_MAX_OFFSET",
    "ACC_MAX_RESIDUAL",
    "ACC_MIN_POSES",
    "ACC_SCALE_RANGE",
    "GYRO_MAX_BIAS",
    "GYRO_MIN_SECONDS",
    "GYRO_MIN_TEMP_SPAN_C",
    "MAG_FIELD_RANGE_UT",
    "MAG_MAX_HARD_IRON_UT",
    "MAG_MAX_OUTLIER_SHARE",
    "MAG_MAX_RESIDUAL_PCT",
    "MAG_MIN_COVERAGE",
    "MAG_SOFT_DIAG_RANGE",
    "MAG_SOFT_MAX_OFFDIAG",
    "Verdict",
    "judge_accelerometer",
    "judge_gyroscope",
    "judge_magnetometer",
]

MAG_MIN_COVERAGE = 0.85
MAG_MAX_RESIDUAL_PCT = 4.5
MAG_FIELD_RANGE_UT = (22.0, 67.0)
MAG_MAX_HARD_IRON_UT = 180.0
MAG_SOFT_DIAG_RANGE = (0.2, 5.0)
MAG_SOFT_MAX_OFFDIAG = 1.0
MAG_MAX_OUTLIER_SHARE = 0.10
ACC_MIN_POSES = 12
ACC_MAX_RESIDUAL = 0.005 * GRAVITY
ACC_SCALE_RANGE = (0.9, 1.1)
ACC_MAX_OFFSET = 1.5
GYRO_MIN_SECONDS = 10.0
GYRO_MAX_BIAS = math.radians(20.0)
GYRO_MIN_TEMP_SPAN_C = 10.0


@dataclass
class Verdict:
    """The outcome of a calibration's checks.

    Attributes
    ----------
    good : bool
        Every check passed.
    reasons : list of str
        What failed and how to fix it (empty when good).
    figures : dict
        The checked quantities, by name, in the units of their names.
    """

    good: bool
    reasons: list[str] = field(default_factory=list)
    figures: dict = field(default_factory=dict)

    @property
    def word(self) -> str:
        """``"good"`` or ``"retry"``."""
        return "good" if self.good else "retry"


def judge_magnetometer(cal: MagCalibration, field_fixed: bool = False) -> Verdict:
    """Check a magnetometer calibration against the module's thresholds.

    Parameters
    ----------
    cal : MagCalibration
    field_fixed : bool
        The fit was scaled to a given field (``fit_magnetometer(field_uT=...)``): the field
        magnitude is then not a finding and is not checked.

    Returns
    -------
    Verdict
    """
    reasons = []
    soft = cal.soft_iron / float(np.linalg.det(cal.soft_iron)) ** (1.0 / 3.0)
    diag = np.diag(soft)
    off = np.abs(soft[np.triu_indices(3, 1)])
    hard = float(np.linalg.norm(cal.hard_iron))
    total = cal.samples + cal.outliers
    outlier_share = cal.outliers / total if total else 0.0
    if cal.coverage < MAG_MIN_COVERAGE:
        reasons.append(
            f"coverage {cal.coverage:.0%} < {MAG_MIN_COVERAGE:.0%}: tumble longer, through the "
            "orientations the map shows missing"
        )
    if cal.residual_pct > MAG_MAX_RESIDUAL_PCT:
        reasons.append(
            f"residual {cal.residual_pct:.1f} % > {MAG_MAX_RESIDUAL_PCT} %: the field changed during "
            "the dance (move away from steel, motors and cables) or the data are noisy"
        )
    lo, hi = MAG_FIELD_RANGE_UT
    if not field_fixed and not lo <= cal.field_uT <= hi:
        reasons.append(
            f"field {cal.field_uT:.1f} µT outside {lo:.0f}–{hi:.0f} µT (Earth's field): a wrong "
            "magnetometer scale, or a strong local field"
        )
    if hard > MAG_MAX_HARD_IRON_UT:
        reasons.append(
            f"hard iron {hard:.0f} µT > {MAG_MAX_HARD_IRON_UT:.0f} µT: a magnet or magnetised part "
            "is next to the sensor"
        )
    dlo, dhi = MAG_SOFT_DIAG_RANGE
    if np.any(diag < dlo) or np.any(diag > dhi) or np.any(off > MAG_SOFT_MAX_OFFDIAG):
        reasons.append(
            f"soft iron out of range (diagonal {np.array2string(diag, precision=2)} must lie in "
            f"{dlo}–{dhi}, off-diagonals below {MAG_SOFT_MAX_OFFDIAG}): the fit is degenerate"
        )
    if outlier_share > MAG_MAX_OUTLIER_SHARE:
        reasons.append(
            f"{outlier_share:.0%} of the samples were outliers (> {MAG_MAX_OUTLIER_SHARE:.0%}): the "
            "field was disturbed during the dance"
        )
    figures = {
        "coverage": cal.coverage,
        "residual_pct": cal.residual_pct,
        "field_uT": cal.field_uT,
        "hard_iron_uT": hard,
        "outlier_share": outlier_share,
    }
    return Verdict(not reasons, reasons, figures)


def judge_accelerometer(cal: AccelCalibration) -> Verdict:
    """Check an accelerometer calibration against the module's thresholds.

    Returns
    -------
    Verdict
    """
    reasons = []
    poses = distinct_poses(cal.poses) if len(cal.poses) else 0
    scales = np.diag(cal.matrix)
    offset = float(np.max(np.abs(cal.offset)))
    if poses < ACC_MIN_POSES:
        reasons.append(
            f"{poses} distinct still poses < {ACC_MIN_POSES}: hold the sensor still (2 s) in more "
            "orientations spread over all sides"
        )
    if cal.residual > ACC_MAX_RESIDUAL:
        reasons.append(
            f"residual {cal.residual:.3f} m/s² > {ACC_MAX_RESIDUAL:.3f} m/s² (0.5 % of g): the sensor "
            "was not still during some poses"
        )
    lo, hi = ACC_SCALE_RANGE
    if np.any(scales < lo) or np.any(scales > hi):
        reasons.append(
            f"scale factors {np.array2string(scales, precision=3)} outside {lo}–{hi}: a wrong range "
            "setting or a degenerate fit"
        )
    if offset > ACC_MAX_OFFSET:
        reasons.append(f"offset {offset:.2f} m/s² > {ACC_MAX_OFFSET} m/s²: a degenerate fit")
    figures = {"poses": poses, "residual_m_s2": cal.residual, "max_offset_m_s2": offset}
    return Verdict(not reasons, reasons, figures)


def judge_gyroscope(cal: GyroCalibration, rate: float) -> Verdict:
    """Check a gyro bias fit against the module's thresholds.

    Parameters
    ----------
    cal : GyroCalibration
    rate : float
        Sample rate of the fitted data, Hz (for the duration).

    Returns
    -------
    Verdict
    """
    reasons = []
    seconds = cal.samples / rate if rate > 0 else 0.0
    bias = float(np.max(np.abs(cal.bias)))
    if seconds < GYRO_MIN_SECONDS:
        reasons.append(f"{seconds:.1f} s of still data < {GYRO_MIN_SECONDS:.0f} s: record longer")
    if bias > GYRO_MAX_BIAS:
        reasons.append(
            f"bias {math.degrees(bias):.1f} °/s > {math.degrees(GYRO_MAX_BIAS):.0f} °/s: the sensor "
            "turned steadily during the recording, or it is faulty"
        )
    span = None
    if cal.temp_range is not None:
        span = cal.temp_range[1] - cal.temp_range[0]
        if span < GYRO_MIN_TEMP_SPAN_C:
            reasons.append(
                f"temperature span {span:.1f} °C < {GYRO_MIN_TEMP_SPAN_C:.0f} °C: warm the sensor "
                "further during the recording (or fit a constant bias)"
            )
    figures = {
        "seconds": seconds,
        "max_bias_deg_s": math.degrees(bias),
        "bias_stderr_deg_s": math.degrees(float(np.max(cal.noise)) / math.sqrt(max(cal.samples, 1))),
        "temp_span_C": span,
    }
    return Verdict(not reasons, reasons, figures)
