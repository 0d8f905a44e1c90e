"""Madgwick's gradient-descent orientation filter (IMU and MARG).

S. O. H. Madgwick, "An efficient orientation filter for inertial and inertial/magnetic
sensor arrays", internal report, University of Bristol, 2010 (and Madgwick, Harrison,
Vaidyanathan, "Estimation of IMU and MARG orientation using a gradient descent
algorithm", IEEE ICORR 2011, doi:10.1109/ICORR.2011.5975346).

Per sample, with the orientation ``q`` (sensor-to-earth, as in the report: it maps the
earth reference ``d`` into the sensor frame as ``q* ⊗ d ⊗ q``):

1. Rate of change from the gyroscope, ``q̇_ω = ½ q ⊗ (0, ω)`` (report eq. 11–12).
2. One gradient-descent step on ``f(q) = q* ⊗ d ⊗ q − s`` for the normalised
   accelerometer (``d`` = up) and, in MARG mode, the normalised magnetometer:
   ``∇f = Jᵀ f`` (eq. 20, 25–26, 34), normalised.
3. Fusion: ``q̇ = q̇_ω − β ∇f/‖∇f‖`` (eq. 42–43), integrated over ``dt`` and
   renormalised.

Magnetic reference (report eq. 45–46), adapted to ENU: the measured field is brought into
the earth frame, ``h = q ⊗ m ⊗ q*``, and the reference is taken as the field of the same
dip pointing to magnetic north. The report's earth frame has x along north, so it writes
``b = [0, √(hx²+hy²), 0, hz]``; in ENU north is +y, so here ``b = [0, 0, √(hx²+hy²), hz]``
and the magnetic rows of ``f`` and ``J`` are derived for that ``b`` (see
:func:`gradient`). The output is then sensor-to-ENU directly, with no rotation applied
afterwards. Because ``b`` is rebuilt from ``h`` every sample, the reference dip follows
the local field (the report's magnetic distortion compensation). The report's optional
gyroscope drift compensation (ζ) is not included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gimbalkit.filters._classic import ScalarFilter, make_params
from gimbalkit.quat import mul_s, normalize_s, rotate_s, to_matrix_s


@dataclass
class MadgwickParams:
    """Parameters of :class:`MadgwickFilter`.

    Attributes
    ----------
    beta : float
        Gain β of the gradient-descent correction, rad/s: the largest rate at which the
        accelerometer/magnetometer step turns the estimate (report eq. 44: β = √(3/4)·ω̃β
        for a gyroscope error ω̃β). Default 0.1, the value used for the BROAD peer figures.
    """

    beta: float = 0.1

    def __post_init__(self):
        if not (math.isfinite(self.beta) and self.beta >= 0):
            raise ValueError(f"beta must be a non-negative gain in rad/s, got {self.beta!r}")


def gradient(q, ax, ay, az, mx=None, my=None, mz=None):
    """``Jᵀ f`` of Madgwick's objective for unit ``a`` (and ``m``), ENU reference field.

    Parameters
    ----------
    q : tuple of 4 floats
        Current sensor-to-ENU orientation ``(w, x, y, z)``, unit norm.
    ax, ay, az : float
        Normalised specific force, sensor frame (the reference is up, ``(0, 0, 1)``).
    mx, my, mz : float, optional
        Normalised magnetic field, sensor frame; omitted for IMU mode.

    Returns
    -------
    tuple of 4 floats
        The (unnormalised) gradient of ``½‖f(q)‖²`` with respect to ``(w, x, y, z)``.
    """
    w, x, y, z = q
    _, r1, r2 = to_matrix_s(q)
    # Gravity rows: q* (0,0,0,1) q − a, i.e. the third row of R(q) minus a (eq. 25).
    f0 = r2[0] - ax
    f1 = r2[1] - ay
    f2 = r2[2] - az
    gw = -2.0 * y * f0 + 2.0 * x * f1
    gx = 2.0 * z * f0 + 2.0 * w * f1 - 4.0 * x * f2
    gy = -2.0 * w * f0 + 2.0 * z * f1 - 4.0 * y * f2
    gz = 2.0 * x * f0 + 2.0 * y * f1
    if mx is None:
        return gw, gx, gy, gz
    # Field in the earth frame, h = q m q*, and the ENU reference b = (0, |h_xy|, h_z).
    hx, hy, hz = rotate_s(q, (mx, my, mz))
    by = math.sqrt(hx * hx + hy * hy)
    bz = hz
    # Magnetic rows: q* (0, 0, by, bz) q − m = by·R[1] + bz·R[2] − m.
    f3 = by * r1[0] + bz * r2[0] - mx
    f4 = by * r1[1] + bz * r2[1] - my
    f5 = by * r1[2] + bz * r2[2] - mz
    gw += (2.0 * by * z - 2.0 * bz * y) * f3 + 2.0 * bz * x * f4 - 2.0 * by * x * f5
    gx += (
        (2.0 * by * y + 2.0 * bz * z) * f3
        + (-4.0 * by * x + 2.0 * bz * w) * f4
        + (-2.0 * by * w - 4.0 * bz * x) * f5
    )
    gy += (2.0 * by * x - 2.0 * bz * w) * f3 + 2.0 * bz * z * f4 + (2.0 * by * z - 4.0 * bz * y) * f5
    gz += (2.0 * by * w + 2.0 * bz * x) * f3 + (-4.0 * by * z + 2.0 * bz * y) * f4 + 2.0 * by * y * f5
    return gw, gx, gy, gz


class MadgwickFilter(ScalarFilter):
    """Madgwick's filter: gyro integration plus one gradient step towards acc (and mag).

    Parameters
    ----------
    rate : float
        Nominal sample rate, Hz.
    **params
        Fields of :class:`MadgwickParams` (``beta``).

    Notes
    -----
    Initialised at the first sample from gravity (and the field in 9D), so no
    convergence transient from the identity. Timing (:mod:`gimbalkit.filters.base`,
    Time): at a duplicate time (``dt = 0``) only the gradient step is taken, over one
    nominal period ``1/rate``; a gap (``dt > max_dt``) is integrated as one nominal
    period. A sample whose accelerometer reads zero
    is integrated from the gyroscope alone; in MARG mode a zero magnetometer falls
    back to the IMU step for that sample.
    """

    name = "madgwick"

    def __init__(self, rate: float, **params):
        self.params = make_params(MadgwickParams, params)
        super().__init__(rate)

    def _step(self, q, gx, gy, gz, ax, ay, az, mx, my, mz, dt, predict):
        if predict:
            # q̇_ω = ½ q ⊗ (0, ω)  (report eq. 12)
            pw, px, py, pz = mul_s(q, (0.0, gx, gy, gz))
            dw, dx, dy, dz = 0.5 * pw, 0.5 * px, 0.5 * py, 0.5 * pz
        else:  # a duplicate time: the gradient step alone, over one nominal period
            dw = dx = dy = dz = 0.0
        na = math.sqrt(ax * ax + ay * ay + az * az)
        if na > 0.0:
            ax, ay, az = ax / na, ay / na, az / na
            if mx is not None:
                nm = math.sqrt(mx * mx + my * my + mz * mz)
                if nm > 0.0:
                    s = gradient(q, ax, ay, az, mx / nm, my / nm, mz / nm)
                else:
                    s = gradient(q, ax, ay, az)
            else:
                s = gradient(q, ax, ay, az)
            ns = math.sqrt(s[0] * s[0] + s[1] * s[1] + s[2] * s[2] + s[3] * s[3])
            if ns > 0.0:
                k = self.params.beta / ns
                dw -= k * s[0]
                dx -= k * s[1]
                dy -= k * s[2]
                dz -= k * s[3]
        w, x, y, z = q
        return normalize_s((w + dw * dt, x + dx * dt, y + dy * dt, z + dz * dt))


__all__ = ["MadgwickFilter", "MadgwickParams", "gradient"]
