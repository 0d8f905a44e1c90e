"""The one sample type that flows from every source (serial, I2C, log) into the filters."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class Sample:
    """One IMU sample in SI units, in the sensor frame.

    Attributes
    ----------
    t : float
        Sample time in seconds on the host's monotonic clock (for device-timestamped
        sources: the device time mapped to host time).
    gyr : numpy.ndarray, shape (3,)
        Angular rate, rad/s, sensor frame.
    acc : numpy.ndarray, shape (3,)
        Specific force, m/s², sensor frame (reads about +9.81 on the up axis at rest).
    mag : numpy.ndarray of shape (3,), or None
        Magnetic field, µT, sensor frame; None for 6-axis sensors.
    temp : float or None
        Sensor temperature, °C, when the device reports it.
    seq : int or None
        Device sequence number (unwrapped), when the transport carries one.
    """

    t: float
    gyr: np.ndarray
    acc: np.ndarray
    mag: np.ndarray | None = None
    temp: float | None = None
    seq: int | None = None
