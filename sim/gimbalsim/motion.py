"""Ground-truth motion of a rigid IMU: orientation, angular rate, specific force, field.

A :class:`Trajectory` holds, at every sample time, what an ideal IMU mounted on the
moving body would read, together with the true sensor-to-ENU orientation. Two
generators build one at any sample rate:

* :func:`random_motion` — smooth random rotation (and, optionally, translation) with
  rests at the start and in between, reproducible from a seed;
* :func:`scripted_motion` — a list of :class:`Rest` and :class:`Turn` segments;
* :func:`calibration_dance` — the tumble a calibration asks for: still poses spread over
  the sphere of gravity directions, joined by turns about changing axes, so the field
  sweeps the whole sphere in the sensor frame.

:func:`apply_magnetic_disturbances` adds magnetic disturbances on demand (a magnet near
the path, fixed in the world; or one attached to the sensor, fixed in the sensor frame).
Feed the result to :class:`gimbalsim.imu_model.ImuModel` for realistic sensor errors.

Conventions are gimbalkit's: quaternions Hamilton ``[w, x, y, z]``, orientation
sensor-to-ENU, body rates in the sensor frame, SI units (rad, rad/s, m/s², µT, s).

Examples
--------
>>> from gimbalsim.motion import Rest, Turn, scripted_motion
>>> traj = scripted_motion([Rest(1.0), Turn(axis=(0, 0, 1), angle=1.57, duration=2.0)], rate=100.0)
>>> traj.quat.shape, traj.gyr.shape
((300, 4), (300, 3))

Notes
-----
The orientation is integrated from the analytic body rate ω(t) with substeps at no
less than :data:`INTERNAL_RATE` Hz (exponential map of the midpoint rate), so
``quat`` is consistent with ``gyr`` to far below any filter's error at every sample
rate: ``gyr[k]`` is the exact rate at ``t[k]``, ``quat[k]`` the orientation at ``t[k]``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from gimbalkit.quat import (
    conjugate,
    from_axis_angle_s,
    from_rotvec,
    mul_s,
    multiply,
    normalize,
    normalize_s,
    rotate,
)

#: Gravity magnitude used by the generators, m/s².
GRAVITY = 9.81
#: Smallest internal integration rate, Hz.
INTERNAL_RATE = 4000.0


@dataclass(frozen=True)
class EarthField:
    """A uniform geomagnetic field, described the way field models report it.

    Attributes
    ----------
    strength : float
        Total intensity, µT. Default 50 (mid-latitudes).
    dip : float
        Inclination below the horizontal, rad (positive: field points down, northern
        hemisphere). Default 64° (central Europe).
    declination : float
        Angle of magnetic north east of the world's +y axis, rad. Default 0, so that
        "north" in the ENU output is magnetic north.
    """

    strength: float = 50.0
    dip: float = math.radians(64.0)
    declination: float = 0.0

    def vector(self) -> np.ndarray:
        """The field in ENU, µT, shape (3,)."""
        h = self.strength * math.cos(self.dip)
        return np.array(
            [
                h * math.sin(self.declination),
                h * math.cos(self.declination),
                -self.strength * math.sin(self.dip),
            ]
        )


@dataclass
class Trajectory:
    """True motion sampled at ``rate``: what an ideal IMU reads, and its true orientation.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times, s, from 0.
    quat : numpy.ndarray, shape (N, 4)
        True sensor-to-ENU orientation ``[w, x, y, z]``.
    gyr : numpy.ndarray, shape (N, 3)
        True angular rate, rad/s, sensor frame.
    acc : numpy.ndarray, shape (N, 3)
        True specific force (linear acceleration minus gravity, seen by the sensor),
        m/s², sensor frame: ``R(q)ᵀ (a_world + [0, 0, g])``.
    mag : numpy.ndarray, shape (N, 3)
        True magnetic field, µT, sensor frame (earth field plus disturbances).
    pos : numpy.ndarray, shape (N, 3)
        Position, m, ENU.
    at_rest : numpy.ndarray of bool, shape (N,)
        True where the body neither rotates nor accelerates.
    mag_disturbed : numpy.ndarray of bool, shape (N,)
        True where a magnetic disturbance is active.
    rate : float
        Sample rate, Hz.
    earth_field : EarthField
        The undisturbed field.
    gravity : float
        m/s².
    """

    t: np.ndarray
    quat: np.ndarray
    gyr: np.ndarray
    acc: np.ndarray
    mag: np.ndarray
    pos: np.ndarray
    at_rest: np.ndarray
    mag_disturbed: np.ndarray
    rate: float
    earth_field: EarthField = field(default_factory=EarthField)
    gravity: float = GRAVITY

    def __len__(self) -> int:
        return int(self.t.shape[0])


# --------------------------------------------------------------------------- helpers
def integrate_rate(omega_fn, t, q0, internal_rate: float = INTERNAL_RATE) -> np.ndarray:
    """Integrate a body rate function into orientations at the times ``t``.

    Parameters
    ----------
    omega_fn : callable
        ``omega_fn(times) -> (M, 3)`` body rate in rad/s, sensor frame, at any times.
    t : numpy.ndarray, shape (N,)
        Increasing output times, s; ``t[0]`` is where ``q0`` holds.
    q0 : array_like, shape (4,)
        Sensor-to-ENU orientation at ``t[0]``.
    internal_rate : float
        Minimum substep rate, Hz.

    Returns
    -------
    numpy.ndarray, shape (N, 4)
        ``q(t)`` from ``q̇ = ½ q ⊗ (0, ω)``, exponential map of the midpoint rate per
        substep (error O(h²) per unit time, h ≤ 1/internal_rate).
    """
    t = np.asarray(t, dtype=np.float64)
    q = normalize(q0)
    out = np.empty((t.size, 4))
    out[0] = q
    if t.size == 1:
        return out
    dt = np.diff(t)
    sub = max(1, int(math.ceil(internal_rate * float(dt.max()))))
    # Substep midpoints for every interval at once; ω evaluated in one vectorised call.
    frac = (np.arange(sub) + 0.5) / sub
    mids = t[:-1, None] + dt[:, None] * frac[None, :]
    w = omega_fn(mids.ravel()).reshape(t.size - 1, sub, 3)
    dq = from_rotvec(w * (dt[:, None, None] / sub))
    # Compose the substeps of every interval at once (pairwise, order kept), then chain
    # the intervals on plain floats.
    while dq.shape[1] > 1:
        if dq.shape[1] % 2:
            pad = np.zeros((dq.shape[0], 1, 4))
            pad[..., 0] = 1.0
            dq = np.concatenate((dq, pad), axis=1)
        dq = multiply(dq[:, 0::2], dq[:, 1::2])
    qi = tuple(q.tolist())
    for i, step in enumerate(dq[:, 0].tolist()):
        qi = normalize_s(mul_s(qi, step))
        out[i + 1] = qi
    return out


def _smoothstep(x):
    """C² ramp from 0 (x ≤ 0) to 1 (x ≥ 1): 6x⁵ − 15x⁴ + 10x³ (zero slope and curvature
    at both ends, so rates and accelerations built on it have no jumps)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (x * (6.0 * x - 15.0) + 10.0)


def _finish(t, quat, gyr, pos, acc_world, field_model, gravity, rate):
    f_world = acc_world + np.array([0.0, 0.0, gravity])
    to_sensor = conjugate(quat)
    acc = rotate(to_sensor, f_world)
    mag = rotate(to_sensor, field_model.vector())
    at_rest = (np.linalg.norm(gyr, axis=1) < 1e-12) & (np.linalg.norm(acc_world, axis=1) < 1e-12)
    return Trajectory(
        t=t,
        quat=quat,
        gyr=gyr,
        acc=acc,
        mag=mag,
        pos=pos,
        at_rest=at_rest,
        mag_disturbed=np.zeros(t.size, dtype=bool),
        rate=float(rate),
        earth_field=field_model,
        gravity=gravity,
    )


def _check_rate(rate, duration):
    if not (rate > 0 and math.isfinite(rate)):
        raise ValueError(f"rate must be a positive sample rate in Hz, got {rate!r}")
    if not (duration > 0 and math.isfinite(duration)):
        raise ValueError(f"duration must be positive, s, got {duration!r}")


# --------------------------------------------------------------------------- random
def random_motion(
    duration: float,
    rate: float,
    seed: int = 0,
    *,
    rms_rate: float = 1.0,
    max_frequency: float = 1.0,
    first_rest: float = 2.0,
    rest_every: float = 10.0,
    rest_duration: float = 2.0,
    ramp: float = 0.5,
    translation: float = 0.0,
    start=None,
    field_model: EarthField | None = None,
    gravity: float = GRAVITY,
) -> Trajectory:
    """Smooth random rotation (and translation) with rests, reproducible from ``seed``.

    Parameters
    ----------
    duration : float
        Length, s.
    rate : float
        Sample rate, Hz.
    seed : int
        Seed of the random phases, frequencies, amplitudes and start heading.
    rms_rate : float
        Target RMS of each body-rate component while moving, rad/s. Default 1.0.
    max_frequency : float
        Highest frequency in the rate signal, Hz (the lowest is a tenth of it).
        Default 1.0.
    first_rest : float
        Rest at the start, s (lets filters initialise and estimate bias). Default 2.
    rest_every, rest_duration : float
        After ``first_rest``, motion phases of ``rest_every`` s alternate with rests of
        ``rest_duration`` s; ``rest_duration = 0`` means no further rests.
    ramp : float
        Smooth (C², quintic) transition between rest and motion, s. Default 0.5.
    translation : float
        Amplitude of a smooth random translation, m (0: rotation only). The linear
        acceleration is analytic and shares the rest envelope.
    start : array_like of shape (4,), optional
        Orientation at t = 0; default a random heading, level.
    field_model : EarthField, optional
        Default :class:`EarthField` ().
    gravity : float
        m/s².

    Returns
    -------
    Trajectory
    """
    _check_rate(rate, duration)
    rng = np.random.default_rng(seed)
    n = int(round(duration * rate))
    t = np.arange(n) / rate
    ncomp = 6
    f_lo = 0.1 * max_frequency
    freqs = rng.uniform(f_lo, max_frequency, size=(3, ncomp))
    phases = rng.uniform(0.0, 2.0 * np.pi, size=(3, ncomp))
    amps = rng.uniform(0.5, 1.0, size=(3, ncomp))
    # Σ a sin has mean square Σ a²/2; scale each axis to the requested RMS.
    amps *= rms_rate / np.sqrt(0.5 * np.sum(amps**2, axis=1, keepdims=True))
    period = rest_every + rest_duration

    def envelope(tt):
        tt = np.asarray(tt, dtype=np.float64)
        e = np.zeros_like(tt)
        moving = tt > first_rest
        if rest_duration <= 0:
            e[moving] = _smoothstep((tt[moving] - first_rest) / ramp)
            return e
        local = (tt - first_rest) % period
        up = _smoothstep(local / ramp)
        down = _smoothstep((rest_every - local) / ramp)
        e[moving] = np.minimum(up, down)[moving]
        e[moving & (local >= rest_every)] = 0.0
        return e

    def omega(tt):
        tt = np.asarray(tt, dtype=np.float64)
        s = np.sin(2.0 * np.pi * freqs[None, :, :] * tt[:, None, None] + phases[None, :, :])
        return np.sum(amps[None, :, :] * s, axis=2) * envelope(tt)[:, None]

    if start is None:
        yaw = rng.uniform(-np.pi, np.pi)
        start = np.array(from_axis_angle_s((0.0, 0.0, 1.0), yaw))
    quat = integrate_rate(omega, t, start)
    gyr = omega(t)
    pos = np.zeros((n, 3))
    acc_world = np.zeros((n, 3))
    if translation > 0:
        tf = rng.uniform(f_lo, max_frequency, size=(3, 3))
        tp = rng.uniform(0.0, 2.0 * np.pi, size=(3, 3))
        # p = env · Σ A sin(2πft+φ); p'' by the product rule, with the envelope's
        # derivatives by central differences (it is a C² quintic, so they are smooth).
        A = translation / 3.0
        s = np.sin(2 * np.pi * tf[None] * t[:, None, None] + tp[None])
        c = np.cos(2 * np.pi * tf[None] * t[:, None, None] + tp[None])
        w2 = (2 * np.pi * tf[None]) ** 2
        base = A * s.sum(2)
        base_d = A * (2 * np.pi * tf[None] * c).sum(2)
        base_dd = -A * (w2 * s).sum(2)
        h = 1e-4
        e = envelope(t)[:, None]
        e_d = ((envelope(t + h) - envelope(t - h)) / (2 * h))[:, None]
        e_dd = ((envelope(t + h) - 2 * envelope(t) + envelope(t - h)) / (h * h))[:, None]
        pos = e * base
        acc_world = e_dd * base + 2 * e_d * base_d + e * base_dd
    return _finish(t, quat, gyr, pos, acc_world, field_model or EarthField(), gravity, rate)


# --------------------------------------------------------------------------- scripted
@dataclass(frozen=True)
class Rest:
    """Hold still for ``duration`` seconds."""

    duration: float


@dataclass(frozen=True)
class Turn:
    """Rotate by ``angle`` rad about ``axis`` over ``duration`` s, smoothly.

    The rate follows ``ω(τ) = (angle/duration)·(1 − cos(2πτ/duration))``: zero rate and
    zero angular acceleration at both ends, peak ``2·angle/duration``.

    Attributes
    ----------
    axis : tuple of 3 floats
        Rotation axis (any length); fixed in both frames during the turn.
    angle : float
        rad (sign follows the right-hand rule about ``axis``).
    duration : float
        s.
    frame : str
        ``"sensor"`` (axis in the sensor frame, default) or ``"world"`` (ENU).
    """

    axis: tuple
    angle: float
    duration: float
    frame: str = "sensor"


def scripted_motion(
    segments: Sequence,
    rate: float,
    start=(1.0, 0.0, 0.0, 0.0),
    field_model: EarthField | None = None,
    gravity: float = GRAVITY,
) -> Trajectory:
    """A trajectory from :class:`Rest` and :class:`Turn` segments played one after another.

    Parameters
    ----------
    segments : sequence of Rest or Turn
    rate : float
        Sample rate, Hz.
    start : array_like, shape (4,)
        Orientation at t = 0, sensor-to-ENU. Default identity (level, x east).
    field_model : EarthField, optional
    gravity : float

    Returns
    -------
    Trajectory
        No translation: the specific force is gravity only.
    """
    if not segments:
        raise ValueError("segments must not be empty")
    total = 0.0
    for s in segments:
        if not isinstance(s, (Rest, Turn)):
            raise ValueError(f"segment {s!r} is neither Rest nor Turn")
        if not (s.duration > 0):
            raise ValueError(f"segment {s!r}: duration must be positive")
        if isinstance(s, Turn) and s.frame not in ("sensor", "world"):
            raise ValueError(f"segment {s!r}: frame must be 'sensor' or 'world'")
        total += s.duration
    _check_rate(rate, total)
    n = int(round(total * rate))
    t = np.arange(n) / rate
    # Orientation at each segment start (turns compose exactly), used for world axes.
    q = normalize(start)
    t0 = 0.0
    pieces = []  # (t0, t1, body axis unit, angle, duration)
    for s in segments:
        if isinstance(s, Turn):
            ax = np.asarray(s.axis, dtype=np.float64)
            na = np.linalg.norm(ax)
            if not na > 0:
                raise ValueError(f"segment {s!r}: axis must be non-zero")
            ax = ax / na
            if s.frame == "world":
                ax = rotate(conjugate(q), ax)  # a fixed world axis is fixed in the body as well
            pieces.append((t0, t0 + s.duration, ax, float(s.angle), float(s.duration)))
            q = multiply(q, from_rotvec(ax * s.angle))
        t0 += s.duration

    def omega(tt):
        tt = np.asarray(tt, dtype=np.float64)
        w = np.zeros(tt.shape + (3,))
        for a, b, ax, ang, dur in pieces:
            m = (tt >= a) & (tt < b)
            tau = tt[m] - a
            w[m] = (ang / dur) * (1.0 - np.cos(2.0 * np.pi * tau / dur))[:, None] * ax
        return w

    quat = integrate_rate(omega, t, start)
    gyr = omega(t)
    zeros = np.zeros((n, 3))
    return _finish(t, quat, gyr, zeros, zeros.copy(), field_model or EarthField(), gravity, rate)


# --------------------------------------------------------------------------- disturbances
@dataclass(frozen=True)
class MagneticDisturbance:
    """An extra magnetic field between ``start`` and ``stop``.

    Attributes
    ----------
    start, stop : float
        s.
    field : tuple of 3 floats
        The added field, µT, in ``frame``.
    frame : str
        ``"world"`` — a magnet or steel near the path, fixed in ENU (changes the
        apparent north and dip); ``"sensor"`` — a magnet attached to the sensor (hard
        iron), fixed in the sensor frame.
    ramp : float
        Smooth fade in and out, s. Default 0.5.
    """

    start: float
    stop: float
    field: tuple
    frame: str = "world"
    ramp: float = 0.5


def apply_magnetic_disturbances(traj: Trajectory, disturbances: Sequence[MagneticDisturbance]) -> Trajectory:
    """A copy of ``traj`` whose ``mag`` includes the given disturbances.

    Parameters
    ----------
    traj : Trajectory
    disturbances : sequence of MagneticDisturbance

    Returns
    -------
    Trajectory
        ``mag`` and ``mag_disturbed`` updated; everything else shared with ``traj``.
    """
    mag = traj.mag.copy()
    flag = traj.mag_disturbed.copy()
    for d in disturbances:
        if d.frame not in ("world", "sensor"):
            raise ValueError(f"{d!r}: frame must be 'world' or 'sensor'")
        if not d.stop > d.start:
            raise ValueError(f"{d!r}: stop must be after start")
        r = max(d.ramp, 1e-9)
        w = np.minimum(_smoothstep((traj.t - d.start) / r), _smoothstep((d.stop - traj.t) / r))
        f = np.asarray(d.field, dtype=np.float64)
        if d.frame == "world":
            extra = rotate(conjugate(traj.quat), f)
        else:
            extra = np.broadcast_to(f, mag.shape)
        mag += w[:, None] * extra
        flag |= w > 0
    return replace(traj, mag=mag, mag_disturbed=flag)


#: The dance's turns (sensor-frame axis, degrees), 150–290° each about changing axes: the
#: fifteen still poses they join point gravity along every sensor axis (both signs) and
#: between them, and the field sweeps 96 of the 100 equal-area regions of the sphere of
#: directions (``gimbalkit.calibration.coverage``; chosen from random draws for the most
#: regions with at least 14 distinct poses).
DANCE_TURNS: tuple[tuple[tuple[float, float, float], float], ...] = (
    ((0.35, 0.0, -0.53), 198),
    ((0.02, 0.93, 1.04), 265),
    ((2.23, 1.94, -0.23), -286),
    ((0.96, -0.25, 0.22), 226),
    ((1.19, -0.53, -0.46), 206),
    ((-0.01, 0.07, -0.39), 229),
    ((0.05, 0.01, -1.97), -151),
    ((-0.7, 0.36, -0.87), -255),
    ((0.15, 0.26, 0.12), -155),
    ((0.92, -0.55, 1.57), -288),
    ((0.52, -0.21, -0.17), -233),
    ((0.2, 1.61, -0.51), 169),
    ((0.58, 2.11, 1.61), -290),
    ((1.67, 0.85, -0.78), 282),
)


def calibration_dance(
    rate: float,
    rest: float = 2.3,
    turn: float = 1.1,
    field_model: EarthField | None = None,
    gravity: float = GRAVITY,
) -> Trajectory:
    """A calibration tumble: a still pose, then :data:`DANCE_TURNS` each followed by a rest.

    Fifteen still poses (for the multi-position accelerometer fit, which needs nine) and
    turns about changing axes between them (for the magnetometer fit, which needs the
    field to visit the whole sphere of directions in the sensor frame). The turns are
    fast (peak rate below 600 °/s, inside a MEMS gyro's ±2000 °/s) so that the whole
    dance takes 49.9 s.

    Parameters
    ----------
    rate : float
        Sample rate, Hz.
    rest : float
        Seconds still in each pose (the still detector keeps runs of 1 s or more after
        trimming its 0.5 s window at both ends: rests of 2.3 s or more).
    turn : float
        Seconds per turn.
    field_model : EarthField, optional
    gravity : float

    Returns
    -------
    Trajectory
        ``len(DANCE_TURNS) · (rest + turn) + rest`` seconds long.
    """
    segments: list = [Rest(rest)]
    for axis, deg in DANCE_TURNS:
        segments += [Turn(axis, math.radians(deg), turn), Rest(rest)]
    return scripted_motion(segments, rate, field_model=field_model, gravity=gravity)


__all__ = [
    "DANCE_TURNS",
    "GRAVITY",
    "INTERNAL_RATE",
    "EarthField",
    "MagneticDisturbance",
    "Rest",
    "Trajectory",
    "Turn",
    "apply_magnetic_disturbances",
    "calibration_dance",
    "integrate_rate",
    "random_motion",
    "scripted_motion",
]
