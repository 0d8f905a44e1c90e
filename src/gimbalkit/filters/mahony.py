"""Mahony's explicit complementary filter on SO(3), with gyro bias (integral) estimation.

R. Mahony, T. Hamel, J.-M. Pflimlin, "Nonlinear Complementary Filters on the Special
Orthogonal Group", IEEE Trans. Automatic Control 53(5), 2008,
doi:10.1109/TAC.2008.923738, the "explicit complementary filter with bias correction"
(Sec. V, eq. 32), in quaternion form:

* Innovation from ``n`` vector measurements ``vᵢ`` (sensor frame, normalised) against
  their predictions ``v̂ᵢ = R̂ᵀ v₀ᵢ`` from known earth directions ``v₀ᵢ``::

      ω_mes = Σ kᵢ · vᵢ × v̂ᵢ

* Orientation and bias::

      q̇ = ½ q ⊗ (0, ω_y − b̂ + k_P·ω_mes)
      ḃ = −k_I · ω_mes

Here ``v₀`` is up, ``(0, 0, 1)``, for the accelerometer; for the magnetometer it is the
measured field brought into the earth frame and turned to magnetic north with its dip
kept, ``(0, √(hx²+hy²), hz)`` normalised (ENU: north is +y), the usual way of using the
filter when the local field is not known beforehand. Both weights kᵢ are 1. The
orientation is integrated with the exact exponential map over ``dt``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gimbalkit.filters._classic import ScalarFilter, make_params
from gimbalkit.quat import integrate_s, rotate_s, to_matrix_s


@dataclass
class MahonyParams:
    """Parameters of :class:`MahonyFilter`.

    Attributes
    ----------
    k_p : float
        Proportional gain, 1/s (rad/s of correction per unit of the cross-product
        innovation). Default 0.74, the best single value over the BROAD dataset
        reported by its authors (Laidig et al., Data 6(7), 2021).
    k_i : float
        Integral gain of the gyro bias estimate, 1/s². Default 0.0012 (same source).
    bias_clip : float
        Largest magnitude of each bias component, rad/s, so a long disturbance cannot
        wind the integrator up without bound. Default 0.1 rad/s (≈ 5.7 °/s, beyond
        the zero-rate offset of typical MEMS gyros).
    """

    k_p: float = 0.74
    k_i: float = 0.0012
    bias_clip: float = 0.1

    def __post_init__(self):
        for name in ("k_p", "k_i", "bias_clip"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a non-negative finite number, got {v!r}")


class MahonyFilter(ScalarFilter):
    """Mahony's explicit complementary filter with integral (bias) term.

    Parameters
    ----------
    rate : float
        Nominal sample rate, Hz.
    **params
        Fields of :class:`MahonyParams` (``k_p``, ``k_i``, ``bias_clip``).

    Attributes
    ----------
    gyro_bias : numpy.ndarray, shape (3,)
        Current gyro bias estimate b̂, rad/s, sensor frame.

    Notes
    -----
    Timing (:mod:`gimbalkit.filters.base`, Time): at a duplicate time (``dt = 0``) the
    orientation turns by the proportional correction ``k_P·ω_mes`` alone over one
    nominal period ``1/rate`` (no gyro, no bias) and the integral term takes its step
    over that period too; a gap (``dt > max_dt``) is one nominal period.
    """

    name = "mahony"

    def __init__(self, rate: float, **params):
        self.params = make_params(MahonyParams, params)
        super().__init__(rate)

    def _reset_state(self) -> None:
        self._b = (0.0, 0.0, 0.0)

    @property
    def gyro_bias(self) -> np.ndarray:
        """Gyro bias estimate, rad/s, sensor frame, shape (3,)."""
        return np.array(self._b)

    def _step(self, q, gx, gy, gz, ax, ay, az, mx, my, mz, dt, predict):
        bx, by, bz = self._b
        if not predict:  # a duplicate time: the correction alone (no gyro, no bias)
            gx = gy = gz = 0.0
        ex = ey = ez = 0.0
        na = math.sqrt(ax * ax + ay * ay + az * az)
        if na > 0.0:
            ax, ay, az = ax / na, ay / na, az / na
            # v̂ = R̂ᵀ (0,0,1): third row of R(q)
            _, r1, (vx, vy, vz) = to_matrix_s(q)
            ex, ey, ez = ay * vz - az * vy, az * vx - ax * vz, ax * vy - ay * vx
            if mx is not None:
                nm = math.sqrt(mx * mx + my * my + mz * mz)
                if nm > 0.0:
                    mx, my, mz = mx / nm, my / nm, mz / nm
                    # h = R m (earth frame); reference (0, |h_xy|, h_z); v̂ = Rᵀ reference.
                    hx, hy, hz = rotate_s(q, (mx, my, mz))
                    ry = math.sqrt(hx * hx + hy * hy)
                    rz = hz
                    # Rᵀ (0, ry, rz) = ry·R[1] + rz·R[2]
                    ux = ry * r1[0] + rz * vx
                    uy = ry * r1[1] + rz * vy
                    uz = ry * r1[2] + rz * vz
                    ex += my * uz - mz * uy
                    ey += mz * ux - mx * uz
                    ez += mx * uy - my * ux
            p = self.params
            if p.k_i > 0.0:
                c = p.bias_clip
                bx = min(c, max(-c, bx - p.k_i * ex * dt))
                by = min(c, max(-c, by - p.k_i * ey * dt))
                bz = min(c, max(-c, bz - p.k_i * ez * dt))
                self._b = (bx, by, bz)
            gx += p.k_p * ex
            gy += p.k_p * ey
            gz += p.k_p * ez
        if predict:
            gx -= bx
            gy -= by
            gz -= bz
        # q ⊗ exp(½ ω dt), exact for a rate constant over the step.
        return integrate_s(q, gx, gy, gz, dt)


__all__ = ["MahonyFilter", "MahonyParams"]
