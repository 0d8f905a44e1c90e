"""Calibrate real sensors: magnetometer hard/soft iron, accelerometer offset and
scale/misalignment, gyroscope bias (and its temperature dependence), Allan deviation, and
calibration files.

>>> from gimbalkit import calibration
>>> cal = calibration.fit_magnetometer(mag)            # doctest: +SKIP  (N, 3) µT, a tumble
>>> cal.hard_iron, cal.soft_iron, cal.coverage          # doctest: +SKIP
>>> m_cal = cal.apply(mag)                             # doctest: +SKIP

Conventions: every fit works in the sensor frame and SI units (µT, m/s², rad/s, °C); every
correction has the form ``matrix @ (raw − offset)`` (bias only for the gyro).
"""

from gimbalkit.calibration.accelerometer import AccelCalibration, fit_accelerometer
from gimbalkit.calibration.calfile import CalibrationFile, dumps, load, loads, save
from gimbalkit.calibration.coverage import InsufficientCoverage, coverage, missing_axes
from gimbalkit.calibration.ellipsoid import algebraic_fit
from gimbalkit.calibration.gyroscope import AllanDeviation, GyroCalibration, allan_deviation, fit_gyro_bias
from gimbalkit.calibration.magnetometer import MagCalibration, fit_magnetometer
from gimbalkit.calibration.quality import Verdict, judge_accelerometer, judge_gyroscope, judge_magnetometer
from gimbalkit.calibration.rest import still_intervals

__all__ = [
    "AccelCalibration",
    "AllanDeviation",
    "CalibrationFile",
    "GyroCalibration",
    "InsufficientCoverage",
    "MagCalibration",
    "Verdict",
    "algebraic_fit",
    "allan_deviation",
    "coverage",
    "dumps",
    "fit_accelerometer",
    "fit_gyro_bias",
    "fit_magnetometer",
    "judge_accelerometer",
    "judge_gyroscope",
    "judge_magnetometer",
    "load",
    "loads",
    "missing_axes",
    "save",
    "still_intervals",
]
