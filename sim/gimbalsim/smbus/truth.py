"""What the simulated sensors measure: a pluggable "truth" callable.

A truth is any callable ``truth(t) -> TruthSample`` (or a ``(gyr, acc, mag)`` tuple) giving,
at time ``t`` in seconds, the true angular rate (rad/s), specific force (m/s²) and magnetic
field (µT) in the **sensor frame** that gimbalkit's drivers report (see each driver's axis
map); optionally the true sensor-to-world (ENU) orientation ``q`` [w, x, y, z]. The
register models convert it into each chip's own axes, ranges and counts, so a driver
that reads the registers correctly gets the truth back to within one count.

Any motion model with such a callable can drive the fakes (the motion/IMU models in
:mod:`gimbalsim` do, see :func:`from_motion`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gimbalkit.quat import from_axis_angle_s, from_matrix

STANDARD_GRAVITY = 9.80665
#: A mid-latitude field in ENU, µT: 20 north, 45 down (about Europe's).
EARTH_FIELD_ENU = (0.0, 20.0, -45.0)


@dataclass(frozen=True)
class TruthSample:
    """True sensor-frame quantities at one instant.

    Attributes
    ----------
    gyr : numpy.ndarray (3,)
        Angular rate, rad/s.
    acc : numpy.ndarray (3,)
        Specific force, m/s² (+9.81 on the up axis at rest).
    mag : numpy.ndarray (3,)
        Magnetic field, µT.
    q : numpy.ndarray (4,) or None
        Sensor-to-world orientation [w, x, y, z], when the motion model knows it.
    """

    gyr: np.ndarray
    acc: np.ndarray
    mag: np.ndarray
    q: np.ndarray | None = None


Truth = Callable[[float], "TruthSample | tuple"]


def as_truth_sample(value) -> TruthSample:
    """Accept a TruthSample or a ``(gyr, acc, mag[, q])`` tuple from a truth callable."""
    if isinstance(value, TruthSample):
        return value
    parts = tuple(value)
    if len(parts) not in (3, 4):
        raise ValueError(
            f"a truth callable must return TruthSample or (gyr, acc, mag[, q]), got {len(parts)} items"
        )
    gyr, acc, mag = (np.asarray(p, dtype=float).reshape(3) for p in parts[:3])
    q = None if len(parts) == 3 or parts[3] is None else np.asarray(parts[3], float).reshape(4)
    return TruthSample(gyr, acc, mag, q)


def still(acc=(0.0, 0.0, STANDARD_GRAVITY), gyr=(0.0, 0.0, 0.0), mag=EARTH_FIELD_ENU, q=None) -> Truth:
    """A sensor at rest: by default flat, facing north (identity orientation in ENU)."""
    sample = TruthSample(
        np.asarray(gyr, float),
        np.asarray(acc, float),
        np.asarray(mag, float),
        None if q is None else np.asarray(q, float),
    )
    return lambda t: sample


def spinning(rate_rad_s: float = 1.0, field=EARTH_FIELD_ENU) -> Truth:
    """A flat sensor yawing about +z (up) at a constant rate, from identity at t = 0.

    The field in the sensor frame turns the other way: ``m_s = Rz(-ψ) m_world``.
    """
    field = np.asarray(field, float)

    def truth(t: float) -> TruthSample:
        psi = rate_rad_s * t
        c, s = math.cos(psi), math.sin(psi)
        mag = np.array([c * field[0] + s * field[1], -s * field[0] + c * field[1], field[2]])
        q = np.array(from_axis_angle_s((0.0, 0.0, 1.0), psi))
        return TruthSample(np.array([0.0, 0.0, rate_rad_s]), np.array([0.0, 0.0, STANDARD_GRAVITY]), mag, q)

    return truth


def from_trajectory(traj, imu=None) -> Truth:
    """Drive the register models from a :class:`gimbalsim.motion.Trajectory`.

    Parameters
    ----------
    traj : gimbalsim.motion.Trajectory
        True motion on a sample grid (``t``, ``quat``, ``gyr``, ``acc``, ``mag``).
    imu : gimbalsim.imu_model.ImuModel or None
        Sensor errors (noise, bias, scale...) to apply first; ideal sensors when None.

    Returns
    -------
    callable
        ``truth(t)``: the sample at or before ``t`` (sample-and-hold; the first sample
        before ``traj.t[0]``, the last after the end), with the true orientation as ``q``.
    """
    t_grid = np.asarray(traj.t, float)
    if imu is not None:
        meas = imu.measure(traj)
        gyr, acc, mag = meas.gyr, meas.acc, meas.mag
    else:
        gyr, acc, mag = traj.gyr, traj.acc, traj.mag
    quat = np.asarray(traj.quat, float)
    last = len(t_grid) - 1

    def truth(t: float) -> TruthSample:
        k = int(np.searchsorted(t_grid, t, side="right")) - 1
        k = min(max(k, 0), last)
        return TruthSample(gyr[k], acc[k], mag[k], quat[k])

    return truth


def orientation_from_vectors(acc, mag) -> np.ndarray:
    """Sensor-to-ENU quaternion [w, x, y, z] of a sensor at rest (TRIAD on gravity, field).

    Up is the specific force direction, East is field × up, North is up × East.
    """
    up = np.asarray(acc, float) / np.linalg.norm(acc)
    east = np.cross(np.asarray(mag, float), up)
    east /= np.linalg.norm(east)
    north = np.cross(up, east)
    r = np.vstack([east, north, up])  # rows: world axes in sensor coordinates
    return from_matrix(r)
