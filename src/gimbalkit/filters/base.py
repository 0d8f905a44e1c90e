"""The one interface every orientation filter implements.

A filter estimates the sensor-to-ENU orientation (Hamilton, scalar first) from
gyroscope (rad/s), accelerometer (m/s²) and, optionally, magnetometer (µT) samples in
the sensor frame. 6D when ``mag`` is None, 9D with it.

Time
----
Every filter takes the time of each sample: ``update(..., dt=)`` the time since the
previous sample, ``run(..., t=)`` the sample times. The same timing rules hold in both
and in every filter (reference and compiled twin alike):

* ``dt`` within ``(0, max_dt]``: a normal step over ``dt``. Bursts (many samples
  delivered at once) need nothing special: only the sample times matter.
* ``dt == 0`` (a duplicate time): the sample's correction (accelerometer, magnetometer)
  is applied with the gain of one nominal period ``1/rate``, without a prediction step
  (no gyro integration); no time passes for the filter's timers.
* ``dt > max_dt`` (a gap, or a clock jump forward): the step is taken as one nominal
  period, so the filter neither integrates a huge step nor jumps; the estimate stays
  continuous and the correction re-acquires whatever the gap hid. What each timer of
  the flagship does over a gap is documented in :mod:`gimbalkit.filters.robust`.
* ``dt < 0``, NaN or infinite: ``ValueError`` (``update``); in ``run``, times that go
  backwards or are not finite are a ``ValueError`` naming the index.

``max_dt = max(GAP_TIME, GAP_PERIODS / rate)``: 0.25 s at rates of 40 Hz and more, ten
nominal periods below.

Uncertainty
-----------
A filter with :attr:`OrientationFilter.has_covariance` provides the covariance of its
orientation error, the earth-frame rotation vector ``δθ`` with
``q_true = exp(δθ/2) ⊗ q_est``: :attr:`~OrientationFilter.covariance` (3, 3) rad² after
``update``, and ``run(..., with_covariance=True)`` returning ``(Q, P)``, ``P`` (N, 3, 3).
The flagship has one (:mod:`gimbalkit.filters._covariance`). The classic filters do not:
Madgwick's correction is a gradient step of fixed rate ``β`` whatever the error's size,
so it has no gain per sample to propagate a variance through. Mahony's PI loop and the
complementary filter have first-order gains, but fixed ones: they detect no linear
acceleration or magnetic disturbance, so a variance propagated through them depends on
the gains and the step only, the same on every stream, while their error is set by the
disturbances they do not see. On BROAD their inclination RMSE spans 0.70–15.1°
(complementary) and 0.49–19.1° (Mahony) across the 20 trials; a constant σ keeps a
trial's 95 % χ²(2) fraction within 0.85–0.99 only for RMSEs within a factor 1.56 of
each other, at most 7 and 6 of the 20 trials (docs, filters guide, Orientation
uncertainty). Asking them for it is a :class:`~gimbalkit.errors.ConfigError`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np

from gimbalkit.errors import ConfigError

#: Shortest step counted as a gap, s (unless ``GAP_PERIODS`` nominal periods are longer).
GAP_TIME = 0.25
#: Shortest step counted as a gap, in nominal periods (at low rates).
GAP_PERIODS = 10.0


def check_batch_inputs(gyr, acc, mag=None):
    """Validate the whole-array inputs of :meth:`OrientationFilter.run`.

    Parameters
    ----------
    gyr, acc : array_like, shape (N, 3)
        rad/s and m/s², sensor frame.
    mag : array_like of shape (N, 3), optional
        µT, sensor frame.

    Returns
    -------
    gyr, acc, mag : numpy.ndarray
        float64 arrays (``mag`` stays None when not given).

    Raises
    ------
    ValueError
        Naming the array whose shape is wrong and the shape expected.
    """
    gyr = np.asarray(gyr, dtype=np.float64)
    acc = np.asarray(acc, dtype=np.float64)
    if gyr.ndim != 2 or gyr.shape[1] != 3:
        raise ValueError(f"gyr must have shape (N, 3), got {gyr.shape}")
    if acc.shape != gyr.shape:
        raise ValueError(f"acc must have the shape of gyr {gyr.shape}, got {acc.shape}")
    if mag is not None:
        mag = np.asarray(mag, dtype=np.float64)
        if mag.shape != gyr.shape:
            raise ValueError(f"mag must have the shape of gyr {gyr.shape}, got {mag.shape}")
    return gyr, acc, mag


def check_dt(dt) -> float:
    """The time step given to ``update``, as a float; ValueError when it cannot be one.

    Parameters
    ----------
    dt : float
        Time since the previous sample, s: zero (a duplicate time) or positive.

    Raises
    ------
    ValueError
        For a negative, NaN or infinite ``dt``, or one that is not a number.
    """
    try:
        v = float(dt)
    except (TypeError, ValueError):
        raise ValueError(f"dt must be a time step in s, got {dt!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"dt must be a finite time step in s, got {v}")
    if v < 0.0:
        raise ValueError(f"dt must not be negative (the sample is before the previous one), got {v} s")
    return v


def step_times(t, n: int, dt0: float, t_prev: float | None = None) -> np.ndarray:
    """The per-sample steps of ``run(..., t=)``: ``dt[0] = dt0``, ``dt[i] = t[i] - t[i-1]``.

    Parameters
    ----------
    t : array_like, shape (N,)
        Sample times, s, non-decreasing (repeated times are duplicates, ``dt = 0``).
    n : int
        Number of samples the times must match.
    dt0 : float
        Step of the first sample, s (its time relative to what came before is not
        known): the nominal period ``1/rate``.
    t_prev : float, optional
        Time of the sample before ``t[0]``, s (a run continuing an earlier one): the
        first step is then ``t[0] - t_prev`` instead of ``dt0``.

    Returns
    -------
    numpy.ndarray, shape (N,)
        float64 steps, s.

    Raises
    ------
    ValueError
        For a wrong shape, a time that is not finite (``t[5] = nan s is not a finite
        time``) or that goes backwards (``t[17] = 3.2 s is before t[16] = 3.3 s``).
    """
    t = np.asarray(t, dtype=np.float64)
    if t.shape != (n,):
        raise ValueError(f"t must have shape ({n},), one time per sample, got {t.shape}")
    bad = np.flatnonzero(~np.isfinite(t))
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"t[{i}] = {float(t[i])} s is not a finite time")
    dt = np.empty(n)
    if n:
        dt[0] = dt0
        if t_prev is not None:
            dt[0] = float(t[0]) - float(t_prev)
            if not dt[0] >= 0.0:
                raise ValueError(
                    f"t[0] = {float(t[0])} s is before the previous sample's t = {float(t_prev)} s"
                )
        np.subtract(t[1:], t[:-1], out=dt[1:])
        back = np.flatnonzero(dt[1:] < 0.0)
        if back.size:
            i = int(back[0]) + 1
            raise ValueError(f"t[{i}] = {float(t[i])} s is before t[{i - 1}] = {float(t[i - 1])} s")
    return dt


class OrientationFilter(ABC):
    """Base class of every orientation estimator.

    Parameters
    ----------
    rate : float
        Nominal sample rate, Hz; ``update`` uses ``dt = 1/rate`` unless given one.

    Notes
    -----
    Subclasses implement :meth:`update` and :meth:`reset`; :meth:`run` loops
    :meth:`update` over whole arrays and may be overridden by a faster path that gives
    identical results. Until the first accelerometer sample, :attr:`quaternion` is the
    identity; the first sample initialises the estimate from gravity (and the magnetic
    field in 9D), so the output is meaningful from the first sample on.
    """

    #: Registry name, set by each subclass.
    name: str = ""
    #: Whether the filter provides :attr:`covariance` and ``run(..., with_covariance=True)``.
    has_covariance: bool = False

    def __init__(self, rate: float):
        rate = float(rate)
        if not np.isfinite(rate) or rate <= 0:
            raise ValueError(f"rate must be a positive sample rate in Hz, got {rate!r}")
        self.rate = rate
        self.dt = 1.0 / rate
        #: Steps longer than this are gaps, s (module docstring: Time).
        self.max_dt = max(GAP_TIME, GAP_PERIODS * self.dt)

    @abstractmethod
    def update(self, gyr, acc, mag=None, dt: float | None = None) -> np.ndarray:
        """Process one sample and return the new orientation, shape (4,).

        Parameters
        ----------
        gyr : array_like, shape (3,)
            Angular rate, rad/s, sensor frame.
        acc : array_like, shape (3,)
            Specific force, m/s², sensor frame.
        mag : array_like of shape (3,), optional
            Magnetic field, µT, sensor frame.
        dt : float, optional
            Time since the previous sample, s; defaults to ``1/rate``. Zero is a
            duplicate time, beyond :attr:`max_dt` a gap (module docstring: Time).

        Returns
        -------
        numpy.ndarray, shape (4,)
            Sensor-to-ENU orientation, ``[w, x, y, z]``, unit norm. A sample containing
            NaN is skipped: the state is kept and the previous estimate returned.

        Raises
        ------
        ValueError
            For a negative, NaN or infinite ``dt``.
        """

    @abstractmethod
    def reset(self) -> None:
        """Forget all state; the next sample initialises the filter again."""

    @property
    @abstractmethod
    def quaternion(self) -> np.ndarray:
        """Current sensor-to-ENU orientation, shape (4,), ``[w, x, y, z]``."""

    @property
    def covariance(self) -> np.ndarray:
        """Covariance of the orientation error, rad², shape (3, 3) (module docstring:
        Uncertainty).

        Raises
        ------
        ConfigError
            For a filter without an error model (``has_covariance`` false).
        """
        raise self._no_covariance()

    def _no_covariance(self) -> ConfigError:
        """The error for asking a filter without an error model for its covariance."""
        return ConfigError(
            f"the {self.name or type(self).__name__!r} filter provides no orientation covariance "
            f"(gimbalkit.filters.base, Uncertainty); the 'robust' filter does"
        )

    def run(self, gyr, acc, mag=None, *, t=None, t_prev=None, with_covariance=False):
        """Run the filter over whole arrays, continuing from the current state.

        Parameters
        ----------
        gyr, acc : array_like, shape (N, 3)
            rad/s and m/s², sensor frame.
        mag : array_like of shape (N, 3), optional
            µT, sensor frame.
        t : array_like of shape (N,), optional
            Sample times, s, non-decreasing: each step uses its own ``dt``, the first
            ``1/rate``; duplicates and gaps as in the module docstring (Time). Without
            it the samples are ``1/rate`` apart.
        with_covariance : bool
            Also return the error covariance after each sample (module docstring:
            Uncertainty); only for a filter with ``has_covariance``.

        Returns
        -------
        numpy.ndarray, shape (N, 4)
            The orientation after each sample; ``(Q, P)`` with ``with_covariance``.

        Raises
        ------
        ValueError
            For arrays of the wrong shape, and times that go backwards or are not finite
            (naming the index).
        ConfigError
            For ``with_covariance`` on a filter without an error model.
        """
        if with_covariance:
            raise self._no_covariance()
        gyr, acc, mag = check_batch_inputs(gyr, acc, mag)
        n = gyr.shape[0]
        dts = [self.dt] * n if t is None else step_times(t, n, self.dt, t_prev).tolist()
        out = np.empty((n, 4))
        for i in range(n):
            out[i] = self.update(gyr[i], acc[i], None if mag is None else mag[i], dt=dts[i])
        return out
