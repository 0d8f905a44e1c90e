"""The one interface every orientation filter implements.

A filter estimates the sensor-to-ENU orientation (Hamilton, scalar first) from
gyroscope (rad/s), accelerometer (m/s²) and, optionally, magnetometer (µT) samples in
the sensor frame. 6D when ``mag`` is None, 9D with it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np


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

    def __init__(self, rate: float):
        rate = float(rate)
        if not np.isfinite(rate) or rate <= 0:
            raise ValueError(f"rate must be a positive sample rate in Hz, got {rate!r}")
        self.rate = rate
        self.dt = 1.0 / rate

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
            Time since the previous sample, s; defaults to ``1/rate``.

        Returns
        -------
        numpy.ndarray, shape (4,)
            Sensor-to-ENU orientation, ``[w, x, y, z]``, unit norm. A sample containing
            NaN is skipped: the state is kept and the previous estimate returned.
        """

    @abstractmethod
    def reset(self) -> None:
        """Forget all state; the next sample initialises the filter again."""

    @property
    @abstractmethod
    def quaternion(self) -> np.ndarray:
        """Current sensor-to-ENU orientation, shape (4,), ``[w, x, y, z]``."""

    def run(self, gyr, acc, mag=None) -> np.ndarray:
        """Run the filter over whole arrays, continuing from the current state.

        Parameters
        ----------
        gyr, acc : array_like, shape (N, 3)
            rad/s and m/s², sensor frame, sampled at ``rate``.
        mag : array_like of shape (N, 3), optional
            µT, sensor frame.

        Returns
        -------
        numpy.ndarray, shape (N, 4)
            The orientation after each sample.
        """
        gyr, acc, mag = check_batch_inputs(gyr, acc, mag)
        out = np.empty((gyr.shape[0], 4))
        for i in range(gyr.shape[0]):
            out[i] = self.update(gyr[i], acc[i], None if mag is None else mag[i])
        return out
