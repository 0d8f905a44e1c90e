"""Sensor error models that turn a true :class:`~gimbalsim.motion.Trajectory` into IMU readings.

Each of the three sensors gets a :class:`SensorErrors` describing, per axis,

``y = Q(sat(M · x + b + c·(T − T_ref) + b_rw(t) + n))``

with ``M = (I + diag(scale)) · (I + misalignment)`` (scale-factor error and small
cross-axis coupling; :meth:`SensorErrors.linear` builds one from any matrix, e.g. a
magnetometer's soft iron), ``b`` a constant bias (a magnetometer's hard iron), ``c`` the
bias's temperature coefficient at temperature ``T``, ``b_rw`` a bias random walk, ``n`` white
noise, ``sat`` clipping at the full-scale range and ``Q`` rounding to the resolution.
:class:`ImuModel` adds sample-time jitter: each sample is taken at ``t_k + ε_k`` and
reports that time.

Noise is specified as spectral densities, the way datasheets do:

* white noise density ``N`` (unit/√Hz) gives a per-sample standard deviation
  ``σ = N·√rate`` (discretised white noise; e.g. IEEE Std 952 / the Allan-variance
  "angle random walk" coefficient);
* bias random walk density ``K`` (unit/s/√Hz... i.e. unit/√s) gives per-sample steps
  of standard deviation ``K·√dt``.

Examples
--------
>>> from gimbalsim.motion import random_motion
>>> from gimbalsim.imu_model import ImuModel
>>> truth = random_motion(10.0, rate=200.0, seed=1)
>>> meas = ImuModel.typical_mems(seed=2).measure(truth)
>>> meas.gyr.shape
(2000, 3)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gimbalsim.motion import Trajectory


def _vec3(x, name):
    a = np.broadcast_to(np.asarray(x, dtype=np.float64), (3,)).copy()
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {x!r}")
    return a


@dataclass
class SensorErrors:
    """Error model of one three-axis sensor (all fields in the sensor's unit).

    Attributes
    ----------
    noise_density : float or array_like (3,)
        White noise density, unit/√Hz (rad/s/√Hz, m/s²/√Hz, µT/√Hz). Default 0.
    bias : float or array_like (3,)
        Constant bias, unit. Default 0.
    bias_random_walk : float or array_like (3,)
        Bias random walk density, unit/√s (rate of drift of the bias). Default 0.
    scale : float or array_like (3,)
        Scale-factor error per axis, fraction (0.01 = reads 1 % high). Default 0.
    misalignment : array_like (3, 3)
        Cross-axis coupling, added to the identity; diagonal ignored, rad (small
        angles). Default zeros.
    resolution : float
        Quantisation step (one LSB), unit; 0 = none. Default 0.
    full_scale : float
        Readings clip to ±full_scale, unit; ``inf`` = none. Default inf.
    temp_coeff : float or array_like (3,)
        Change of the bias per degree, unit/°C (a gyro's bias against temperature).
        Default 0.
    temp_ref : float
        Temperature at which the bias is ``bias``, °C. Default 25.
    """

    noise_density: Any = 0.0  # float or (3,); a (3,) array after __post_init__
    bias: Any = 0.0  # float or (3,); a (3,) array after __post_init__
    bias_random_walk: Any = 0.0  # float or (3,); a (3,) array after __post_init__
    scale: Any = 0.0  # float or (3,); a (3,) array after __post_init__
    misalignment: Any = None  # None or (3, 3)
    resolution: float = 0.0
    full_scale: float = math.inf
    temp_coeff: Any = 0.0  # float or (3,); a (3,) array after __post_init__
    temp_ref: float = 25.0

    def __post_init__(self):
        self.temp_coeff = _vec3(self.temp_coeff, "temp_coeff")
        self.noise_density = _vec3(self.noise_density, "noise_density")
        self.bias = _vec3(self.bias, "bias")
        self.bias_random_walk = _vec3(self.bias_random_walk, "bias_random_walk")
        self.scale = _vec3(self.scale, "scale")
        if np.any(self.noise_density < 0) or np.any(self.bias_random_walk < 0):
            raise ValueError("noise_density and bias_random_walk must be non-negative")
        m = np.zeros((3, 3)) if self.misalignment is None else np.asarray(self.misalignment, float)
        if m.shape != (3, 3):
            raise ValueError(f"misalignment must be 3×3, got shape {m.shape}")
        m = m.copy()
        np.fill_diagonal(m, 0.0)
        self.misalignment = m
        if not (self.resolution >= 0):
            raise ValueError(f"resolution must be >= 0, got {self.resolution!r}")
        if not (self.full_scale > 0):
            raise ValueError(f"full_scale must be > 0, got {self.full_scale!r}")

    @classmethod
    def linear(cls, matrix, offset=0.0, **kw) -> SensorErrors:
        """Errors whose deterministic part is ``y = matrix · x + offset``.

        Parameters
        ----------
        matrix : array_like (3, 3)
            Any matrix with a non-zero diagonal (e.g. a soft iron, symmetric positive
            definite; an accelerometer's scale and misalignment).
        offset : float or array_like (3,)
            The bias (a magnetometer's hard iron, µT; an accelerometer's offset, m/s²).
        **kw
            Further fields (noise_density, temp_coeff, ...).
        """
        m = np.asarray(matrix, dtype=np.float64)
        if m.shape != (3, 3) or not np.all(np.isfinite(m)):
            raise ValueError(f"matrix must be a finite 3×3 array, got shape {m.shape}")
        d = np.diag(m)
        if np.any(d == 0):
            raise ValueError("matrix must have a non-zero diagonal")
        # (I + diag(s)) (I + E) = M  ⇔  1 + s_i = M_ii, E_ij = M_ij / M_ii (i ≠ j).
        return cls(scale=d - 1.0, misalignment=m / d[:, None], bias=offset, **kw)

    def matrix(self) -> np.ndarray:
        """``M = (I + diag(scale)) · (I + misalignment)``, shape (3, 3)."""
        return (np.eye(3) + np.diag(self.scale)) @ (np.eye(3) + self.misalignment)

    def distort(self, x, temp: float | None = None) -> np.ndarray:
        """The deterministic part ``M · x + b + c·(T − T_ref)`` for ``x`` of shape (..., 3).

        Parameters
        ----------
        x : array_like (..., 3)
            True values, the sensor's unit.
        temp : float or None
            Sensor temperature, °C (None: at ``temp_ref``).
        """
        y = np.asarray(x, dtype=np.float64) @ self.matrix().T + self.bias
        if temp is not None:
            y = y + self.temp_coeff * (float(temp) - self.temp_ref)
        return y

    def apply(self, x: np.ndarray, rate: float, rng: np.random.Generator, temp=None):
        """Corrupt true values ``x`` (N, 3) sampled at ``rate`` Hz (at temperatures ``temp``,
        °C, shape (N,), when given).

        Returns
        -------
        y : numpy.ndarray, shape (N, 3)
            The readings.
        bias : numpy.ndarray, shape (N, 3)
            The total bias ``b + b_rw(t)`` at each sample (ground truth for bias
            estimators).
        """
        n = x.shape[0]
        y = x @ self.matrix().T
        bias = np.broadcast_to(self.bias, (n, 3)).copy()
        if temp is not None:
            bias += (np.asarray(temp, dtype=np.float64).reshape(n, 1) - self.temp_ref) * self.temp_coeff
        if np.any(self.bias_random_walk > 0):
            steps = rng.standard_normal((n, 3)) * (self.bias_random_walk * math.sqrt(1.0 / rate))
            steps[0] = 0.0
            bias += np.cumsum(steps, axis=0)
        y = y + bias
        if np.any(self.noise_density > 0):
            y = y + rng.standard_normal((n, 3)) * (self.noise_density * math.sqrt(rate))
        if math.isfinite(self.full_scale):
            y = np.clip(y, -self.full_scale, self.full_scale)
        if self.resolution > 0:
            y = np.round(y / self.resolution) * self.resolution
        return y, bias


@dataclass
class ImuSamples:
    """Simulated IMU readings.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Actual sample times, s (nominal grid plus jitter).
    gyr, acc, mag : numpy.ndarray, shape (N, 3)
        rad/s, m/s², µT, sensor frame.
    gyr_bias, acc_bias, mag_bias : numpy.ndarray, shape (N, 3)
        The true total bias of each sensor at each sample.
    rate : float
        Nominal sample rate, Hz.
    """

    t: np.ndarray
    gyr: np.ndarray
    acc: np.ndarray
    mag: np.ndarray
    gyr_bias: np.ndarray
    acc_bias: np.ndarray
    mag_bias: np.ndarray
    rate: float

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass
class ImuModel:
    """Errors of a whole IMU: one :class:`SensorErrors` per sensor plus timing jitter.

    Attributes
    ----------
    gyr, acc, mag : SensorErrors
        Default: ideal sensors.
    jitter : float
        Standard deviation of the sampling instant around the nominal grid, s; clipped
        to ±0.4 sample periods so the order of samples is kept. Default 0.
    seed : int or None
        Seed of the noise generator (None: fresh entropy).
    """

    gyr: SensorErrors = field(default_factory=SensorErrors)
    acc: SensorErrors = field(default_factory=SensorErrors)
    mag: SensorErrors = field(default_factory=SensorErrors)
    jitter: float = 0.0
    seed: int | None = 0

    @classmethod
    def typical_mems(cls, seed: int | None = 0, gyr_bias=(0.01, -0.008, 0.005)) -> ImuModel:
        """A consumer MEMS IMU (MPU-6050/ICM-20948 class) with a magnetometer.

        Gyro: 0.005 °/s/√Hz noise (MPU-6050 datasheet), the given constant bias (rad/s,
        default about 0.6/0.5/0.3 °/s), 0.0005 rad/s/√s bias random walk, ±2000 °/s,
        16-bit at that range. Accelerometer: 400 µg/√Hz noise (datasheet), 0.05 m/s²
        bias, 0.5 % scale error, ±16 g, 16-bit. Magnetometer: 0.3 µT noise per
        sample at 100 Hz equivalent density, 0.15 µT resolution (AK8963 class).
        """
        g = 9.81
        return cls(
            gyr=SensorErrors(
                noise_density=math.radians(0.005),
                bias=gyr_bias,
                bias_random_walk=0.0005,
                full_scale=math.radians(2000.0),
                resolution=math.radians(2000.0) / 32768,
            ),
            acc=SensorErrors(
                noise_density=400e-6 * g,
                bias=(0.05, -0.03, 0.04),
                scale=(0.005, -0.004, 0.003),
                full_scale=16 * g,
                resolution=16 * g / 32768,
            ),
            mag=SensorErrors(noise_density=0.03, resolution=0.15, full_scale=4900.0),
            seed=seed,
        )

    def measure(self, traj: Trajectory) -> ImuSamples:
        """Simulated readings of ``traj``.

        Parameters
        ----------
        traj : Trajectory

        Returns
        -------
        ImuSamples
            With jitter, the true signals are interpolated linearly to the actual
            sample instants (accurate while the jitter is far below the signal's
            time scale, as it is for real IMUs).
        """
        if not (self.jitter >= 0):
            raise ValueError(f"jitter must be >= 0 s, got {self.jitter!r}")
        rng = np.random.default_rng(self.seed)
        t = traj.t
        gyr, acc, mag = traj.gyr, traj.acc, traj.mag
        if self.jitter > 0:
            eps = np.clip(rng.standard_normal(t.size) * self.jitter, -0.4 / traj.rate, 0.4 / traj.rate)
            t = t + eps

            def interp(x):
                return np.column_stack([np.interp(t, traj.t, x[:, j]) for j in range(3)])

            gyr, acc, mag = interp(gyr), interp(acc), interp(mag)
        g, gb = self.gyr.apply(gyr, traj.rate, rng)
        a, ab = self.acc.apply(acc, traj.rate, rng)
        m, mb = self.mag.apply(mag, traj.rate, rng)
        return ImuSamples(t=t, gyr=g, acc=a, mag=m, gyr_bias=gb, acc_bias=ab, mag_bias=mb, rate=traj.rate)


__all__ = ["ImuModel", "ImuSamples", "SensorErrors"]
