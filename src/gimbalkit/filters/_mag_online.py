"""Online magnetometer hard- and soft-iron calibration for the flagship filter.

:class:`OnlineMagCalibration` estimates, strictly causally, the calibration
``m_cal = soft_iron @ (m_raw − hard_iron)`` of :mod:`gimbalkit.calibration` from the
stream the filter sees, from how the measured field turns against the gyro's rate.

Kinematics. The Earth's field is fixed in the world, so in the sensor frame the true field
``m_t`` obeys ``ṁ_t = −ω × m_t``. With ``m = S m_t + b`` and ``W = S⁻¹`` (symmetric, the
convention of :mod:`gimbalkit.calibration`), ``m_t = W (m − b)`` and ::

    W ṁ + ω × (W m) − ω × c = 0,        c = W b

which is linear in the six entries of ``W`` and in ``c`` (MAGYC-LS, Rodríguez-Martínez
and Troni, IEEE J. Oceanic Eng. 2025, doi:10.1109/JOE.2024.3523701). It is homogeneous:
the scale of ``W`` is fixed by ``trace W = 3`` (8 unknowns), and ``soft_iron`` is then
normalised to ``det = 1`` as :func:`gimbalkit.calibration.fit_magnetometer` does without a
World Magnetic Model value. Integrated over an interval (no numerical derivative of the
noisy field), with the trapezoidal rule on the mid-step rate ``ω̄`` and field ``m̄`` ::

    W (m_end − m_start) + Σ Δt ω̄ × (W m̄) − (Σ Δt ω̄) × c = 0

An interval closes each time the sensor has turned by :data:`SAMPLE_TURN` (the integral
of the rate's magnitude); one that takes longer than
:data:`MAX_INTERVAL` (the sensor nearly still: little information, much gyro drift) or
less than :data:`MIN_INTERVAL` (a turn so fast that the magnetometer's own measurement
time blurs it) is dropped. Its three equations enter the normal equations ``H x = g`` of a least-squares
fit over all intervals so far; the fit is solved (Cholesky) every :data:`FIT_INTERVAL`
seconds of stream time. The parameters' standard errors come from ``H⁻¹`` and the
residual variance. No coverage of the sphere is needed: rotation about two axes that are
not parallel makes the hard iron observable (Troni and Whitcomb, RSS 2013), which a
hand-held or gimbal motion gives in seconds.

Binned buffer. The field at each interval's end also goes into one of the 100
equal-area regions of :mod:`gimbalkit.calibration.coverage` (by its direction corrected
with the current estimate; before convergence, relative to the mean of the samples
taken). A region holds its newest sample: ``coverage`` is the share of regions filled,
and the calibrated norms of the buffer give the plausibility check.

Two stages. The same intervals also feed a hard-iron-only fit (``W = I``, three
unknowns ``b``: ``Δm + Σ Δt ω̄ × m̄ − Ω × b = 0``), which two axes of rotation make
observable within seconds (Troni and Whitcomb, RSS 2013; PX4's ``MagBiasEstimator`` does
the same with an observer). Until the full fit is accepted, a hard-iron solution from at
least 8 intervals (40° of turn) whose standard error (which carries the misfit of the
soft iron it ignores) is within :data:`HARD_SIGMA` of the field is used (``stage`` 1,
soft iron the identity). Its heading is off by the soft iron it ignores (7–25° RMS on
BROAD with 12 % of it), but the alternative, the first raw sample's held on the gyro, is
off by up to 180° with tens of µT of hard iron: an uninformed heading (π/√3 rad RMS) is
worse than almost any hard-iron estimate, hence the loose :data:`HARD_SIGMA`. A solution
within :data:`HARD_ZERO_SIGMAS` standard errors of zero is no evidence of a hard iron:
it waits for a fit within :data:`CONVERGED_SIGMA`, then takes zero (a calibrated sensor
keeps its field, rather than a small hard iron made of the soft iron the fit ignores). The full
fit (``stage`` 2) is only entered on a soft iron more than :data:`SOFT_IDENTITY_SIGMAS`
standard errors from the identity (the same rule: a calibrated sensor keeps its field,
not a soft iron made of the fit's noise), and only once the binned buffer, calibrated by it, covers
:data:`FULL_MIN_COVERAGE` of the sphere, the least
:func:`gimbalkit.calibration.fit_magnetometer` fits an ellipsoid on: below it (a
translation trial, 0.04–0.20) the soft iron is not seen well enough to trust, however
small the kinematic fit's standard errors. Once at stage 2 the hard-iron-only fit is no
longer used. Each change of stage (``stage`` rises) is for the filter a new calibration:
it restarts its heading on it.

Acceptance. A full solution replaces the estimate when ``W`` is positive definite, the hard
iron's standard error is at most :data:`CONVERGED_SIGMA` of the field, the soft iron's at
most :data:`CONVERGED_SIGMA`, the buffer calibrated by it covers
:data:`FULL_MIN_COVERAGE` of the sphere (its fields' directions, not those of their noise
about a mean, which a sensor barely turning spreads everywhere), and it is plausible by
the thresholds of the calibration verdicts (:mod:`gimbalkit.calibration.quality`): norm
residual at most ``MAG_MAX_RESIDUAL_PCT``, field within ``MAG_FIELD_RANGE_UT``, hard iron
below ``MAG_MAX_HARD_IRON_UT``. The first accepted solution (of either stage) sets
``converged``. After it,
intervals the caller flags as magnetically disturbed are dropped (a magnet near the
sensor breaks the kinematic model). A seed calibration (a calibration file's) starts the
estimate converged; the online fit then refines it.

Everything is plain float arithmetic (the C twin, ``csrc/gk_mag_online.c``, follows it
statement by statement); only the region lookup uses the calibration module's numpy
function, once per interval.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from gimbalkit.calibration.coverage import REGIONS, region_index
from gimbalkit.calibration.magnetometer import MIN_COVERAGE, MagCalibration
from gimbalkit.calibration.quality import MAG_FIELD_RANGE_UT, MAG_MAX_HARD_IRON_UT, MAG_MAX_RESIDUAL_PCT
from gimbalkit.errors import ConfigError

__all__ = [
    "CONVERGED_SIGMA",
    "FIT_INTERVAL",
    "FULL_MIN_COVERAGE",
    "MAX_INTERVAL",
    "MIN_INTERVAL",
    "SAMPLE_TURN",
    "SOFT_IDENTITY_SIGMAS",
    "MagCalibrationState",
    "OnlineMagCalibration",
    "seed_calibration",
    "state_from",
]

#: Turn of the sensor that closes an interval of the kinematic fit, rad (a quarter of a
#: coverage region's ~20° width).
SAMPLE_TURN = math.radians(5.0)
#: Longest interval, s; a slower turn is dropped.
MAX_INTERVAL = 1.0
#: Shortest interval, s; a faster turn (above 250 °/s) is dropped: within one
#: magnetometer measurement (7.2–9 ms on an AK8963, AK8963 datasheet, MS1356-E-02) the
#: field would turn by more than 2°, which the model, taking the sample as instantaneous,
#: cannot tell from soft iron.
MIN_INTERVAL = 0.02
#: Stream time between two solutions of the fit, s.
FIT_INTERVAL = 1.0
#: Largest standard error, relative (hard iron: to the field; soft iron: absolute), of an
#: accepted solution: 5 %, the order of the soft iron nobody calibrated.
CONVERGED_SIGMA = 0.05
#: Largest standard error of an accepted hard-iron-only solution, relative to the field
#: (0.4 of ~45 µT: a heading error of ~45° at a 65° dip, still below an uninformed
#: heading's 104° RMS). Chosen on BROAD among 0.10, 0.25, 0.40, 1.0 (the calibration
#: guide has the leave-trials-out figures); from 0.25 up it does not bind there, the
#: :data:`HARD_ZERO_SIGMAS` test does.
HARD_SIGMA = 0.40
#: A hard-iron-only solution with a standard error within :data:`CONVERGED_SIGMA` of the
#: field and within this many standard errors of zero is taken as zero: no evidence of a
#: hard iron, the field is used as given (3σ: 99.7 % of a normal error).
HARD_ZERO_SIGMAS = 3.0
#: A full solution whose trace-normalised ``W`` is within this many standard errors of
#: the identity in every free entry (``w11``, ``w22``, ``w12``, ``w13``, ``w23``) is no
#: evidence of a soft iron: stage 2 is not entered on it (the stage-1 estimate stays),
#: as a hard iron within :data:`HARD_ZERO_SIGMAS` of zero is taken as zero. Once at
#: stage 2, every solution passing the other tests refines the estimate.
SOFT_IDENTITY_SIGMAS = 3.0
#: Least coverage of the binned buffer a full (soft-iron) solution is tried with: the
#: least :func:`gimbalkit.calibration.fit_magnetometer` fits an ellipsoid on (0.3).
FULL_MIN_COVERAGE = MIN_COVERAGE
#: Fewest intervals, and fewest buffer regions, a solution is tried with.
_MIN_INTERVALS = 20
_MIN_REGIONS = 10
#: ... for the hard-iron-only fit (3 unknowns: 8 intervals, 24 equations, 40° of turn;
#: 4 regions for the field strength its plausibility test needs).
_MIN_HARD_INTERVALS = 4
_MIN_HARD_REGIONS = 4
#: Unknowns: w11, w22, w12, w13, w23 (w33 = 3 − w11 − w22), c1, c2, c3.
_N = 8


@dataclass(frozen=True)
class MagCalibrationState:
    """What the flagship's online magnetometer calibration knows (``f.mag_calibration``).

    Attributes
    ----------
    calibration : MagCalibration
        The current estimate: ``hard_iron`` (3,) µT, ``soft_iron`` (3, 3) symmetric with
        ``det = 1``, ``field_uT``, ``coverage`` (share of the 100 equal-area regions the
        buffer holds a sample in), ``residual_pct`` (of the buffer's calibrated norms at
        the last accepted solution), ``method = "online"``. The identity until the first
        accepted solution (unless seeded).
    converged : bool
        Whether a solution has been accepted (or a seed given): only then does the filter use
        the magnetometer for heading; before, heading is held on the gyro (and its
        covariance says heading is unknown).
    fits : int
        Solutions accepted so far.
    sigma_hard_uT : float
        Standard error of the hard iron of the last accepted solution, µT (inf before).
    stage : int
        0: nothing accepted; 1: hard iron only (soft iron the identity); 2: hard and soft
        iron (also a seed).
    """

    calibration: MagCalibration
    converged: bool
    fits: int
    sigma_hard_uT: float
    stage: int = 0

    @property
    def hard_iron(self) -> np.ndarray:
        """Hard iron, µT, sensor frame, shape (3,)."""
        return self.calibration.hard_iron

    @property
    def soft_iron(self) -> np.ndarray:
        """Soft-iron correction, shape (3, 3): ``m_cal = soft_iron @ (m_raw − hard_iron)``."""
        return self.calibration.soft_iron

    @property
    def coverage(self) -> float:
        """Share of the sphere of field directions in the buffer, [0, 1]."""
        return self.calibration.coverage


def seed_calibration(seed) -> MagCalibration | None:
    """The seed of an online calibration from what a caller passes as ``mag_seed``.

    Parameters
    ----------
    seed : MagCalibration, str, os.PathLike or None
        A calibration, or the path of a calibration file (TOML, :func:`gimbalkit.calibration.load`)
        holding a magnetometer part.

    Returns
    -------
    MagCalibration or None

    Raises
    ------
    gimbalkit.errors.ConfigError
        The file cannot be read, holds no magnetometer calibration, or ``seed`` is of
        another type.
    """
    if seed is None or isinstance(seed, MagCalibration):
        return seed
    if isinstance(seed, (str, os.PathLike)):
        from gimbalkit.calibration.calfile import load

        mag = load(seed).mag
        if mag is None:
            raise ConfigError(f"{os.fspath(seed)}: mag_seed: the calibration file holds no [mag] calibration")
        return mag
    raise ConfigError(
        f"mag_seed must be a MagCalibration or a calibration file path, got {type(seed).__name__}"
    )


class OnlineMagCalibration:
    """Causal hard/soft-iron estimator fed one raw magnetometer sample at a time.

    Parameters
    ----------
    seed : MagCalibration, optional
        A saved calibration to start from: the estimate starts at it, converged.
    """

    def __init__(self, seed: MagCalibration | None = None):
        self._seed = seed
        self.reset()

    def reset(self) -> None:
        """Forget the fit, the buffer and the estimate (back to the seed, or to none)."""
        self._H = [0.0] * (_N * _N)
        self._g = [0.0] * _N
        self._r0 = 0.0
        self._Hh = [0.0] * 9  # hard-iron-only fit, 3 unknowns b
        self._gh = [0.0] * 3
        self._r0h = 0.0
        self._intervals = 0
        self._interrupt()
        self._t_fit = 0.0
        self._points = [[0.0, 0.0, 0.0] for _ in range(REGIONS)]
        self._filled = [False] * REGIONS
        self._n_filled = 0
        self._sum = [0.0, 0.0, 0.0]
        self._count = 0
        self.fits = 0
        self.sigma_hard_uT = math.inf
        if self._seed is not None:
            self.hard = [float(v) for v in self._seed.hard_iron]
            self.soft = [float(v) for v in np.asarray(self._seed.soft_iron, dtype=np.float64).ravel()]
            self.field_uT = float(self._seed.field_uT)
            self.residual_pct = float(self._seed.residual_pct)
            self.converged = True
            self.stage = 2
        else:
            self.hard = [0.0, 0.0, 0.0]
            self.soft = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
            self.field_uT = 0.0
            self.residual_pct = 0.0
            self.converged = False
            self.stage = 0

    def _interrupt(self) -> None:
        self._has_prev = False
        self._prev = [0.0] * 6  # previous field (µT) and rate (rad/s)
        self._start = [0.0, 0.0, 0.0]
        self._G = [0.0] * 18  # Σ Δt [ω̄]× M(m̄), 3×6 row-major
        self._om = [0.0, 0.0, 0.0]  # Σ Δt ω̄
        self._turn = 0.0
        self._t_int = 0.0

    def apply(self, mx: float, my: float, mz: float) -> tuple[float, float, float]:
        """The field corrected with the current estimate, µT (sensor frame)."""
        h = self.hard
        return _calibrated(mx, my, mz, h[0], h[1], h[2], self.soft)

    def step(
        self, mx: float, my: float, mz: float, wx: float, wy: float, wz: float, adv: float, disturbed: bool
    ) -> bool:
        """Take one raw sample; True when the estimate changed.

        Parameters
        ----------
        mx, my, mz : float
            Raw field, µT, sensor frame.
        wx, wy, wz : float
            Angular rate, rad/s, sensor frame (as measured: a gyro bias ``d`` adds
            ``d × m_t`` to the equations, which averages out as the sensor turns).
        adv : float
            Stream time since the previous sample, s (0 for a duplicate time).
        disturbed : bool
            The caller sees a magnetic disturbance: once converged, the open interval
            is dropped.
        """
        if disturbed and self.converged:
            self._has_prev = True
            self._prev = [mx, my, mz, wx, wy, wz]
            self._restart(mx, my, mz)
        elif not self._has_prev:
            self._has_prev = True
            self._prev = [mx, my, mz, wx, wy, wz]
            self._start = [mx, my, mz]
            self._take(mx, my, mz)
        else:
            p = self._prev
            ax, ay, az = 0.5 * (mx + p[0]), 0.5 * (my + p[1]), 0.5 * (mz + p[2])
            ox, oy, oz = 0.5 * (wx + p[3]) * adv, 0.5 * (wy + p[4]) * adv, 0.5 * (wz + p[5]) * adv
            self._prev = [mx, my, mz, wx, wy, wz]
            # Δt [ω̄]× M(m̄) with M(m) w = W m for w = (w11, w22, w33, w12, w13, w23):
            # M = [[x, 0, 0, y, z, 0], [0, y, 0, x, 0, z], [0, 0, z, 0, x, y]].
            G = self._G
            G[1] += -oz * ay
            G[2] += oy * az
            G[3] += -oz * ax
            G[4] += oy * ax
            G[5] += -oz * az + oy * ay
            G[6] += oz * ax
            G[8] += -ox * az
            G[9] += oz * ay
            G[10] += -ox * ax + oz * az
            G[11] += -ox * ay
            G[12] += -oy * ax
            G[13] += ox * ay
            G[15] += -oy * ay + ox * ax
            G[16] += -oy * az
            G[17] += ox * az
            om = self._om
            om[0] += ox
            om[1] += oy
            om[2] += oz
            self._turn += math.sqrt(ox * ox + oy * oy + oz * oz)
            self._t_int += adv
            if self._turn >= SAMPLE_TURN:
                if MIN_INTERVAL <= self._t_int <= MAX_INTERVAL:
                    self._accumulate(mx, my, mz)
                    self._take(mx, my, mz)
                self._restart(mx, my, mz)
            elif self._t_int > MAX_INTERVAL:
                self._restart(mx, my, mz)
        self._t_fit += adv
        if self._t_fit >= FIT_INTERVAL:
            self._t_fit = 0.0
            return self._solve()
        return False

    def _restart(self, mx: float, my: float, mz: float) -> None:
        self._start = [mx, my, mz]
        self._G = [0.0] * 18
        self._om = [0.0, 0.0, 0.0]
        self._turn = 0.0
        self._t_int = 0.0

    def _accumulate(self, mx: float, my: float, mz: float) -> None:
        """Add the closed interval's three equations ``A x = 0`` to the normal equations."""
        s, G, o = self._start, self._G, self._om
        dx, dy, dz = mx - s[0], my - s[1], mz - s[2]
        # Rows of A over (w11, w22, w33, w12, w13, w23, c1, c2, c3): M(Δm) + G, then
        # −[Ω]× (so that −[Ω]× c = −Ω × c).
        rows = (
            (dx + G[0], G[1], G[2], dy + G[3], dz + G[4], G[5], 0.0, o[2], -o[1]),
            (G[6], dy + G[7], G[8], dx + G[9], G[10], dz + G[11], -o[2], 0.0, o[0]),
            (G[12], G[13], dz + G[14], G[15], dx + G[16], dy + G[17], o[1], -o[0], 0.0),
        )
        H, g, Hh, gh = self._H, self._g, self._Hh, self._gh
        for a in rows:
            # Hard iron only, W = I: (a0 + a1 + a2) + (a6, a7, a8) · b = 0.
            yh = -(a[0] + a[1] + a[2])
            for i in range(3):
                gh[i] += a[6 + i] * yh
                for j in range(3):
                    Hh[i * 3 + j] += a[6 + i] * a[6 + j]
            self._r0h += yh * yh
            # w33 = 3 − w11 − w22: columns w11 and w22 absorb −w33's, 3 w33 moves right.
            r = (a[0] - a[2], a[1] - a[2], a[3], a[4], a[5], a[6], a[7], a[8])
            y = -3.0 * a[2]
            for i in range(_N):
                ri = r[i]
                g[i] += ri * y
                for j in range(_N):
                    H[i * _N + j] += ri * r[j]
            self._r0 += y * y
        self._intervals += 1

    def _take(self, mx: float, my: float, mz: float) -> None:
        """Put a field sample into its region of the binned buffer."""
        self._sum[0] += mx
        self._sum[1] += my
        self._sum[2] += mz
        self._count += 1
        k = self._region(mx, my, mz)
        if k >= 0:
            if not self._filled[k]:
                self._filled[k] = True
                self._n_filled += 1
            self._points[k] = [mx, my, mz]

    def _region(self, mx: float, my: float, mz: float) -> int:
        # By the calibrated direction once converged (also at stage 1: nearer the field's
        # direction than the mean is); before, relative to the mean of the samples.
        if self.converged:
            x, y, z = self.apply(mx, my, mz)
        else:
            c = 1.0 / self._count
            x, y, z = mx - self._sum[0] * c, my - self._sum[1] * c, mz - self._sum[2] * c
        if x * x + y * y + z * z <= 1e-18:
            return -1
        return int(region_index(np.array([[x, y, z]]))[0])

    def _solve(self) -> bool:
        """Try the full fit (once the buffer covers enough), else, before it was ever
        accepted, the hard-iron-only one; True when the estimate changed."""
        if (
            self._intervals >= _MIN_INTERVALS
            and self._n_filled >= max(_MIN_REGIONS, FULL_MIN_COVERAGE * REGIONS)
            and self._solve_full()
        ):
            return True
        if self.stage < 2 and self._intervals >= _MIN_HARD_INTERVALS and self._n_filled >= _MIN_HARD_REGIONS:
            return self._solve_hard()
        return False

    def _buffer_norms(self, bx: float, by: float, bz: float, soft: list[float]) -> tuple[float, float]:
        """Field strength (mean calibrated norm of the buffer), µT, and the norms' spread, %."""
        total = total2 = 0.0
        n = 0
        for j in range(REGIONS):
            if self._filled[j]:
                px, py, pz = self._points[j]
                vx, vy, vz = _calibrated(px, py, pz, bx, by, bz, soft)
                r = math.sqrt(vx * vx + vy * vy + vz * vz)
                total += r
                total2 += r * r
                n += 1
        field = total / n
        residual = (
            100.0 * math.sqrt(max(total2 / n - field * field, 0.0)) / field if field > 0.0 else math.inf
        )
        return field, residual

    def _covered(self, bx: float, by: float, bz: float, soft: list[float]) -> int:
        """Regions of the sphere the buffer's fields fill once calibrated with a candidate
        solution (the directions of the field, not of its noise about a mean)."""
        seen = [False] * REGIONS
        n = 0
        for j in range(REGIONS):
            if self._filled[j]:
                px, py, pz = self._points[j]
                vx, vy, vz = _calibrated(px, py, pz, bx, by, bz, soft)
                if vx * vx + vy * vy + vz * vz <= 1e-18:
                    continue
                k = int(region_index(np.array([[vx, vy, vz]]))[0])
                if not seen[k]:
                    seen[k] = True
                    n += 1
        return n

    def _solve_hard(self) -> bool:
        """The hard-iron-only fit (soft iron the identity); adopt it when its standard
        error is within :data:`CONVERGED_SIGMA` of the field it gives."""
        L = _cholesky(self._Hh, 3)
        if L is None:
            return False
        x = _cholesky_solve(L, self._gh, 3)
        H, g = self._Hh, self._gh
        rss = self._r0h
        for i in range(3):
            rss -= 2.0 * g[i] * x[i]
            for j in range(3):
                rss += x[i] * H[i * 3 + j] * x[j]
        s2 = max(rss, 0.0) / (3 * self._intervals - 3)
        var = 0.0
        for i in range(3):
            e = [0.0] * 3
            e[i] = 1.0
            var = max(var, _cholesky_solve(L, e, 3)[i] * s2)
        bx, by, bz = x
        sigma = math.sqrt(var)
        soft = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        field, residual = self._buffer_norms(bx, by, bz, soft)
        if bx * bx + by * by + bz * bz <= (HARD_ZERO_SIGMAS * sigma) ** 2:
            # No evidence of a hard iron: wait for a confident fit, then take the field as
            # given (a calibrated sensor), not a small hard iron made of the soft iron
            # the fit ignores.
            if sigma > CONVERGED_SIGMA * field:
                return False
            bx = by = bz = 0.0
            field, residual = self._buffer_norms(bx, by, bz, soft)
        if not (
            sigma <= HARD_SIGMA * field
            and MAG_FIELD_RANGE_UT[0] <= field <= MAG_FIELD_RANGE_UT[1]
            and bx * bx + by * by + bz * bz <= MAG_MAX_HARD_IRON_UT**2
        ):
            return False
        self._adopt(bx, by, bz, soft, field, residual, sigma, 1)
        return True

    def _adopt(self, bx, by, bz, soft, field, residual, sigma, stage) -> None:
        """A solution that passed its stage's tests becomes the calibration."""
        self.hard = [bx, by, bz]
        self.soft = soft
        self.field_uT = field
        self.residual_pct = residual
        self.sigma_hard_uT = sigma
        self.converged = True
        self.stage = stage
        self.fits += 1

    def _solve_full(self) -> bool:
        """Solve the full fit; adopt the solution when it passes the acceptance tests."""
        L = _cholesky(self._H, _N)
        if L is None:
            return False
        x = _cholesky_solve(L, self._g, _N)
        # Residual variance: Σ |A x|² = xᵀHx − 2 gᵀx + Σ y², over 3 n − 8 degrees of freedom.
        H, g = self._H, self._g
        rss = self._r0
        for i in range(_N):
            rss -= 2.0 * g[i] * x[i]
            for j in range(_N):
                rss += x[i] * H[i * _N + j] * x[j]
        s2 = max(rss, 0.0) / (3 * self._intervals - _N)
        var = []
        for i in range(_N):
            e = [0.0] * _N
            e[i] = 1.0
            var.append(_cholesky_solve(L, e, _N)[i] * s2)
        w11, w22, w12, w13, w23, c1, c2, c3 = x
        w33 = 3.0 - w11 - w22
        # W positive definite: leading minors.
        m2 = w11 * w22 - w12 * w12
        det = w11 * (w22 * w33 - w23 * w23) - w12 * (w12 * w33 - w23 * w13) + w13 * (w12 * w23 - w22 * w13)
        if not (w11 > 0.0 and m2 > 0.0 and det > 0.0):
            return False
        # b = W⁻¹ c (adjugate of the symmetric W).
        i00 = (w22 * w33 - w23 * w23) / det
        i01 = (w13 * w23 - w12 * w33) / det
        i02 = (w12 * w23 - w13 * w22) / det
        i11 = (w11 * w33 - w13 * w13) / det
        i12 = (w12 * w13 - w11 * w23) / det
        i22 = m2 / det
        bx = i00 * c1 + i01 * c2 + i02 * c3
        by = i01 * c1 + i11 * c2 + i12 * c3
        bz = i02 * c1 + i12 * c2 + i22 * c3
        k = det ** (-1.0 / 3.0)
        soft = [k * w11, k * w12, k * w13, k * w12, k * w22, k * w23, k * w13, k * w23, k * w33]
        # Calibrated norms of the buffer: the field strength and the residual.
        field, residual = self._buffer_norms(bx, by, bz, soft)
        if self._covered(bx, by, bz, soft) < FULL_MIN_COVERAGE * REGIONS:
            return False
        # Standard errors: c ≈ W b with W ≈ I, so c's are the hard iron's (µT) at the
        # fitted field's scale (k), W's the soft iron's.
        sigma_c = k * math.sqrt(max(var[5], var[6], var[7], 0.0))
        sigma_w = k * math.sqrt(max(var[0], var[1], var[2], var[3], var[4], 0.0))
        if not (
            sigma_c <= CONVERGED_SIGMA * field
            and sigma_w <= CONVERGED_SIGMA
            and residual <= MAG_MAX_RESIDUAL_PCT
            and MAG_FIELD_RANGE_UT[0] <= field <= MAG_FIELD_RANGE_UT[1]
            and bx * bx + by * by + bz * bz <= MAG_MAX_HARD_IRON_UT**2
        ):
            return False
        first = self.stage < 2
        if first:
            # Significantly not the identity (x: w11, w22, w12, w13, w23 first)?
            seen = False
            for i in range(5):
                d = x[i] - (1.0 if i < 2 else 0.0)
                if d * d > SOFT_IDENTITY_SIGMAS * SOFT_IDENTITY_SIGMAS * var[i]:
                    seen = True
            if not seen:
                return False
        self._adopt(bx, by, bz, soft, field, residual, sigma_c, 2)
        if first:
            self._rebin()
        return True

    def _rebin(self) -> None:
        """Re-sort the buffer by the calibrated directions (of two samples that now share
        a region, the one from the higher-numbered old region stays)."""
        pts = [self._points[k] for k in range(REGIONS) if self._filled[k]]
        self._filled = [False] * REGIONS
        self._n_filled = 0
        for p in pts:
            k = self._region(*p)
            if k >= 0:
                if not self._filled[k]:
                    self._filled[k] = True
                    self._n_filled += 1
                self._points[k] = p

    @property
    def turned(self) -> bool:
        """Whether the sensor has turned: an interval of the fit has closed (a turn of
        :data:`SAMPLE_TURN` within :data:`MAX_INTERVAL`). Before, every hard iron fits the
        readings alike, and the filter uses the field as given."""
        return self._intervals > 0

    @property
    def coverage(self) -> float:
        """Share of the 100 equal-area regions the buffer holds a sample in, [0, 1]."""
        return self._n_filled / REGIONS

    def state(self) -> MagCalibrationState:
        """The current estimate, as :class:`MagCalibrationState` (``samples``: the regions
        in the buffer; ``region_counts``: 1 per filled region)."""
        return state_from(
            self.hard,
            self.soft,
            self.field_uT,
            self.residual_pct,
            self.sigma_hard_uT,
            self.converged,
            self.fits,
            [1.0 if f else 0.0 for f in self._filled],
            self.stage,
        )

    def seed_tuple(self) -> tuple[float, ...] | None:
        """The seed as the compiled core takes it (hard 3, soft 9, field, residual), or None."""
        if self._seed is None:
            return None
        s = self._seed
        return (
            *(float(v) for v in s.hard_iron),
            *(float(v) for v in np.asarray(s.soft_iron, dtype=np.float64).ravel()),
            float(s.field_uT),
            float(s.residual_pct),
        )


def state_from(
    hard, soft, field_uT, residual_pct, sigma_hard_uT, converged, fits, filled, stage
) -> MagCalibrationState:
    """A :class:`MagCalibrationState` from the estimator's numbers (also the compiled core's).

    Parameters
    ----------
    hard : sequence of 3 float
        Hard iron, µT.
    soft : sequence of 9 float
        Soft iron, row-major.
    field_uT, residual_pct, sigma_hard_uT : float
        Field strength µT, norm residual %, hard-iron standard error µT.
    converged : bool
    fits : int
    filled : sequence of 100 float
        1 for each region of the buffer holding a sample, else 0.
    stage : int
        0 nothing accepted, 1 hard iron only, 2 hard and soft iron.
    """
    counts = np.asarray(filled, dtype=np.float64).astype(np.int64)
    cal = MagCalibration(
        hard_iron=np.array(hard, dtype=np.float64),
        soft_iron=np.array(soft, dtype=np.float64).reshape(3, 3),
        field_uT=float(field_uT),
        coverage=float(np.count_nonzero(counts)) / REGIONS,
        residual_pct=float(residual_pct),
        samples=int(np.count_nonzero(counts)),
        region_counts=counts,
        method="online",
    )
    return MagCalibrationState(cal, bool(converged), int(fits), float(sigma_hard_uT), int(stage))


def _calibrated(mx, my, mz, bx, by, bz, soft) -> tuple[float, float, float]:
    """``soft @ (m − b)``: a field sample, µT, calibrated with hard iron ``b`` (µT) and the
    row-major soft iron ``soft`` (9 floats); the arithmetic the C twin's ``calibrated`` repeats."""
    x, y, z = mx - bx, my - by, mz - bz
    return (
        soft[0] * x + soft[1] * y + soft[2] * z,
        soft[3] * x + soft[4] * y + soft[5] * z,
        soft[6] * x + soft[7] * y + soft[8] * z,
    )


def _cholesky(a: list[float], n: int) -> list[float] | None:
    """Lower Cholesky factor (row-major n×n) of SPD ``a``; None when not positive definite."""
    L = [0.0] * (n * n)
    for i in range(n):
        for j in range(i + 1):
            s = a[i * n + j]
            for k in range(j):
                s -= L[i * n + k] * L[j * n + k]
            if i == j:
                if not s > 0.0:
                    return None
                L[i * n + i] = math.sqrt(s)
            else:
                L[i * n + j] = s / L[j * n + j]
    return L


def _cholesky_solve(L: list[float], b: list[float], n: int) -> list[float]:
    """Solve ``L Lᵀ x = b`` by forward and back substitution."""
    y = [0.0] * n
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i * n + k] * y[k]
        y[i] = s / L[i * n + i]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        s = y[i]
        for k in range(i + 1, n):
            s -= L[k * n + i] * x[k]
        x[i] = s / L[i * n + i]
    return x
