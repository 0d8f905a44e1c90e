"""Gyroscope bias (constant or against temperature) and Allan deviation.

* :func:`fit_gyro_bias` — the bias at rest is the mean rate over a still recording; its
  standard error is ``N / √T`` (N the angle random walk, T the duration). With a
  temperature column, a polynomial bias ``b(T) = Σ_j c_j (T − T_ref)^j`` per axis is
  fitted by least squares (PX4's thermal calibration uses the same form up to third
  order, referenced to 25 °C; here ``T_ref`` is the recording's mean temperature).
* :func:`allan_deviation` — the overlapping Allan deviation (IEEE Std 952-1997, Annex C;
  El-Sheimy, Hou, Niu 2008, doi:10.1109/TIM.2007.908635) at log-spaced cluster times, with
  the angle random walk read where the −½ slope line crosses τ = 1 s and the bias
  instability as the curve's minimum / 0.664.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gimbalkit.calibration.inputs import vectors

__all__ = ["MAX_REST_RATE", "AllanDeviation", "GyroCalibration", "allan_deviation", "fit_gyro_bias"]

#: A recording whose rate (after removing the mean) exceeds this on any axis in more than
#: 1 % of samples was not still, rad/s (10 °/s: well above MEMS noise, well below handling).
MAX_REST_RATE = math.radians(10.0)
_BIAS_INSTABILITY_FACTOR = math.sqrt(2.0 * math.log(2.0) / math.pi)  # 0.664


@dataclass
class GyroCalibration:
    """A gyroscope bias model.

    Attributes
    ----------
    bias : numpy.ndarray, shape (3,)
        Bias at ``temp_ref`` (or the constant bias), rad/s.
    temp_ref : float or None
        Reference temperature, °C, of the temperature model; None for a constant bias.
    temp_coeffs : numpy.ndarray, shape (K, 3)
        Coefficients of ``(T − temp_ref)^j`` for j = 1..K, rad/s/°C^j (empty: constant).
    samples : int
        Samples used.
    noise : numpy.ndarray, shape (3,)
        Standard deviation of the rate about the bias model, rad/s.
    temp_range : tuple of float or None
        Temperatures seen while fitting, °C (the model is an extrapolation outside).
    """

    bias: np.ndarray
    temp_ref: float | None = None
    temp_coeffs: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    samples: int = 0
    noise: np.ndarray = field(default_factory=lambda: np.zeros(3))
    temp_range: tuple[float, float] | None = None

    def bias_at(self, temp=None) -> np.ndarray:
        """The bias, rad/s: shape (3,) for a scalar ``temp`` (°C) or None, (N, 3) for (N,)."""
        if temp is None or self.temp_ref is None or len(self.temp_coeffs) == 0:
            return (
                self.bias.copy() if temp is None or np.ndim(temp) == 0 else np.tile(self.bias, (len(temp), 1))
            )
        dt = np.asarray(temp, dtype=np.float64) - self.temp_ref
        powers = np.stack([dt ** (j + 1) for j in range(len(self.temp_coeffs))], axis=-1)
        return self.bias + powers @ self.temp_coeffs

    def apply(self, gyr, temp=None) -> np.ndarray:
        """Bias-corrected rate, rad/s, for raw ``gyr`` of shape (..., 3) at ``temp`` (°C)."""
        g = np.asarray(gyr, dtype=np.float64)
        if g.shape[-1:] != (3,):
            raise ValueError(f"gyr must have shape (..., 3), got {g.shape}")
        return g - self.bias_at(temp)


def fit_gyro_bias(gyr, *, rate: float, temp=None, order: int = 1) -> GyroCalibration:
    """Fit the gyro bias of a still recording, optionally against temperature.

    Parameters
    ----------
    gyr : array_like, shape (N, 3)
        Angular rate, rad/s, with the sensor at rest. NaN rows are dropped.
    rate : float
        Sample rate, Hz.
    temp : array_like, shape (N,), optional
        Sensor temperature, °C, sample-aligned.
    order : int
        Polynomial order of the temperature model (1 = linear; at most 3).

    Returns
    -------
    GyroCalibration

    Raises
    ------
    ValueError
        The sensor moved (rates above :data:`MAX_REST_RATE`), too little data, a
        temperature range too small for the model, or bad arguments (named).
    """
    g = vectors(gyr, "gyr")
    if not (np.isfinite(rate) and rate > 0):
        raise ValueError(f"rate must be a positive number of Hz, got {rate!r}")
    if order not in (1, 2, 3):
        raise ValueError(f"order must be 1, 2 or 3, got {order!r}")
    t_arr = None
    if temp is not None:
        t_arr = np.asarray(temp, dtype=np.float64)
        if t_arr.shape != (len(g),):
            raise ValueError(f"temp must have shape ({len(g)},) like gyr, got {t_arr.shape}")
    ok = np.all(np.isfinite(g), axis=1) & (np.isfinite(t_arr) if t_arr is not None else True)
    g = g[ok]
    if len(g) < max(10, int(rate)):
        raise ValueError(f"gyr: {len(g)} valid samples; a bias fit needs at least 1 s of still data")
    moving = np.mean(np.any(np.abs(g - np.median(g, axis=0)) > MAX_REST_RATE, axis=1))
    if moving > 0.01:
        raise ValueError(
            f"gyr: the sensor moved during the bias recording ({moving:.1%} of samples "
            f"beyond {math.degrees(MAX_REST_RATE):.0f} °/s of the median); keep it still"
        )
    if t_arr is None:
        bias = g.mean(axis=0)
        return GyroCalibration(bias=bias, samples=len(g), noise=g.std(axis=0))
    t_ok = t_arr[ok]
    span = float(np.ptp(t_ok))
    if span < 2.0 * order:
        raise ValueError(
            f"temp spans {span:.2f} °C; a temperature model of order {order} needs at "
            f"least {2 * order} °C (warm the sensor up while recording)"
        )
    t_ref = float(np.mean(t_ok))
    x = np.column_stack([(t_ok - t_ref) ** j for j in range(order + 1)])
    coef, *_ = np.linalg.lstsq(x, g, rcond=None)
    resid = g - x @ coef
    return GyroCalibration(
        bias=coef[0],
        temp_ref=t_ref,
        temp_coeffs=coef[1:],
        samples=len(g),
        noise=resid.std(axis=0),
        temp_range=(float(t_ok.min()), float(t_ok.max())),
    )


@dataclass(frozen=True)
class AllanDeviation:
    """Overlapping Allan deviation of a rate signal and the noise terms read from it.

    Attributes
    ----------
    tau : numpy.ndarray, shape (M,)
        Cluster times, s.
    adev : numpy.ndarray, shape (M, 3)
        Allan deviation per axis, in the signal's units (rad/s for a gyro).
    angle_random_walk : numpy.ndarray, shape (3,)
        N, rad/√s (= (rad/s)/√Hz), from the −½-slope fit at τ = 1 s.
    bias_instability : numpy.ndarray, shape (3,)
        B = min(adev) / 0.664, rad/s.
    """

    tau: np.ndarray
    adev: np.ndarray
    angle_random_walk: np.ndarray
    bias_instability: np.ndarray


def allan_deviation(gyr, rate: float, *, per_decade: int = 10) -> AllanDeviation:
    """Overlapping Allan deviation of a still gyro recording.

    Parameters
    ----------
    gyr : array_like, shape (N, 3)
        Angular rate, rad/s (NaN rows are not allowed: a gap breaks the integral).
    rate : float
        Sample rate, Hz.
    per_decade : int
        Cluster sizes per decade of τ (log-spaced, distinct).

    Returns
    -------
    AllanDeviation
    """
    g = vectors(gyr, "gyr")
    if not np.all(np.isfinite(g)):
        raise ValueError("gyr contains NaN; the Allan deviation needs an unbroken recording")
    if not (np.isfinite(rate) and rate > 0):
        raise ValueError(f"rate must be a positive number of Hz, got {rate!r}")
    n = len(g)
    if n < 9:
        raise ValueError(f"gyr: {n} samples; the Allan deviation needs at least 9")
    tau0 = 1.0 / rate
    theta = np.vstack([np.zeros((1, 3)), np.cumsum(g, axis=0) * tau0])  # angle, N + 1 points
    m_max = (n - 1) // 2
    ms = np.unique(
        np.floor(np.logspace(0, math.log10(m_max), max(2, int(per_decade * math.log10(m_max)) + 1))).astype(
            int
        )
    )
    adev = np.empty((len(ms), 3))
    for k, m in enumerate(ms):
        d = theta[2 * m :] - 2.0 * theta[m:-m] + theta[: -2 * m]
        adev[k] = np.sqrt(np.mean(d * d, axis=0) / (2.0 * (m * tau0) ** 2))
    tau = ms * tau0
    # ARW: fit adev = N / sqrt(tau) on the white-noise part of the curve (τ up to 1 s, or the
    # first decade when the recording is short), in log space with the slope fixed at −½.
    sel = tau <= max(1.0, tau[min(len(tau) - 1, per_decade)])
    # (a noiseless signal has adev 0: floor it so the log stays finite and N comes out ~0)
    floor = np.finfo(np.float64).tiny
    arw = np.exp(np.mean(np.log(np.maximum(adev[sel], floor)) + 0.5 * np.log(tau[sel])[:, None], axis=0))
    return AllanDeviation(
        tau=tau,
        adev=adev,
        angle_random_walk=arw,
        bias_instability=adev.min(axis=0) / _BIAS_INSTABILITY_FACTOR,
    )
