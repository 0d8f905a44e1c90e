"""Machinery shared by the classic filters (Madgwick, Mahony, complementary).

* :func:`initial_orientation` — the sensor-to-ENU orientation from one accelerometer
  (and magnetometer) sample, used to start every filter at the first sample.
* :class:`ScalarFilter` — the :class:`~gimbalkit.filters.base.OrientationFilter`
  plumbing on plain floats: argument unpacking, NaN skipping, initialisation, ``run``
  without per-sample numpy calls. A subclass only writes ``_step`` on floats.
* :func:`make_params` — builds a parameter dataclass from keyword overrides, with an
  error naming the known fields.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import fields

import numpy as np

from gimbalkit.filters.base import OrientationFilter, check_batch_inputs, check_dt, step_times
from gimbalkit.quat import normalize_s

_isfinite = math.isfinite


def make_params(cls, params: dict):
    """``cls(**params)`` with a ValueError that lists the known fields on a typo.

    Parameters
    ----------
    cls : dataclass type
        The filter's parameter dataclass.
    params : dict
        Overrides by field name.
    """
    known = [f.name for f in fields(cls)]
    unknown = sorted(set(params) - set(known))
    if unknown:
        raise ValueError(
            f"unknown parameter(s) {', '.join(unknown)} for {cls.__name__}; known: {', '.join(known)}"
        )
    return cls(**params)


def _matrix_to_quat(r00, r01, r02, r10, r11, r12, r20, r21, r22):
    """Unit quaternion of a rotation matrix (Shepperd's method: largest pivot first).

    The classics' own pivot formulas (``s = 2 sqrt(1 + pivot)``, divided out), mirrored
    by their compiled twins in ``csrc/gk_classic.c``; :func:`gimbalkit.quat.from_matrix_s`
    (Markley's unnormalised form) differs from them in the last bits.
    """
    tr = r00 + r11 + r22
    if tr > 0.0:
        s = 2.0 * math.sqrt(1.0 + tr)
        w, x, y, z = 0.25 * s, (r21 - r12) / s, (r02 - r20) / s, (r10 - r01) / s
    elif r00 > r11 and r00 > r22:
        s = 2.0 * math.sqrt(1.0 + r00 - r11 - r22)
        w, x, y, z = (r21 - r12) / s, 0.25 * s, (r01 + r10) / s, (r02 + r20) / s
    elif r11 > r22:
        s = 2.0 * math.sqrt(1.0 + r11 - r00 - r22)
        w, x, y, z = (r02 - r20) / s, (r01 + r10) / s, 0.25 * s, (r12 + r21) / s
    else:
        s = 2.0 * math.sqrt(1.0 + r22 - r00 - r11)
        w, x, y, z = (r10 - r01) / s, (r02 + r20) / s, (r12 + r21) / s, 0.25 * s
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    return normalize_s((w, x, y, z))


def initial_orientation(ax, ay, az, mx=None, my=None, mz=None):
    """Sensor-to-ENU orientation from one accelerometer and optional magnetometer sample.

    Parameters
    ----------
    ax, ay, az : float
        Specific force, sensor frame (any unit; only its direction is used). At rest it
        points up, so it is the world's +z axis seen in the sensor frame.
    mx, my, mz : float, optional
        Magnetic field, sensor frame (any unit). Its horizontal part points to magnetic
        north, the world's +y axis.

    Returns
    -------
    tuple of 4 floats or None
        ``(w, x, y, z)``, or None when ``acc`` is zero (no gravity direction). Without
        a usable magnetometer the heading is chosen so that the rotation is the
        shortest one that takes the measured up direction to +z.

    Notes
    -----
    With ``u`` = up and ``m`` = field in the sensor frame, east is ``e = m × u``
    (north × up = east) and north ``n = u × e``; the rows of the sensor-to-world matrix
    are the world axes expressed in the sensor frame, ``R = [e; n; u]``.
    """
    na = math.sqrt(ax * ax + ay * ay + az * az)
    if not na > 0.0:
        return None
    ux, uy, uz = ax / na, ay / na, az / na
    if mx is not None:
        ex, ey, ez = my * uz - mz * uy, mz * ux - mx * uz, mx * uy - my * ux
        ne = math.sqrt(ex * ex + ey * ey + ez * ez)
        if ne > 1e-9 * max(1.0, math.sqrt(mx * mx + my * my + mz * mz)):
            ex, ey, ez = ex / ne, ey / ne, ez / ne
            nx, ny, nz = uy * ez - uz * ey, uz * ex - ux * ez, ux * ey - uy * ex
            return _matrix_to_quat(ex, ey, ez, nx, ny, nz, ux, uy, uz)
    # Shortest arc from u to +z: axis u × z = (uy, -ux, 0), cos(angle) = uz.
    if uz < -1.0 + 1e-12:
        return (0.0, 1.0, 0.0, 0.0)  # upside down: half turn about x
    return normalize_s((1.0 + uz, uy, -ux, 0.0))


class ScalarFilter(OrientationFilter):
    """Base of the float-math classics: initialisation, NaN skipping, fast ``run``.

    Subclasses implement ``_step(q, gx, gy, gz, ax, ay, az, mx, my, mz, dt, predict) -> q``
    on floats (``mx`` is None in 6D) and may override ``_reset_state``. The timing rules
    of :mod:`gimbalkit.filters.base` are applied here: ``_step`` sees ``dt`` in
    ``(0, max_dt]`` with ``predict`` True, or the nominal ``1/rate`` with ``predict``
    False for a duplicate time (correction only) and True for a gap.
    """

    def __init__(self, rate: float):
        super().__init__(rate)
        self._q = (1.0, 0.0, 0.0, 0.0)
        self._initialised = False
        self._reset_state()

    # -- subclass hooks -------------------------------------------------------------
    def _reset_state(self) -> None:
        """Forget filter-specific state (bias estimates and the like)."""

    def _step(self, q, gx, gy, gz, ax, ay, az, mx, my, mz, dt, predict):  # pragma: no cover
        raise NotImplementedError

    # -- interface ------------------------------------------------------------------
    def reset(self) -> None:
        """Forget all state; the next sample initialises the filter again."""
        self._q = (1.0, 0.0, 0.0, 0.0)
        self._initialised = False
        self._reset_state()

    @property
    def quaternion(self) -> np.ndarray:
        """Current sensor-to-ENU orientation, shape (4,), ``[w, x, y, z]``."""
        return np.array(self._q)

    def _sample(self, gx, gy, gz, ax, ay, az, mx, my, mz, dt):
        # A sample with NaN/inf anywhere is skipped as a whole: state kept (base contract).
        if not (
            _isfinite(gx)
            and _isfinite(gy)
            and _isfinite(gz)
            and _isfinite(ax)
            and _isfinite(ay)
            and _isfinite(az)
        ):
            return
        if mx is not None and not (_isfinite(mx) and _isfinite(my) and _isfinite(mz)):
            return
        if not self._initialised:
            q0 = initial_orientation(ax, ay, az, mx, my, mz)
            if q0 is None:
                return  # no gravity direction yet: stay uninitialised
            self._q = q0
            self._initialised = True
            return
        predict = True
        if dt > self.max_dt:  # a gap: one nominal period, no huge step
            dt = self.dt
        elif dt == 0.0:  # a duplicate time: the correction only
            dt = self.dt
            predict = False
        self._q = self._step(self._q, gx, gy, gz, ax, ay, az, mx, my, mz, dt, predict)

    def update(self, gyr, acc, mag=None, dt: float | None = None) -> np.ndarray:
        """Process one sample and return the new orientation, shape (4,).

        Parameters
        ----------
        gyr : array_like, shape (3,)
            Angular rate, rad/s, sensor frame.
        acc : array_like, shape (3,)
            Specific force, m/s², sensor frame.
        mag : array_like of shape (3,), optional
            Magnetic field, µT, sensor frame (9D); None for 6D.
        dt : float, optional
            Time since the previous sample, s; defaults to ``1/rate``. Zero is a
            duplicate time (correction without prediction), beyond ``max_dt`` a gap
            (one nominal period): :mod:`gimbalkit.filters.base`, Time.

        Returns
        -------
        numpy.ndarray, shape (4,)
            Sensor-to-ENU ``[w, x, y, z]``. The first sample initialises the estimate
            from gravity (and the field); a sample containing NaN is skipped.

        Raises
        ------
        ValueError
            For inputs that are not 3 numbers each, and a negative, NaN or infinite ``dt``.
        """
        try:
            gx, gy, gz = (float(v) for v in gyr)
            ax, ay, az = (float(v) for v in acc)
            if mag is None:
                mx = my = mz = None
            else:
                mx, my, mz = (float(v) for v in mag)
        except (TypeError, ValueError):
            raise ValueError(
                f"gyr, acc (and mag) must each be 3 numbers; got gyr={gyr!r}, acc={acc!r}, mag={mag!r}"
            ) from None
        dt = self.dt if dt is None else check_dt(dt)
        self._sample(gx, gy, gz, ax, ay, az, mx, my, mz, dt)
        return np.array(self._q)

    def run(self, gyr, acc, mag=None, *, t=None, t_prev=None, with_covariance=False) -> np.ndarray:
        """Run over whole arrays (same result as an ``update`` loop, without numpy per sample).

        Parameters
        ----------
        gyr, acc : array_like, shape (N, 3)
            rad/s and m/s², sensor frame.
        mag : array_like of shape (N, 3), optional
            µT, sensor frame.
        t : array_like of shape (N,), optional
            Sample times, s, non-decreasing: each step uses its own ``dt``, the first
            ``1/rate`` (duplicates and gaps: :mod:`gimbalkit.filters.base`, Time).
            Without it the samples are ``1/rate`` apart.
        t_prev : float, optional
            Time of the sample before ``t[0]``, s, when this run continues an earlier
            one: the first step is then ``t[0] - t_prev`` instead of ``1/rate``.
        with_covariance : bool
            Refused: the classic filters have no error model
            (:mod:`gimbalkit.filters.base`, Uncertainty).

        Returns
        -------
        numpy.ndarray, shape (N, 4)

        Raises
        ------
        ValueError
            For arrays of the wrong shape, and times that go backwards or are not finite
            (naming the index).
        ConfigError
            For ``with_covariance``.
        """
        if with_covariance:
            raise self._no_covariance()
        gyr, acc, mag = check_batch_inputs(gyr, acc, mag)
        n = gyr.shape[0]
        dts = itertools.repeat(self.dt, n) if t is None else step_times(t, n, self.dt, t_prev).tolist()
        out: list[tuple[float, ...]] = []
        append = out.append
        sample = self._sample
        if mag is None:
            for (gx, gy, gz), (ax, ay, az), dt in zip(gyr.tolist(), acc.tolist(), dts):
                sample(gx, gy, gz, ax, ay, az, None, None, None, dt)
                append(self._q)
        else:
            for (gx, gy, gz), (ax, ay, az), (mx, my, mz), dt in zip(
                gyr.tolist(), acc.tolist(), mag.tolist(), dts
            ):
                sample(gx, gy, gz, ax, ay, az, mx, my, mz, dt)
                append(self._q)
        return np.array(out, dtype=np.float64).reshape(-1, 4)
