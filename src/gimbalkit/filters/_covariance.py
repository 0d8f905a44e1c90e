"""Covariance of the flagship's orientation error: an error model of its three corrections.

:class:`~gimbalkit.filters.robust.RobustFilter` is not a Kalman filter on the
orientation: its tilt is a low-pass of gravity in an almost-inertial frame and its
heading a low-pass of the magnetometer's heading. Both are first-order in their
envelope (time constants ``tau_acc`` and ``tau_mag``), so the error of each behaves like
the error of a scalar filter with the gain the filter actually used on that sample.
:class:`OrientationCovariance` propagates that model beside the filter, from the
filter's own state, without feeding anything back.

The error
---------
``δθ`` is a rotation vector in the earth frame (ENU) of the estimate, rad::

    q_true = exp(δθ / 2) ⊗ q_est,      exp(v / 2) = [cos(|v|/2), sin(|v|/2) v / |v|]

``δθ_x, δθ_y`` tilt the vertical (the inclination error is ``|(δθ_x, δθ_y)|`` to first
order), ``δθ_z`` turns about it (the heading error). ``P = E[δθ δθᵀ]``, rad², (3, 3).

The model, per sample
---------------------
With ``R`` the estimate's sensor-to-earth rotation (without the output lead), ``ω`` the
bias-corrected rate, ``P_b`` the filter's own gyro bias covariance and ``dt`` the real
time since the previous sample:

1. Prediction (every step with ``dt > 0``; a gap grows by its whole length)::

       P ← P + dt ((σ_g² + (s |ω|)²) I + D (c R P_b Rᵀ) D),   D = diag(√(2 T_h), √(2 T_h), √(2 T_z))

   ``σ_g`` (``gyro_noise``) is the gyro's white noise, ``s`` (``rate_noise``) the
   rate-proportional drift of scale-factor and misalignment errors. A bias error is
   not white: it turns the estimate steadily until a correction removes it. A
   first-order correction of time constant ``T`` holds a constant bias error ``δb`` at
   ``T δb``, the variance ``T² P_b`` that white noise of density ``2 T P_b`` gives, so
   the bias enters (scaled by ``c`` = ``bias_scale``) with ``T_h`` (``tilt_bias_time``:
   the lag compensation cancels most of a steady tilt drift) horizontally and
   ``T_z = tau_mag + t_z`` vertically, ``t_z`` the time since the magnetometer last
   corrected the heading. While it corrects,
   ``t_z = 0``; while it is rejected or absent, ``∫ 2 t P_b dt = t² P_b``: the heading
   variance grows with the square of the time, as a constant bias error makes it.

   A gap (``dt > max_dt``): the filter steps one nominal period of it and the rest,
   ``u = dt − 1/rate``, goes unseen; what the sensor turned then is unknown, so each
   axis's variance also grows by ``(|ω| u)²``, the turn at the rate it has now (nothing
   at rest, where a clock jump leaves the estimate where it was).
2. Tilt correction, gain ``k_a = 1 − exp(−ds / tau_acc)`` (``ds`` the step the filter's
   corrections took: one nominal period for a duplicate time or a gap)::

       P_xy ← (1 − k_a) P_xy (1 − k_a) + k_a² r_a / ds,
       r_a = T_a (|a_lin|² + σ_a²) / g²

   ``a_lin = R a − (0, 0, g)`` is the linear acceleration the estimate sees now (``g``
   the low-passed specific force's norm), ``T_a`` (``acc_correlation_time``) turns its
   variance into a density; ``σ_a`` (``acc_noise``) is the accelerometer's noise and
   vibration. The tilt variance thus follows the accelerometer's trust: it grows in
   vigorous motion and shrinks at rest.
3. Heading correction, with the gain ``k_m`` the filter used on this sample (0 while the
   field is rejected or absent; ``1/n`` during its start-up running mean)::

       P_z ← (1 − k_m) P_z (1 − k_m) + k_m² r_m / ds,      r_m = 2 T_m (σ_m² + (σ_r |ω|)²)

   ``σ_m`` (``mag_heading_sigma``) is the residual heading error of an undisturbed field
   (soft disturbances, calibration), correlated over ``T_m`` (``mag_correlation_time``);
   a field used after the rejection timeout (still disturbed) has ``σ_m`` times
   ``mag_disturbed_factor``. ``σ_r`` (``mag_rate_sigma``, rad per rad/s = s) is the part
   that grows with the rate ``|ω|``: the field's heading error under motion. On BROAD's
   undisturbed trials the heading of the raw field, put in the earth frame with the
   reference attitude, is off by 2.8–3.5° RMS at 34–98 °/s RMS rate and 5.7–9.3° at
   298–406 °/s (trials 06, 08), about ``0.02 s · |ω|`` added in quadrature. Most of it
   follows the rate the way a magnetometer sampled about 15 ms late would (a regression
   of that heading error on the earth-frame rate gives −15 ms on the vertical and −40 ms,
   tan of the field's 69° inclination times 15 ms, on North), so it decorrelates within
   a fraction of a second: ``2 T_m σ_r²`` with ``σ_r`` = 0.003 s is the density of a
   0.02 s · |ω| error correlated over 0.2 s. Without it ``P`` was twice too small in
   heading on the fast-rotation trials (06, 08). Rows and columns are scaled (``A P A``
   with ``A`` diagonal): ``P`` stays symmetric positive semi-definite.

4. Floors: the reported covariance is ``P + diag(f_t² + u² |ℓ|², f_t² + u² |ℓ|², f_h²)``,
   the persistent errors no correction removes (``tilt_sigma_floor``,
   ``heading_sigma_floor``) and the uncertain share ``u`` (``lead_uncertainty``) of the
   output's lag compensation ``ℓ = tau_acc c̄``.

The defaults were fitted to the 20 BROAD trials (the consistency figures of
``benchmarks/broad.py --covariance``); ``benchmarks/covariance_split.py`` chooses
``rate_noise``, ``acc_correlation_time`` and ``mag_rate_sigma`` on half the trials and
scores them on the other half, both ways. The heading variance is capped at ``π²/3`` (a
heading uniform on the circle) by the same congruence as the bias filter's cap; after a
long gap the tilt variances are capped there too. In 6D
(no magnetometer) it starts there and stays there: the heading is unobservable, and that is what ``P`` says.

All arithmetic is plain floats, in the order the C twin (``csrc/gk_covariance.c``)
repeats.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

_DEG = math.pi / 180.0
#: Largest heading variance, rad²: a heading uniform on the circle.
HEADING_VARIANCE_CAP = math.pi**2 / 3.0


@dataclass
class CovarianceParams:
    """Noise model of :class:`OrientationCovariance`; the defaults fit MEMS IMUs on BROAD.

    Attributes
    ----------
    gyro_noise : float
        White noise of the gyroscope, rad/s/√Hz. Default 0.01 °/s/√Hz.
    rate_noise : float
        Rate-proportional drift (scale-factor and misalignment errors), √s: white noise
        of density ``(rate_noise |ω|)²``. Default 0.0013.
    acc_noise : float
        Accelerometer noise and vibration, m/s². Default 0.1.
    acc_correlation_time : float
        Correlation time of the linear acceleration the tilt correction sees, s (turns
        its variance into a density). Short: the motions that return average out in
        the low-pass. Default 0.00005.
    mag_heading_sigma : float
        Residual heading error of an undisturbed field, rad. Default 1.5°.
    mag_correlation_time : float
        Its correlation time, s. Default 10.0.
    mag_disturbed_factor : float
        Factor on ``mag_heading_sigma`` for a field used while still disturbed (after
        the rejection timeout), 1. Default 10.0.
    tilt_sigma_init : float
        Tilt standard deviation per horizontal axis after the first sample, rad.
        Default 5°.
    bias_scale : float
        Factor on the filter's own gyro bias covariance ``P_b``, which is conservative
        (it starts at and is capped by ``bias_sigma_init²``), 1. Default 0.05.
    tilt_bias_time : float
        Time for which a horizontal bias error goes uncorrected, s (``T_h``). The
        output's lag compensation cancels most of a steady drift, so this is well
        below ``tau_acc``. Default 0.3.
    tilt_sigma_floor : float
        Persistent tilt error per horizontal axis that no correction removes
        (accelerometer bias and misalignment: 0.034 m/s² of bias tilts by 0.2°), rad;
        its variance is added to the reported ``P``. Default 0.2°.
    heading_sigma_floor : float
        Persistent heading error (magnetometer calibration, the field's declination
        across the room), rad; added like ``tilt_sigma_floor``. Default 0.4°.
    lead_uncertainty : float
        Fraction of the output's lag compensation (the lead ``tau_acc c̄``, rad) that may
        be wrong; its square times the lead's is added to the tilt variance, 1. The lead
        decays over ``tau_lead`` after motion stops, longer than the tilt error's own
        decay. Default 1.2.
    mag_rate_sigma : float
        Heading error of the field per unit angular rate, s (rad per rad/s): its
        variance ``(mag_rate_sigma |ω|)²`` is added to ``mag_heading_sigma²``, correlated
        over ``mag_correlation_time`` like it (the magnetometer's lag and dynamic errors
        at speed; module docstring, section 3). Default 0.006.
    """

    gyro_noise: float = 0.01 * _DEG
    rate_noise: float = 0.0013
    acc_noise: float = 0.1
    acc_correlation_time: float = 0.00005
    mag_heading_sigma: float = 1.5 * _DEG
    mag_correlation_time: float = 10.0
    mag_disturbed_factor: float = 10.0
    tilt_sigma_init: float = 5.0 * _DEG
    bias_scale: float = 0.05
    tilt_bias_time: float = 0.3
    tilt_sigma_floor: float = 0.2 * _DEG
    heading_sigma_floor: float = 0.4 * _DEG
    lead_uncertainty: float = 1.2
    mag_rate_sigma: float = 0.006

    def __post_init__(self):
        for f in fields(self):
            v = float(getattr(self, f.name))
            if not math.isfinite(v) or v < 0.0:
                raise ValueError(f"CovarianceParams.{f.name} must be a non-negative finite number, got {v!r}")
            setattr(self, f.name, v)

    def as_tuple(self) -> tuple[float, ...]:
        """The fields in declaration order (the order of the C core's settings struct)."""
        return tuple(float(getattr(self, f.name)) for f in fields(self))


class OrientationCovariance:
    """Covariance ``P`` (rad², 3×3, earth frame) of the flagship's orientation error.

    Parameters
    ----------
    params : CovarianceParams
        The noise model.
    tau_acc, tau_mag : float
        The filter's tilt and heading time constants, s.

    Notes
    -----
    The model and the error's definition are in the module docstring. The filter calls
    :meth:`start` on its first sample and :meth:`step` after every later one.
    """

    __slots__ = ("params", "tau_acc", "tau_mag", "P", "t_z", "lead2", "_ds", "_ka")

    def __init__(self, params: CovarianceParams, tau_acc: float, tau_mag: float):
        self.params = params
        self.tau_acc = float(tau_acc)
        self.tau_mag = float(tau_mag)
        self.reset()

    def reset(self) -> None:
        """Back to the prior: tilt ``tilt_sigma_init²`` per axis, heading unknown."""
        s2 = self.params.tilt_sigma_init**2
        self.P = [s2, 0.0, 0.0, 0.0, s2, 0.0, 0.0, 0.0, HEADING_VARIANCE_CAP]
        self.t_z = 0.0
        self.lead2 = 0.0
        self._ds = -1.0
        self._ka = 0.0

    def matrix(self) -> np.ndarray:
        """The reported covariance, (3, 3) rad²: ``P`` plus the persistent floors."""
        p = self.params
        ft = p.tilt_sigma_floor**2 + p.lead_uncertainty**2 * self.lead2
        fh = p.heading_sigma_floor**2
        m = np.array(self.P).reshape(3, 3)
        m[0, 0] += ft
        m[1, 1] += ft
        m[2, 2] += fh
        return m

    def start(self, k_mag: float, ds: float, heading_unknown: bool = False) -> None:
        """The first sample: the prior, and the heading the first field sample set (``k_mag = 1``),
        unless that field is not calibrated yet (``heading_unknown``)."""
        self.reset()
        if k_mag > 0.0 and not heading_unknown:
            self._heading(k_mag, False, ds)

    def step(
        self,
        R,
        Pb,
        wx,
        wy,
        wz,
        ax,
        ay,
        az,
        g,
        dt,
        ds,
        k_mag,
        mag_disturbed,
        lead2=0.0,
        heading_unknown=False,
        unseen=0.0,
    ) -> None:
        """Propagate over one sample.

        Parameters
        ----------
        R : sequence of 9 floats
            Sensor-to-earth rotation matrix of the estimate (without the output lead),
            row-major.
        Pb : sequence of 9 floats
            The gyro bias covariance, (rad/s)², row-major, sensor frame.
        wx, wy, wz : float
            Bias-corrected angular rate, rad/s, sensor frame.
        ax, ay, az : float
            Specific force, m/s², sensor frame.
        g : float
            Norm of the low-passed specific force, m/s² (the filter's gravity).
        dt : float
            Real time since the previous sample, s (0 for a duplicate time).
        ds : float
            Step the filter's corrections took, s.
        k_mag : float
            Heading gain the filter applied on this sample, 0 when none.
        mag_disturbed : bool
            Whether that field was still disturbed (used after the rejection timeout).
        lead2 : float
            Square of the output's lag-compensation angle ``|tau_acc c̄|``, rad².
        heading_unknown : bool
            The magnetometer's calibration has not converged (the online calibration):
            the heading is a guess from an uncalibrated field, held on the gyro, and its
            variance is set to ``π²/3`` (unknown, as in 6D), uncorrelated with the tilt.
        unseen : float
            Time the filter did not step through, s: ``dt`` minus the one nominal period
            it took for a gap (``dt > max_dt``), else 0. Whatever the sensor turned then
            is unknown: each axis's variance grows by ``(|ω| unseen)²``, the turn at the
            rate it has now (capped, like the heading, at ``π²/3``).
        """
        p = self.params
        P = self.P
        self.lead2 = lead2
        # ---- 1. prediction
        if dt > 0.0:
            # M = R Pb Rᵀ + (s|ω|)² I, earth frame.
            t = [0.0] * 9
            for i in range(3):
                for j in range(3):
                    t[3 * i + j] = R[3 * i] * Pb[j] + R[3 * i + 1] * Pb[3 + j] + R[3 * i + 2] * Pb[6 + j]
            sw = p.rate_noise**2 * (wx * wx + wy * wy + wz * wz)
            dh = math.sqrt(2.0 * p.tilt_bias_time)
            dz = math.sqrt(2.0 * (self.tau_mag + self.t_z))
            d = (dh, dh, dz)
            g2 = p.gyro_noise**2
            for i in range(3):
                for j in range(i, 3):
                    m = p.bias_scale * (
                        t[3 * i] * R[3 * j] + t[3 * i + 1] * R[3 * j + 1] + t[3 * i + 2] * R[3 * j + 2]
                    )
                    if i == j:
                        m = g2 + sw + d[i] * d[i] * m
                    else:
                        m = d[i] * d[j] * m
                    P[3 * i + j] += dt * m
                    if i != j:
                        P[3 * j + i] = P[3 * i + j]
            if unseen > 0.0:
                # A gap: what the sensor turned in the unseen time is unknown; one sigma
                # is the turn at the rate it has now.
                v = (wx * wx + wy * wy + wz * wz) * unseen * unseen
                P[0] += v
                P[4] += v
                P[8] += v
        # ---- 2. tilt correction
        if ds != self._ds:
            self._ds = ds
            self._ka = 1.0 - math.exp(-ds / self.tau_acc)
        ka = self._ka
        if g > 1e-9:
            ex = R[0] * ax + R[1] * ay + R[2] * az
            ey = R[3] * ax + R[4] * ay + R[5] * az
            ez = R[6] * ax + R[7] * ay + R[8] * az - g
            r_a = p.acc_correlation_time * (ex * ex + ey * ey + ez * ez + p.acc_noise**2) / (g * g)
            a = 1.0 - ka
            P[0] *= a * a
            P[4] *= a * a
            P[1] *= a * a
            P[3] = P[1]
            P[2] *= a
            P[5] *= a
            P[6], P[7] = P[2], P[5]
            n = ka * ka * r_a / ds
            P[0] += n
            P[4] += n
        # ---- 3. heading correction
        if heading_unknown:
            P[2] = P[5] = P[6] = P[7] = 0.0
            P[8] = HEADING_VARIANCE_CAP
            self.t_z = 0.0
        elif k_mag > 0.0:
            self._heading(k_mag, mag_disturbed, ds, wx * wx + wy * wy + wz * wz)
        else:
            self.t_z += dt
        self._cap()

    def _heading(self, k, disturbed, ds, w2=0.0):
        p = self.params
        P = self.P
        s = p.mag_heading_sigma * (p.mag_disturbed_factor if disturbed else 1.0)
        # The field's heading error grows with the rate (section 3 of the module docstring).
        s2 = s * s + p.mag_rate_sigma * p.mag_rate_sigma * w2
        a = 1.0 - k
        P[2] *= a
        P[5] *= a
        P[6], P[7] = P[2], P[5]
        P[8] = a * a * P[8] + k * k * 2.0 * p.mag_correlation_time * s2 / ds
        self.t_z = 0.0
        self._cap()

    def _cap(self):
        # Each axis's variance at most that of an angle uniform on the circle (a gap can
        # push the tilt there too), by scaling its row and column: P stays PSD.
        P = self.P
        for i in range(3):
            ii = 4 * i
            if P[ii] > HEADING_VARIANCE_CAP:
                d = math.sqrt(HEADING_VARIANCE_CAP / P[ii])
                for j in range(3):
                    if j != i:
                        P[3 * i + j] *= d
                        P[3 * j + i] = P[3 * i + j]
                P[ii] = HEADING_VARIANCE_CAP


#: 95 % quantiles of χ²(3) and χ²(2): the bounds of :func:`normalized_errors`' tests.
CHI2_95_3 = 7.814727903251178
CHI2_95_2 = 5.991464547107979


def error_vectors(q_est, q_ref) -> np.ndarray:
    """The earth-frame error rotation vectors ``δθ`` with ``q_ref = exp(δθ/2) ⊗ q_est``, rad.

    Parameters
    ----------
    q_est, q_ref : array_like, shape (N, 4)
        Estimated and reference sensor-to-ENU orientations ``[w, x, y, z]``; NaN rows
        of ``q_ref`` give NaN rows.

    Returns
    -------
    numpy.ndarray, shape (N, 3)
        ``δθ``, the shorter rotation (``|δθ| ≤ π``).
    """
    from gimbalkit.accuracy import error_quaternion

    # error_quaternion is q_est ⊗ conj(q_ref) = exp(-δθ/2).
    e = error_quaternion(q_est, q_ref)
    w = e[:, 0]
    v = e[:, 1:]
    sign = np.where(w < 0.0, -1.0, 1.0)
    w = w * sign
    v = v * sign[:, None]
    n = np.linalg.norm(v, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(n > 1e-12, 2.0 * np.arctan2(n, w) / np.where(n > 1e-12, n, 1.0), 2.0)
    return -v * scale[:, None]


def normalized_errors(q_est, P, q_ref, heading_offset: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Normalized estimation errors ``δθᵀ P⁻¹ δθ`` (3 dof) and of the tilt alone (2 dof).

    Parameters
    ----------
    q_est : array_like, shape (N, 4)
        Estimated sensor-to-ENU orientations.
    P : array_like, shape (N, 3, 3)
        Their error covariances, rad² (:attr:`RobustFilter.covariance`).
    q_ref : array_like, shape (N, 4)
        Reference orientations.
    heading_offset : float
        A constant heading offset removed from the estimate before comparing, rad (the
        BROAD 6D scoring's :func:`gimbalkit.accuracy.heading_offset`). The estimate
        becomes ``exp(−offset ẑ/2) ⊗ q_est``; its error then lives in the reference's
        earth frame, which is the estimate's turned by ``−offset`` about the vertical, so
        ``P`` is turned the same way (``R_z P R_zᵀ``).

    Returns
    -------
    nees3, nees2 : numpy.ndarray, shape (N,)
        ``δθᵀ P⁻¹ δθ`` and ``δθ_xyᵀ P_xy⁻¹ δθ_xy``; below :data:`CHI2_95_3` and
        :data:`CHI2_95_2` 95 % of the time when ``P`` is consistent. NaN where the
        reference is NaN.
    """
    from gimbalkit.accuracy import remove_heading_offset

    q_est = np.asarray(q_est, dtype=np.float64)
    P = np.asarray(P, dtype=np.float64)
    if heading_offset != 0.0:
        q_est = remove_heading_offset(q_est, heading_offset)
        c, s = math.cos(-heading_offset), math.sin(-heading_offset)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        P = Rz @ P @ Rz.T
    d = error_vectors(q_est, q_ref)
    ok = np.all(np.isfinite(d), axis=1)
    nees3 = np.full(d.shape[0], np.nan)
    nees2 = np.full(d.shape[0], np.nan)
    dv = d[ok]
    nees3[ok] = np.einsum("ni,ni->n", dv, np.linalg.solve(P[ok], dv[:, :, None])[:, :, 0])
    d2 = dv[:, :2]
    nees2[ok] = np.einsum("ni,ni->n", d2, np.linalg.solve(P[ok][:, :2, :2], d2[:, :, None])[:, :, 0])
    return nees3, nees2


__all__ = [
    "CHI2_95_2",
    "CHI2_95_3",
    "HEADING_VARIANCE_CAP",
    "CovarianceParams",
    "OrientationCovariance",
    "error_vectors",
    "normalized_errors",
]
