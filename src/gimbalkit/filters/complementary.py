"""A quaternion complementary filter with separate tilt and heading corrections.

Gyro integration is trusted at high frequency, the accelerometer and magnetometer at
low frequency, blended with first-order time constants (the classic complementary
structure; the world-frame delta-quaternion form follows R. G. Valenti, I. Dryanovski,
J. Xiao, "Keeping a Good Attitude: A Quaternion-Based Orientation Filter for IMUs and
MARGs", Sensors 15(8), 2015, doi:10.3390/s150819302). Per sample:

1. Prediction: ``q ← q ⊗ exp(½ ω dt)``.
2. Tilt: the measured specific force brought into the earth frame, ``g = q a q*``
   (normalised), should be up. The rotation that takes ``g`` to ``+z`` has the
   horizontal axis ``g × z`` and angle ``acos(g_z)``; a fraction
   ``k_a = 1 − exp(−dt/τ_acc)`` of it is applied in the earth frame, ``q ← Δ_a ⊗ q``.
   Because the axis is horizontal this step changes inclination only. ``k_a`` is
   scaled down when ``|a|`` departs from g (Valenti's adaptive gain), where the
   accelerometer is dominated by linear acceleration.
3. Heading (9D): the field brought into the earth frame, ``h = q m q*``, should point
   to magnetic north (+y in ENU) in its horizontal part. Its angle from north towards
   east is ``φ = atan2(h_x, h_y)``; a rotation of ``k_m·φ`` about the vertical, with
   ``k_m = 1 − exp(−dt/τ_mag)``, is applied, ``q ← Δ_m ⊗ q``. It turns about the
   vertical only, so the magnetometer cannot tilt the estimate.

For small errors each step is a first-order low-pass of the error with time constant
τ, i.e. the complementary split between gyro and reference sensors sits at
``1/(2πτ)`` Hz. There is no gyro bias estimation: a constant bias ``b`` leaves a steady
error of about ``b·τ``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gimbalkit.filters._classic import ScalarFilter, make_params
from gimbalkit.quat import mul_s, normalize_s, rotate_s


@dataclass
class ComplementaryParams:
    """Parameters of :class:`ComplementaryFilter`.

    Attributes
    ----------
    tau_acc : float
        Time constant of the tilt correction from the accelerometer, s. Longer rides
        through linear acceleration better, shorter removes gyro drift faster.
        Default 3.0 s (about 3 ° of steady tilt error per °/s of gyro bias, i.e.
        well under 1 ° for a typical turned-on bias of 0.1–0.3 °/s).
    tau_mag : float
        Time constant of the heading correction from the magnetometer, s. Default
        10.0 s, slower than tilt because the field is noisier and more often disturbed.
    gravity : float
        Magnitude of gravity, m/s², against which the accelerometer norm is judged.
        Default 9.81.
    acc_gate_low, acc_gate_high : float
        Adaptive tilt gain (Valenti et al. 2015, Sec. 5.1): with the relative
        magnitude error ``e = ||a| − g| / g``, the tilt gain is used in full for
        ``e ≤ acc_gate_low``, falls linearly to zero at ``e = acc_gate_high`` and is
        zero beyond, so strong linear acceleration does not tilt the estimate.
        Defaults 0.1 and 0.2 (the paper's values).
    """

    tau_acc: float = 3.0
    tau_mag: float = 10.0
    gravity: float = 9.81
    acc_gate_low: float = 0.1
    acc_gate_high: float = 0.2

    def __post_init__(self):
        for name in ("tau_acc", "tau_mag", "gravity"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ValueError(f"{name} must be positive and finite, got {v!r}")
        if not (0 <= self.acc_gate_low < self.acc_gate_high):
            raise ValueError(
                f"need 0 <= acc_gate_low < acc_gate_high, got {self.acc_gate_low!r}, {self.acc_gate_high!r}"
            )


class ComplementaryFilter(ScalarFilter):
    """Complementary filter: gyro prediction, then fractional tilt and heading corrections.

    Parameters
    ----------
    rate : float
        Nominal sample rate, Hz.
    **params
        Fields of :class:`ComplementaryParams` (``tau_acc``, ``tau_mag``).

    Notes
    -----
    Timing (:mod:`gimbalkit.filters.base`, Time): at a duplicate time (``dt = 0``) the
    tilt and heading corrections are applied with the gains of one nominal period
    ``1/rate``, without the prediction; a gap (``dt > max_dt``) is one nominal period.
    """

    name = "complementary"

    def __init__(self, rate: float, **params):
        self.params = make_params(ComplementaryParams, params)
        super().__init__(rate)
        self._gain_dt = None
        self._gains(self.dt)

    def _gains(self, dt):
        if self._gain_dt != dt:
            self._gain_dt = dt
            self._ka = 1.0 - math.exp(-dt / self.params.tau_acc)
            self._km = 1.0 - math.exp(-dt / self.params.tau_mag)
        return self._ka, self._km

    def _step(self, q, gx, gy, gz, ax, ay, az, mx, my, mz, dt, predict):
        ka, km = self._gains(dt)
        if predict:  # skipped at a duplicate time (dt = 0): the corrections alone
            # 1. prediction q ⊗ exp(½ ω dt), renormalised once at the end of the step
            rx, ry, rz = gx * dt, gy * dt, gz * dt
            theta = math.sqrt(rx * rx + ry * ry + rz * rz)
            k = math.sin(0.5 * theta) / theta if theta > 0.0 else 0.5
            q = mul_s(q, (math.cos(0.5 * theta), rx * k, ry * k, rz * k))
        na = math.sqrt(ax * ax + ay * ay + az * az)
        p = self.params
        err = abs(na - p.gravity) / p.gravity
        if err <= p.acc_gate_low:
            ka_eff = ka
        elif err < p.acc_gate_high:
            ka_eff = ka * (p.acc_gate_high - err) / (p.acc_gate_high - p.acc_gate_low)
        else:
            ka_eff = 0.0
        if na > 0.0:
            # 2. tilt: g = q a q* (earth frame), rotate a fraction of the way to +z
            g0, g1, g2 = rotate_s(q, (ax, ay, az))
            g0, g1, g2 = g0 / na, g1 / na, g2 / na
            sn = math.sqrt(g0 * g0 + g1 * g1)  # |g × z| = sin(angle)
            if sn > 0.0 and ka_eff > 0.0:
                half = 0.5 * ka_eff * math.atan2(sn, g2)
                s = math.sin(half) / sn
                # axis g × z = (g1, −g0, 0)
                q = mul_s((math.cos(half), g1 * s, -g0 * s, 0.0), q)
            if mx is not None:
                # 3. heading: h = q m q*, turn about the vertical by k_m·atan2(h_x, h_y)
                hx, hy, _ = rotate_s(q, (mx, my, mz))
                if hx != 0.0 or hy != 0.0:
                    half = 0.5 * km * math.atan2(hx, hy)
                    q = mul_s((math.cos(half), 0.0, 0.0, math.sin(half)), q)
        return normalize_s(q)


__all__ = ["ComplementaryFilter", "ComplementaryParams"]
