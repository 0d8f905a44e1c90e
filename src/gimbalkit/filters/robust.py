"""The flagship orientation filter: robust gyro/accelerometer/magnetometer fusion.

:class:`RobustFilter` (registry name ``"robust"``, :data:`gimbalkit.filters.DEFAULT`)
estimates the sensor-to-ENU orientation from gyroscope (rad/s), accelerometer (m/s²) and
optionally magnetometer (µT) samples. Its structure follows VQF (D. Laidig and T. Seel,
"VQF: Highly accurate IMU orientation estimation with bias estimation and magnetic
disturbance rejection", Information Fusion 91, 2023, doi:10.1016/j.inffus.2022.10.014):
the orientation is a product of three factors that are each estimated by a simple,
well-conditioned filter, ::

    q9 = q_δ ⊗ q6,        q6 = q_ℓ ⊗ q_a ⊗ q_g

with ``q_g`` the strapdown integration (sensor → almost-inertial frame I), ``q_a`` the
tilt correction (I → gravity-aligned frame E', heading arbitrary), ``q_ℓ`` a small
output-only lag compensation of the tilt, and ``q_δ`` a rotation
by δ about the vertical (E' → ENU) from the magnetometer. Quaternions are Hamilton,
``[w, x, y, z]``, ``R(p ⊗ q) = R(p) R(q)``; ``v_world = R(q) v_sensor``.

1. Strapdown integration
------------------------
With the bias-corrected rate ``ω = ω_meas − b̂`` held constant over the step ``dt``, the
exact solution of ``q̇ = ½ q ⊗ [0, ω]`` is the exponential map ::

    q_g ← q_g ⊗ [cos(|ω| dt / 2), sin(|ω| dt / 2) ω / |ω|]

(renormalised against round-off). No small-angle approximation: at 1450 °/s and 286 Hz
a step turns 5°.

2. Accelerometer correction in the almost-inertial frame
--------------------------------------------------------
``q_g`` drifts only as fast as the gyro errors, so the frame I it defines is almost
inertial. There the specific force ``a_I = R(q_g) a`` is gravity plus the linear
acceleration; the linear acceleration of any motion that returns (hand-held, gimbal)
averages to zero, while gravity is constant. ``a_I`` is therefore low-passed by a
2nd-order Butterworth filter with time constant ``tau_acc`` (cut-off
``f_c = √2 / (2π tau_acc)``, poles ``(−1 ± j)/tau_acc``, envelope ``exp(−t/tau_acc)``;
bilinear transform, pre-warped, on the state ``(y, ẏ)`` so that the step may vary).
Low-passing in the sensor frame would smear gravity over the rotation; in I it does not.
The tilt correction then rotates the filtered vector ``â = R(q_a) LP(a_I) / |·|``
exactly onto Up with the smallest rotation ::

    q_c = [√((1 + â_z)/2), â_y / √(2(1 + â_z)), −â_x / √(2(1 + â_z)), 0],
    q_a ← q_c ⊗ q_a

The gain of this correction is entirely in the low-pass; a short burst of linear
acceleration tilts the estimate by its low-passed share only.

Lag compensation (output only). The Butterworth's phase at low frequency is
``−√2 ω / ω_c``, a group delay of ``√2 / ω_c = tau_acc``. While the strapdown estimate
drifts at a steady rate (gyro scale-factor and misalignment errors in fast motion do
this), the filtered gravity direction, and with it ``q_a ⊗ q_g``, lags the truth by
``tau_acc`` times that rate; the correction rate ``c`` (rotation vector of ``q_c`` per
second) measures the rate. Its average ``c̄`` over ``tau_lead`` extrapolates the
output: ``q6 = exp(tau_acc c̄ / 2) ⊗ q_a ⊗ q_g``. The lead is not fed back into the filter
state (the bias filter uses ``q_a ⊗ q_g``), so it cannot destabilise it; at rest ``c̄``
decays to zero.

3. Rest detection and gyro bias estimation
------------------------------------------
Rest: gyro and accelerometer each within ``rest_th_gyr`` / ``rest_th_acc`` of their own
2nd-order low-pass (``rest_tau``), the low-passed gyro below ``rest_th_gyr_abs``, for
``rest_min_time``. The gyro reads ``ω_meas = (1 + s) ω + b`` to first order: the bias
``b`` and the per-axis scale-factor error ``s`` (sensor frame) are the state of a
6-state Kalman filter, and the strapdown integration uses ``ω = ω_meas − b̂ − ŝ ω_meas``.
A scale error drifts the estimate in proportion to the turn (on BROAD the 6D heading
drifted by 0.14-0.55 % of the net turn about the vertical, and 90-98 % of the worst
trials' inclination error came where ``|ω| > 100 °/s``). Random-walk model: ``P ← P +
Q``, ``Q = σ₀² dt / T_f`` (``σ₀ = bias_sigma_init``, ``T_f = bias_forgetting_time``) on
the bias in the earth horizontal, scaled by ``bias_vertical_forgetting`` along the earth
vertical ``v`` (third row of ``R(q6)``, which the accelerometer never observes), and
``σ_s² dt / T_f`` on each scale (``σ_s = gyro_scale_sigma``); variances are capped at
``σ₀²`` and ``σ_s²`` by a diagonal congruence ``D P D`` (keeps P positive definite), ``b``
is clipped to ``bias_clip`` and ``s`` to ``gyro_scale_clip``.

* At rest: the low-passed gyro observes the bias directly, ``y = LP(ω_meas) = b + v``,
  ``v ~ N(0, bias_sigma_rest²)``.
* Moving: an uncompensated gyro error ``e = b + s ω_meas`` makes the strapdown estimate
  turn, relative to the truth, at the earth-frame rate ``R(q6)(e − ê)``; the tilt
  correction cancels its horizontal part. The correction's rotation vector per step
  ``c dt`` (x, y in E') is this drift seen through the accelerometer low-pass (which
  commutes with d/dt), so for slowly varying ``b`` and ``s``
  ``c = LP(−R_xy (e − ê)) = −LP(R_xy) b − LP(R_xy diag(ω_meas)) s + LP(R_xy ê)``, i.e.
  ::

      y = LP(R_xy ê) − c = LP(R_xy) b + LP(R_xy diag(ω_meas)) s + v

  (``R_xy`` the first two rows of R(q6)) with the same Butterworth as step 2 on
  ``R_xy``, ``R_xy diag(ω_meas)`` and ``R_xy ê``. Per sample ``c`` is
  dominated by the derivative of the filtered accelerometer noise; its mean over a
  window is a telescoping difference that shrinks as 1/T, so ``y`` and ``LP(R_xy)`` are
  averaged over ``bias_window`` and one update is made per window, with noise variance
  ``bias_sigma_motion² + bias_rate_noise² · mean|ω|²`` (misalignment, and what the
  scale does not explain, drifts like a bias proportional to the rate). As the sensor
  turns, every sensor axis passes through the horizontal, and the whole bias vector and,
  where the axis turned, its scale are observed.

4. Magnetometer: heading only
-----------------------------
The field in E' is ``m_E = R(q6') m``, with ``q6'`` the 6D estimate of when the row
was measured: ``mag_delay`` before the gyro sample it comes with (BROAD's field is
~11 ms behind its gyro, benchmarks/sensor_delay.py), ``q6' = q6 ⊗ exp(−ω mag_delay / 2)``
(exp to first order) with the current rate held; a row repeated unchanged (a magnetometer slower than the
IMU) keeps the ``q6'`` of when it first came. The heading that puts its horizontal part on
North (+y) is ``δ* = atan2(m_E,x, m_E,y)``; δ follows it by a first-order low-pass,
``δ ← δ + k wrap(δ* − δ)``, ``k = 1 − exp(−dt / tau_mag)`` (a running mean,
``k = 1/n``, while that is larger, so the start converges fast). Because ``q_δ`` is a
rotation about the vertical, the magnetometer can never change the inclination.

5. Magnetic disturbance detection and rejection
-----------------------------------------------
Norm ``|m|`` and dip ``asin(m_E,z / |m|)`` are low-passed (``mag_current_tau``) and
compared with a learned reference: undisturbed when within ``mag_norm_th`` (relative)
and ``mag_dip_th``. While undisturbed the reference follows slowly (``mag_ref_tau``).
The first reference is any field steady for ``mag_new_first_time``; a disturbance that
is itself steady while the sensor turns (faster than ``mag_new_min_gyr``) for
``mag_new_time`` becomes the new reference (the environment changed). After a
disturbance, the field must match for ``mag_min_match_time`` before it is trusted again
(a moving magnet sweeps norm and dip through the reference values now and then).
While disturbed, the heading is propagated by the gyro alone (δ frozen), except:

* Hard-iron re-acquisition: the sensor should read ``R(q9)ᵀ m_ref`` (``m_ref`` from the
  reference norm and dip, on North). The difference ``h = m − R(q9)ᵀ m_ref`` is
  low-passed (``mag_hard_iron_tau``) and its mean square spread about the estimate is
  tracked (``mag_hard_iron_spread_tau``). A magnet attached to the sensor keeps ``h``
  constant while the sensor turns, so the spread stays small, and after
  ``mag_hard_iron_min_time`` the compensated field ``m − ĥ`` — if it passes the norm
  and dip tests — corrects the heading at the normal gain. A field fixed in the world
  turns with respect to the sensor, the spread grows and nothing is compensated. While
  still, ``ĥ`` absorbs any heading error, so the compensated field only confirms the
  gyro heading: it can lose information, never inject a wrong one.
* Timeout: after ``mag_max_rejection_time`` of rejection, the raw field is used again at
  the gain divided by ``mag_rejection_factor``; undisturbed time pays the rejection time
  back at that factor.

NaN samples are skipped (state kept). Everything is strictly causal; per-sample work
is plain float arithmetic (no numpy on the hot path), portable to C.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from gimbalkit.filters._covariance import CovarianceParams, OrientationCovariance
from gimbalkit.filters._mag_online import MagCalibrationState, OnlineMagCalibration, seed_calibration
from gimbalkit.filters.base import OrientationFilter, check_batch_inputs, check_dt, step_times
from gimbalkit.quat import mul_unpacked_s, normalize_s, rotate_inv_s, rotate_s, to_matrix_s

_DEG = math.pi / 180.0
#: Relative change of the step below which the first-order gains ``1 - exp(-dt/τ)`` are
#: kept (timestamp round-off and sub-ppm jitter do not cost a recomputation).
DT_TOLERANCE = 1e-6
#: Steps longer than this many nominal periods (samples missing) integrate the mean of
#: the previous and the current rate (trapezoidal rule) instead of the current one.
TRAPEZOID_PERIODS = 1.5
#: After a gap, the tilt is re-acquired by a running mean of the specific force in I for
#: this many ``tau_acc`` before the Butterworth low-pass takes over (class Notes, Gap).
GAP_RESTART_TAUS = 1.0
#: ... and the motion bias observation and the lead's average are held for this many
#: ``tau_acc`` more (the re-acquisition's correction is no drift).
GAP_HOLD_TAUS = 2.0
#: The estimate's own gravity (and heading) enter the restart's running means with the
#: weight of this much time of samples, s: where nothing moved, nothing jumps. A gap's
#: dt cannot tell a clock jump (nothing missed) from samples lost while moving, so this
#: weighs one against the other; on BROAD's --timing cases (benchmarks/broad.py), 9D
#: over clean for the 10 s jump / the 1 s gap while turning: 0.1 s 2.12 / 10.0,
#: 0.5 s 1.20 / 11.0, 1 s 1.10 / 12.4, no restart 1.00 / 16.9.
GAP_PRIOR_TIME = 1.0


#: Parameters for which 0 is meaningful (it switches the effect off).
_MAY_BE_ZERO = frozenset(
    {"bias_rate_noise", "bias_vertical_forgetting", "bias_sigma_rest", "gyro_scale_sigma", "mag_delay"}
)


@dataclass
class RobustParams:
    """Parameters of :class:`RobustFilter`; every default works on typical MEMS IMUs.

    Attributes
    ----------
    tau_acc : float
        Time constant of the accelerometer low-pass filter in the almost-inertial frame,
        s. Larger values reject linear acceleration better and correct gyro drift
        more slowly. Default 3.0.
    tau_mag : float
        Time constant of the heading correction from the magnetometer, s. Default 15.0.
    tau_lead : float
        Time constant of the average of the tilt-correction rate used to compensate
        the accelerometer low-pass's lag in the output, s. Default 20.0.
    bias_sigma_init : float
        Standard deviation of the gyro bias before any estimate, rad/s; also the cap on
        the bias uncertainty. Default 0.5 °/s.
    bias_forgetting_time : float
        Time for the bias variance to grow from 0 to ``bias_sigma_init**2`` without
        measurements (random-walk model of the bias), s. Default 300.0.
    bias_sigma_motion : float
        Measurement noise of the bias observation made from the tilt correction while
        moving (one observation per ``bias_window``), rad/s. Default 0.2 °/s.
    bias_window : float
        Averaging window of the motion bias observation, s. Default 2.0.
    bias_rate_noise : float
        Extra observation noise of the motion bias observation per unit RMS angular
        rate in the window (gyro scale-factor and misalignment errors drift like a bias
        proportional to the rate), 1. Default 0.005.
    bias_vertical_forgetting : float
        Factor on the bias random-walk variance along the earth-vertical direction,
        which the accelerometer cannot observe, 1. Default 1.0.
    bias_sigma_rest : float
        Measurement noise of the bias observation made from the low-passed gyro at
        rest, rad/s. Default 0.03 °/s.
    bias_clip : float
        Largest bias estimate magnitude per axis, rad/s. Default 2.0 °/s.
    gyro_scale_sigma : float
        Standard deviation of the per-axis gyro scale-factor error before any estimate,
        1; also its cap (forgotten over ``bias_forgetting_time`` like the bias). 0 keeps
        the scale at 1. Default 0.02 (MEMS gyros are specified to ±1-3 %; on BROAD
        the heading drifts by 0.14-0.55 % of the net turn).
    gyro_scale_clip : float
        Largest scale-factor error estimate magnitude per axis, 1. Default 0.02.
    rest_tau : float
        Time constant of the low-pass filters used by rest detection, s. Default 0.5.
    rest_th_gyr : float
        Largest deviation of the gyro from its low-passed value at rest, rad/s.
        Default 2.0 °/s.
    rest_th_gyr_abs : float
        Largest magnitude of the low-passed gyro at rest (guards against a slow,
        steady rotation being taken for bias), rad/s. Default 4.0 °/s.
    rest_th_acc : float
        Largest deviation of the accelerometer from its low-passed value at rest,
        m/s². Default 0.5.
    rest_min_time : float
        Time the rest conditions must hold before rest is declared, s. Default 1.5.
    mag_current_tau : float
        Time constant of the low-pass filter on field norm and dip used for disturbance
        detection, s. Default 0.05.
    mag_ref_tau : float
        Time constant with which the reference norm and dip follow the field while
        undisturbed, s. Default 20.0.
    mag_norm_th : float
        Relative deviation of the field norm from the reference that counts as a
        disturbance, 1. Default 0.1.
    mag_dip_th : float
        Deviation of the dip angle from the reference that counts as a disturbance, rad.
        Default 10°.
    mag_min_match_time : float
        After a disturbance, time the field must match the reference before the
        magnetometer is trusted again, s. Default 1.0.
    mag_new_time : float
        Time a new, self-consistent field must persist while moving before it is adopted
        as the reference, s. Default 20.0.
    mag_new_first_time : float
        Same as ``mag_new_time`` for the very first reference, s. Default 5.0.
    mag_new_min_gyr : float
        Smallest angular rate counted as "moving" while a new field is being confirmed,
        rad/s. Default 20 °/s.
    mag_hard_iron_tau : float
        Time constant of the estimate of a sensor-fixed field offset (a magnet attached
        to the sensor) during a disturbance, s. Default 10.0.
    mag_hard_iron_spread_tau : float
        Time constant of the mean square spread of the offset measurements about the
        estimate, s. Default 2.0.
    mag_hard_iron_th : float
        Largest RMS spread of the offset measurements about the estimate, relative to
        the reference norm, for the offset model to be trusted, 1. Default 0.1.
    mag_hard_iron_min_time : float
        Time the offset must be tracked before the compensated field is used, s.
        Default 10.0.
    mag_max_rejection_time : float
        Longest time the magnetometer is ignored during a disturbance before it is used
        again (at reduced gain), s. Default 60.0.
    mag_rejection_factor : float
        Factor by which the heading gain is reduced after ``mag_max_rejection_time``,
        and by which undisturbed time pays back rejection time, 1. Default 2.0.
    mag_delay : float
        How much earlier than the gyro sample it comes with a new magnetometer row was
        measured, s: the field goes into E' with the orientation of then. Default
        0.011 (BROAD's field is 14-18 ms late against the optical reference, the gyro
        4.2 ms: benchmarks/sensor_delay.py). 0 takes the field as of now.
    """

    tau_acc: float = 3.0
    tau_mag: float = 15.0
    tau_lead: float = 20.0
    bias_sigma_init: float = 0.5 * _DEG
    bias_forgetting_time: float = 300.0
    bias_sigma_motion: float = 0.2 * _DEG
    bias_window: float = 2.0
    bias_rate_noise: float = 0.005
    bias_vertical_forgetting: float = 1.0
    bias_sigma_rest: float = 0.03 * _DEG
    bias_clip: float = 2.0 * _DEG
    gyro_scale_sigma: float = 0.02
    gyro_scale_clip: float = 0.02
    rest_tau: float = 0.5
    rest_th_gyr: float = 2.0 * _DEG
    rest_th_gyr_abs: float = 4.0 * _DEG
    rest_th_acc: float = 0.5
    rest_min_time: float = 1.5
    mag_current_tau: float = 0.05
    mag_ref_tau: float = 20.0
    mag_norm_th: float = 0.1
    mag_dip_th: float = 10.0 * _DEG
    mag_min_match_time: float = 1.0
    mag_new_time: float = 20.0
    mag_new_first_time: float = 5.0
    mag_new_min_gyr: float = 20.0 * _DEG
    mag_hard_iron_tau: float = 10.0
    mag_hard_iron_spread_tau: float = 2.0
    mag_hard_iron_th: float = 0.1
    mag_hard_iron_min_time: float = 10.0
    mag_max_rejection_time: float = 60.0
    mag_rejection_factor: float = 2.0
    mag_delay: float = 0.011

    def __post_init__(self):
        for f in fields(self):
            v = float(getattr(self, f.name))
            if not math.isfinite(v) or v < 0.0 or (v == 0.0 and f.name not in _MAY_BE_ZERO):
                kind = "non-negative" if f.name in _MAY_BE_ZERO else "positive"
                raise ValueError(f"RobustParams.{f.name} must be a {kind} finite number, got {v!r}")
            setattr(self, f.name, v)


class _LowPass:
    """2nd-order Butterworth low-pass on a fixed number of float channels, any step.

    The analogue filter ``ÿ = w²(u − y) − √2 w ẏ`` (poles ``(−1 ± j) w / √2``; with
    ``w = √2 / tau`` they are ``(−1 ± j) / tau``, an ``exp(−t / tau)`` envelope and a DC
    group delay of ``tau``) is discretised with the trapezoidal rule (the bilinear
    transform) on its physical state ``(y, ẏ)``, ``w`` pre-warped so the step's response
    matches the analogue one at the cutoff ``f_c = √2 / (2π tau)``. Because the state is
    the output and its rate, not a difference-equation history, the step ``h`` may
    change from one sample to the next (:meth:`set_step`) and ``tau`` stays a time in
    seconds: samples missing from a stream no longer stretch the low-pass (and with it
    the accelerometer's delay the output lead compensates). At a fixed step it is the
    pre-warped bilinear Butterworth, to rounding. A step longer than about 1.1 ``tau``
    (the field-norm low-pass's 0.05 s against a 0.25 s hiccup) holds the pre-warp at
    ``w = 2/h`` and stays damped (:meth:`set_step`).
    """

    __slots__ = ("tau", "h", "half", "kv", "cv", "y", "v", "u", "ready")

    def __init__(self, tau: float, dt: float, n: int):
        self.tau = tau
        self.h = 0.0
        self.set_step(dt)
        self.y = [0.0] * n
        self.v = [0.0] * n
        self.u = [0.0] * n
        self.ready = False

    def set_step(self, h: float) -> None:
        """Derive the coefficients for steps of ``h`` s (the state is kept)."""
        if h == self.h:
            return
        self.h = h
        # Pre-warp: tan of half the step's phase at w. Held at pi/4 (w = 2/h) for steps
        # longer than pi tau / (2 sqrt 2), about 1.1 tau: past pi/2 the tangent turns
        # negative (a cutoff beyond Nyquist), which would undamp the step. Held there, a
        # step that long stays damped and the filter's next normal steps are unaffected.
        w = 2.0 / h * math.tan(min(0.5 * math.sqrt(2.0) / self.tau * h, 0.25 * math.pi))
        a = 0.5 * h
        zw = math.sqrt(2.0) * w
        aw2 = a * w * w
        d = 1.0 + a * zw + a * aw2
        # Trapezoidal step, solved for the new rate v1:
        #   v1 = v0 + a (w² (u0 + u1 − y0 − y1) − √2 w (v0 + v1)),  y1 = y0 + a (v0 + v1)
        #   => v1 = kv (u0 + u1 − 2 y0) + cv v0.
        self.half = a
        self.kv = aw2 / d
        self.cv = (1.0 - a * zw - a * aw2) / d

    def reset(self) -> None:
        self.ready = False

    def step(self, x: list[float]) -> list[float]:
        """Filter one sample of every channel; the first sample sets a steady state."""
        y, v, u = self.y, self.v, self.u
        if not self.ready:
            # Steady state for a constant input equal to the first sample: no start-up
            # transient, the output equals the input.
            for i, xi in enumerate(x):
                y[i] = xi
                v[i] = 0.0
                u[i] = xi
            self.ready = True
            return y
        a, kv, cv = self.half, self.kv, self.cv
        for i, xi in enumerate(x):
            yi, vi = y[i], v[i]
            vn = kv * ((u[i] + xi) - 2.0 * yi) + cv * vi
            y[i] = yi + a * (vi + vn)
            v[i] = vn
            u[i] = xi
        return y


def _wrap(a: float) -> float:
    """Wrap an angle to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class RobustFilter(OrientationFilter):
    """The flagship filter (see the module docstring for the derivation).

    Parameters
    ----------
    rate : float
        Nominal sample rate, Hz. Every part of the filter uses the sample's own step:
        the strapdown integration, the Butterworth low-passes (on their physical state,
        so their time constants stay times with samples missing; ``_LowPass``), the
        first-order gains (exact for any step; both re-derived when the step changes by
        more than :data:`DT_TOLERANCE`, relative), the timers and the bias variance. A
        step longer than :data:`TRAPEZOID_PERIODS` nominal periods (samples missing)
        integrates the mean of the previous and the current rate.
    covariance : CovarianceParams, optional
        Noise model of the orientation error covariance (:attr:`covariance`); the
        defaults of :class:`~gimbalkit.filters._covariance.CovarianceParams` when omitted.
    mag_online : bool, optional
        Estimate the magnetometer's hard and soft iron online
        (:mod:`gimbalkit.filters._mag_online`), for a sensor nobody calibrated; once the
        sensor has turned, heading is then held on the gyro until the calibration has
        converged (:attr:`mag_calibration`). Default: on when ``mag_seed`` is given, else off: the
        field is used as given (a sensor calibrated before the filter, e.g. by
        ``[source] calibration``). On BROAD's
        lab-calibrated trials, switching it on costs 9D accuracy (1.53° → 1.87° mean), on
        uncalibrated boards it gains (44.5° → 10.3°).
    mag_seed : MagCalibration or path, optional
        A saved calibration (or a calibration file holding one) the online estimate
        starts from, converged; switches the online calibration on unless
        ``mag_online=False``.
    **params
        Fields of :class:`RobustParams`, in its units.

    Notes
    -----
    Timing (the rules of :mod:`gimbalkit.filters.base`, Time), per part of the filter:

    * Duplicate time (``dt = 0``): no strapdown integration; the low-passes take the
      sample and the tilt and heading corrections are applied with the gains of one
      nominal period ``1/rate``. No time passes: the rest timer, the bias variance, the
      motion-bias window and the magnetometer's timers (match, candidate, rejection,
      hard-iron) do not advance.
    * Gap (``dt > max_dt``, also a clock jump forward): the sample is a step of one
      nominal period for the strapdown integration, the low-passes, the corrections and
      the magnetometer's timers (the gap is no evidence for or against a disturbance:
      only observed time counts). The rest timer restarts (rest must be seen again:
      the sensor may have moved unseen) and the motion-bias window is discarded (its
      integral was interrupted); the bias variance grows by the whole gap (the random
      walk went on), up to its cap ``bias_sigma_init²``. The sensor may have turned
      unseen, so the corrections restart their start-up, the bias itself is kept (a gap
      does not change the gyro):

      - tilt: for ``GAP_RESTART_TAUS · tau_acc`` the specific force in I is averaged by a
        running mean instead of the Butterworth low-pass, started from the estimate's
        own gravity with the weight of :data:`GAP_PRIOR_TIME` of samples; the
        Butterworth then restarts in steady state at that mean (no jump);
      - heading: the running mean of step 4 restarts with the same prior weight
        (``k = max(k, 1/n)``, ``n`` from ``GAP_PRIOR_TIME · rate``);
      - the motion bias observation and the lead's average are held for
        ``(GAP_RESTART_TAUS + GAP_HOLD_TAUS) · tau_acc``: the re-acquisition's
        correction is no drift (read as one, it had pushed the bias to its clip).

      Where nothing moved (a clock jump at rest) the running means start at the estimate
      and stay there, within the noise of their samples.
    """

    name = "robust"
    has_covariance = True

    def __init__(
        self,
        rate: float,
        *,
        covariance: CovarianceParams | None = None,
        mag_online: bool | None = None,
        mag_seed=None,
        **params,
    ):
        super().__init__(rate)
        self._mag_seed = seed_calibration(mag_seed)
        self._mag_online_enabled = self._mag_seed is not None if mag_online is None else bool(mag_online)
        known = {f.name for f in fields(RobustParams)}
        unknown = sorted(set(params) - known)
        if unknown:
            raise TypeError(f"unknown RobustFilter parameter(s) {unknown}; known: {sorted(known)}")
        self.params = RobustParams(**params)
        if covariance is not None and not isinstance(covariance, CovarianceParams):
            raise TypeError(f"covariance must be a CovarianceParams, got {type(covariance).__name__}")
        self.covariance_params = covariance if covariance is not None else CovarianceParams()
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget all state (orientation, bias, field reference); the next sample initialises."""
        p, dt = self.params, self.dt
        self._init = False
        # Step the first-order gains are derived for, s.
        self._dt_c = dt
        # The previous sample's rate (for a step over missing samples), rad/s.
        self._g_prev: tuple[float, float, float] | None = None
        # Strapdown orientation of the sensor in the almost-inertial frame I.
        self._qg = (1.0, 0.0, 0.0, 0.0)
        # Tilt correction: rotation from I to the gravity-aligned frame E'.
        self._qa = (1.0, 0.0, 0.0, 0.0)
        self._acc_lp = _LowPass(p.tau_acc, dt, 3)
        # Gap restart: running mean of a_I (count 0: none), its time, and the hold timer, s.
        self._gap_n = 0
        self._gap_mean = [0.0, 0.0, 0.0]
        self._gap_time = 0.0
        self._gap_hold = 0.0
        # Heading correction about the vertical, rad, and its update count.
        self._delta = 0.0
        self._mag_n = 0
        # Gyro error state x = (b, s): bias (sensor frame, rad/s) and per-axis scale-factor
        # error (1), the gyro reading ω_meas = (1 + s) ω + b to first order; its
        # covariance, row-major 6x6 (the bias block (rad/s)², the scale block 1).
        self._b = [0.0, 0.0, 0.0]
        self._s = [0.0, 0.0, 0.0]
        s2, ss = p.bias_sigma_init**2, p.gyro_scale_sigma**2
        self._P = [0.0] * 36
        self._P[0] = self._P[7] = self._P[14] = s2
        self._P[21] = self._P[28] = self._P[35] = ss
        # Motion observation: low-passed first two rows of R(q6), of R(q6) diag(ω_meas)
        # and of R(q6) (b + s ω_meas).
        self._rb_lp = _LowPass(p.tau_acc, dt, 14)
        self._restart_bias_window()
        # Rest detection.
        self._rest_gyr_lp = _LowPass(p.rest_tau, dt, 3)
        self._rest_acc_lp = _LowPass(p.rest_tau, dt, 3)
        self._rest_time = 0.0
        self._at_rest = False
        # Magnetic disturbance detection.
        self._magcur_lp = _LowPass(p.mag_current_tau, dt, 2)
        # The low-passes whose step follows the sample's in _step; the field's takes its
        # step in _mag_step (the compiled twin may finish a field after the next sample).
        self._low_passes = (self._acc_lp, self._rb_lp, self._rest_gyr_lp, self._rest_acc_lp)
        self._mag_ref_norm = 0.0
        self._mag_ref_dip = 0.0
        self._mag_ref_valid = False
        self._mag_cand_norm = -1.0
        self._mag_cand_dip = 0.0
        self._mag_cand_time = 0.0
        self._mag_undisturbed = False
        self._mag_reject_time = 0.0
        self._mag_match_time = 0.0
        self._mag_was_disturbed = False
        self._hi_active = False
        self._hi = [0.0, 0.0, 0.0]
        self._hi_var = 0.0
        self._hi_time = 0.0
        # The last new magnetometer row and the 6D estimate when it came (a repeated row
        # is put into E' with that orientation: _mag_step).
        self._mag_row: tuple[float, float, float] | None = None
        self._mag_row_q6 = (1.0, 0.0, 0.0, 0.0)
        self._q6 = (1.0, 0.0, 0.0, 0.0)
        self._q9 = (1.0, 0.0, 0.0, 0.0)
        # Averaged tilt-correction rate for lag compensation, rad/s (x, y of E').
        self._lead_x = 0.0
        self._lead_y = 0.0
        self._has_mag = False
        # Covariance hooks: the heading gain of the last sample and whether its field
        # was still disturbed (the error model reads them, the filter does not).
        self._mag_k = 0.0
        self._mag_k_disturbed = False
        # ... and whether the heading is unknown (the online calibration has not converged).
        self._mag_k_unknown = False
        self._cov = OrientationCovariance(self.covariance_params, p.tau_acc, p.tau_mag)
        self._mag_online = OnlineMagCalibration(self._mag_seed) if self._mag_online_enabled else None

    # ------------------------------------------------------------- properties
    @property
    def quaternion(self) -> np.ndarray:
        """Current sensor-to-ENU orientation, shape (4,); 9D once a magnetometer sample was seen."""
        return np.array(self._q9 if self._has_mag else self._q6)

    @property
    def quaternion_6d(self) -> np.ndarray:
        """Gyro + accelerometer estimate, shape (4,): the 9D inclination, a drifting heading."""
        return np.array(self._q6)

    @property
    def gyro_bias(self) -> np.ndarray:
        """Current gyro bias estimate, sensor frame, rad/s, shape (3,)."""
        return np.array(self._b)

    @property
    def gyro_bias_sigma(self) -> np.ndarray:
        """Standard deviation of the bias estimate per sensor axis, rad/s, shape (3,)."""
        P = self._P
        return np.sqrt(np.array([P[0], P[7], P[14]]))

    @property
    def gyro_scale(self) -> np.ndarray:
        """Current gyro scale-factor error estimate ``s`` per sensor axis, 1, shape (3,):
        the gyro reads ``(1 + s) ω + b``."""
        return np.array(self._s)

    @property
    def gyro_scale_sigma(self) -> np.ndarray:
        """Standard deviation of the scale-factor error estimate per sensor axis, 1, shape (3,)."""
        P = self._P
        return np.sqrt(np.array([P[21], P[28], P[35]]))

    @property
    def covariance(self) -> np.ndarray:
        """Covariance of the orientation error after the last sample, rad², shape (3, 3).

        The error is the earth-frame (ENU) rotation vector ``δθ`` with
        ``q_true = exp(δθ/2) ⊗ q_est`` (the model: :mod:`gimbalkit.filters._covariance`).
        ``δθ_x, δθ_y`` are the tilt, ``δθ_z`` the heading; in 6D the heading variance is
        ``π²/3`` (unknown). Tracked by :meth:`update` and by ``run(...,
        with_covariance=True)``; a run without it does not track it and leaves the prior
        (tilt ``tilt_sigma_init²``, heading unknown), from which later updates go on.
        """
        return self._cov.matrix()

    @property
    def at_rest(self) -> bool:
        """True while the sensor is detected at rest."""
        return self._at_rest

    @property
    def mag_disturbed(self) -> bool:
        """True while the magnetic field departs from the learned reference (9D only).

        False until a first reference has been learned (``mag_new_first_time``).
        """
        return self._has_mag and self._mag_ref_valid and not self._mag_undisturbed

    @property
    def mag_calibration(self) -> MagCalibrationState | None:
        """The online magnetometer calibration (hard/soft iron, coverage, converged); None
        when built with ``mag_online=False``."""
        return None if self._mag_online is None else self._mag_online.state()

    # ---------------------------------------------------------------- update
    def update(self, gyr, acc, mag=None, dt: float | None = None) -> np.ndarray:
        """Process one sample; see :meth:`OrientationFilter.update`.

        Parameters
        ----------
        gyr : array_like, shape (3,)
            Angular rate, rad/s, sensor frame.
        acc : array_like, shape (3,)
            Specific force, m/s², sensor frame.
        mag : array_like of shape (3,), optional
            Magnetic field, µT, sensor frame. A sample with NaN in ``mag`` only is
            processed as 6D.
        dt : float, optional
            Time since the previous sample, s; defaults to ``1/rate``. Zero is a
            duplicate time, beyond ``max_dt`` a gap (class Notes).

        Returns
        -------
        numpy.ndarray, shape (4,)
            Sensor-to-ENU orientation ``[w, x, y, z]``; 9D once a magnetometer sample
            has been seen. A NaN in ``gyr`` or ``acc`` skips the sample.

        Raises
        ------
        ValueError
            For a negative, NaN or infinite ``dt``.
        """
        gx, gy, gz = (float(v) for v in gyr)
        ax, ay, az = (float(v) for v in acc)
        dt = self.dt if dt is None else check_dt(dt)
        started = self._init
        if mag is None:
            self._step(gx, gy, gz, ax, ay, az, None, dt)
        else:
            mx, my, mz = (float(v) for v in mag)
            self._step(gx, gy, gz, ax, ay, az, (mx, my, mz), dt)
        self._track(gx, gy, gz, ax, ay, az, dt, started)
        return self.quaternion

    def run(self, gyr, acc, mag=None, *, t=None, t_prev=None, with_covariance=False):
        """Run over whole arrays (same result as an :meth:`update` loop, faster).

        Parameters
        ----------
        gyr, acc : array_like, shape (N, 3)
            rad/s and m/s², sensor frame.
        mag : array_like of shape (N, 3), optional
            µT, sensor frame.
        t : array_like of shape (N,), optional
            Sample times, s, non-decreasing: each step uses its own ``dt``, the first
            ``1/rate`` (duplicates and gaps: class Notes). Without it the samples are
            ``1/rate`` apart.
        t_prev : float, optional
            Time of the sample before ``t[0]``, s, when this run continues an earlier
            one: the first step is then ``t[0] - t_prev`` instead of ``1/rate``.
        with_covariance : bool
            Also return the orientation error covariance after each sample
            (:attr:`covariance`). Without it the covariance is not tracked (the run is
            faster) and is left at its prior.

        Returns
        -------
        numpy.ndarray, shape (N, 4)
            The sensor-to-ENU orientation after each sample; with ``with_covariance``
            the pair ``(Q, P)``, ``P`` of shape (N, 3, 3) in rad².

        Raises
        ------
        ValueError
            For arrays of the wrong shape, and times that go backwards or are not finite
            (naming the index).
        """
        gyr, acc, mag = check_batch_inputs(gyr, acc, mag)
        n = gyr.shape[0]
        out: list[tuple[float, float, float, float] | None] = [None] * n
        step = self._step
        dts = [self.dt] * n if t is None else step_times(t, n, self.dt, t_prev).tolist()
        if with_covariance:
            return self._run_covariance(gyr, acc, mag, dts)
        if n:
            self._cov.reset()
        if mag is None:
            for i, (g, a, dt) in enumerate(zip(gyr.tolist(), acc.tolist(), dts)):
                step(g[0], g[1], g[2], a[0], a[1], a[2], None, dt)
                out[i] = self._q6
        else:
            for i, (g, a, m, dt) in enumerate(zip(gyr.tolist(), acc.tolist(), mag.tolist(), dts)):
                step(g[0], g[1], g[2], a[0], a[1], a[2], m, dt)
                out[i] = self._q9 if self._has_mag else self._q6
        return np.array(out, dtype=np.float64).reshape(n, 4)

    def _run_covariance(self, gyr, acc, mag, dts):
        """:meth:`run` with the covariance tracked: ``(Q, P)``."""
        n = gyr.shape[0]
        out = np.empty((n, 4))
        cov = np.empty((n, 3, 3))
        step, track = self._step, self._track
        ms = [None] * n if mag is None else mag.tolist()
        for i, (g, a, m, dt) in enumerate(zip(gyr.tolist(), acc.tolist(), ms, dts)):
            started = self._init
            step(g[0], g[1], g[2], a[0], a[1], a[2], m, dt)
            track(g[0], g[1], g[2], a[0], a[1], a[2], dt, started)
            out[i] = self._q9 if (m is not None and self._has_mag) else self._q6
            cov[i] = self._cov.matrix()
        return out, cov

    def _track(self, gx, gy, gz, ax, ay, az, dt, started):
        """Covariance hook: propagate the error model over the sample just processed."""
        if gx != gx or gy != gy or gz != gz or ax != ax or ay != ay or az != az or not self._init:
            return
        if not started:
            self._cov.start(self._mag_k, self._dt_c, self._mag_k_unknown)
            return
        qa, qg, P = self._qa, self._qg, self._P
        r0, r1, r2 = to_matrix_s(mul_unpacked_s(*qa, *qg))
        af = self._acc_lp.y
        self._cov.step(
            (*r0, *r1, *r2),
            (P[0], P[1], P[2], P[6], P[7], P[8], P[12], P[13], P[14]),
            *self._rate(gx, gy, gz),
            ax,
            ay,
            az,
            math.sqrt(af[0] * af[0] + af[1] * af[1] + af[2] * af[2]),
            dt,
            self._dt_c,
            self._mag_k,
            self._mag_k_disturbed,
            (self._lead_x * self._lead_x + self._lead_y * self._lead_y) * self.params.tau_acc**2,
            self._mag_k_unknown,
            dt - self.dt if dt > self.max_dt else 0.0,  # a gap: one nominal period was stepped
        )

    def run_both(self, gyr, acc, mag, *, t=None, t_prev=None):
        """Run over whole arrays with a magnetometer; return both estimates.

        The 6D estimate is the gyro + accelerometer part of the same run; it equals a
        run without ``mag``, as the magnetometer only ever rotates the 9D estimate about
        the vertical.

        Parameters
        ----------
        gyr, acc, mag : array_like, shape (N, 3)
            rad/s, m/s², µT, sensor frame.
        t : array_like of shape (N,), optional
            Sample times, s, as in :meth:`run`.
        t_prev : float, optional
            Time of the sample before ``t[0]``, s, when this run continues an earlier
            one: the first step is then ``t[0] - t_prev`` instead of ``1/rate``.

        Returns
        -------
        q9, q6 : numpy.ndarray, shape (N, 4) each
            Sensor-to-ENU orientations after each sample, 9D and 6D.
        """
        if mag is None:
            raise ValueError("run_both needs mag, shape (N, 3), µT")
        gyr, acc, mag = check_batch_inputs(gyr, acc, mag)
        n = gyr.shape[0]
        o9 = [None] * n
        o6 = [None] * n
        step = self._step
        dts = [self.dt] * n if t is None else step_times(t, n, self.dt, t_prev).tolist()
        for i, (g, a, m, dt) in enumerate(zip(gyr.tolist(), acc.tolist(), mag.tolist(), dts)):
            step(g[0], g[1], g[2], a[0], a[1], a[2], m, dt)
            o9[i] = self._q9 if self._has_mag else self._q6
            o6[i] = self._q6
        return np.array(o9).reshape(n, 4), np.array(o6).reshape(n, 4)

    # ------------------------------------------------------------ the filter
    def _step(self, gx, gy, gz, ax, ay, az, mag, dt):
        # A NaN anywhere in gyr/acc (x != x) skips the sample: state kept.
        if gx != gx or gy != gy or gz != gz or ax != ax or ay != ay or az != az:
            return
        p = self.params
        if mag is not None:
            mx, my, mz = mag
            if mx != mx or my != my or mz != mz:
                mag = None
        # ---- timing (class Notes): ds is the step taken (integration, corrections),
        # adv the time the timers see, dt itself grows the bias variance.
        ds = adv = dt
        predict = True
        gap = dt > self.max_dt
        if gap:  # a gap: one nominal period; rest and the bias window restart
            ds = adv = self.dt
            self._rest_time = 0.0
            self._restart_bias_window()
            if self._init:
                self._gap_restart()
        elif dt == 0.0:  # a duplicate time: the corrections alone, no time passes
            ds = self.dt
            adv = 0.0
            predict = False
        dc = self._dt_c
        if ds != dc and abs(ds - dc) > DT_TOLERANCE * dc:
            self._dt_c = dc = ds
            # The low-passes' time constants are times: their step follows too.
            for lp in self._low_passes:
                lp.set_step(dc)

        # ---- rest detection and bias measurement at rest
        glp = self._rest_gyr_lp.step([gx, gy, gz])
        alp = self._rest_acc_lp.step([ax, ay, az])
        dgx, dgy, dgz = gx - glp[0], gy - glp[1], gz - glp[2]
        dax, day, daz = ax - alp[0], ay - alp[1], az - alp[2]
        if (
            dgx * dgx + dgy * dgy + dgz * dgz < p.rest_th_gyr**2
            and dax * dax + day * day + daz * daz < p.rest_th_acc**2
            and glp[0] * glp[0] + glp[1] * glp[1] + glp[2] * glp[2] < p.rest_th_gyr_abs**2
        ):
            self._rest_time += adv
        else:
            self._rest_time = 0.0
        self._at_rest = self._rest_time >= p.rest_min_time

        if not self._init:
            self._initialise(ax, ay, az, mag, adv)
            return

        # ---- strapdown integration: q_g <- q_g ⊗ exp(ω dt / 2), ω = ω_meas - b - s ω_meas
        b, sc = self._b, self._s
        if ds > TRAPEZOID_PERIODS * self.dt and self._g_prev is not None:
            # Samples are missing: the rates between are unknown, the mean of the two
            # ends estimates the step's mean rate to second order (the current rate alone
            # to first order: a third more 9D error on BROAD's fast rotations).
            hx, hy, hz = self._g_prev
            wx, wy, wz = self._rate(0.5 * (gx + hx), 0.5 * (gy + hy), 0.5 * (gz + hz))
        else:
            wx, wy, wz = self._rate(gx, gy, gz)
        self._g_prev = (gx, gy, gz)
        wn = math.sqrt(wx * wx + wy * wy + wz * wz)
        qw, qx, qy, qz = self._qg
        if predict and wn > 1e-12:
            half = 0.5 * wn * ds
            s = math.sin(half) / wn
            self._qg = qw, qx, qy, qz = normalize_s(
                mul_unpacked_s(qw, qx, qy, qz, math.cos(half), s * wx, s * wy, s * wz)
            )

        # ---- accelerometer: low-pass in the almost-inertial frame I, tilt correction
        aix, aiy, aiz = rotate_s((qw, qx, qy, qz), (ax, ay, az))
        if self._gap_n:  # re-acquiring the tilt after a gap (class Notes)
            af = self._gap_step(aix, aiy, aiz, ds)
        else:
            af = self._acc_lp.step([aix, aiy, aiz])
        aw, axq, ayq, azq = self._qa
        ex, ey, ez = rotate_s(self._qa, (af[0], af[1], af[2]))
        en = math.sqrt(ex * ex + ey * ey + ez * ez)
        cx = cy = 0.0
        if en > 1e-9:
            ex, ey, ez = ex / en, ey / en, ez / en
            # Smallest rotation taking (ex, ey, ez) onto the vertical (0, 0, 1).
            cw = math.sqrt(0.5 * (1.0 + ez)) if ez > -1.0 else 0.0
            if cw > 1e-6:
                cxq, cyq = 0.5 * ey / cw, -0.5 * ex / cw
            else:  # exactly upside down: any horizontal axis will do
                cxq, cyq = 1.0, 0.0
            self._qa = aw, axq, ayq, azq = normalize_s(mul_unpacked_s(cw, cxq, cyq, 0.0, aw, axq, ayq, azq))
            # Rotation vector of the correction, rad (small: 2 * vector part).
            cx, cy = 2.0 * cxq, 2.0 * cyq
        # Lag compensation: the Butterworth's DC group delay is tau_acc, so in steady
        # drift the filtered gravity direction (and with it q_a ⊗ q_g) lags the truth by
        # tau_acc times the drift rate, which is what the correction rate c measures.
        # Its average over tau_lead, times tau_acc, is applied to the output only (no
        # feedback into the filter state, so stability is unaffected).
        q6f = mul_unpacked_s(aw, axq, ayq, azq, qw, qx, qy, qz)
        hold = self._gap_hold > 0.0
        if hold:
            self._gap_hold -= ds
        else:
            kl = 1.0 - math.exp(-dc / p.tau_lead)
            self._lead_x += kl * (cx / ds - self._lead_x)
            self._lead_y += kl * (cy / ds - self._lead_y)
        lx, ly = self._lead_x * p.tau_acc, self._lead_y * p.tau_acc
        ln = math.sqrt(lx * lx + ly * ly)
        if ln > 1e-15:
            s = math.sin(0.5 * ln) / ln
            q6 = mul_unpacked_s(math.cos(0.5 * ln), s * lx, s * ly, 0.0, *q6f)
        else:
            q6 = q6f
        self._q6 = q6

        # ---- gyro error Kalman filter (on the filter state, without the output lead)
        # Rows of R(q6) (sensor -> E'): the first two here, the third (v) below.
        (r00, r01, r02), (r10, r11, r12), (v0, v1, v2) = to_matrix_s(q6f)
        # The estimated gyro error b + s ω_meas, sensor frame, rad/s.
        e0, e1, e2 = b[0] + sc[0] * gx, b[1] + sc[1] * gy, b[2] + sc[2] * gz
        rb0 = r00 * e0 + r01 * e1 + r02 * e2
        rb1 = r10 * e0 + r11 * e1 + r12 * e2
        lp = self._rb_lp.step(
            [
                r00,
                r01,
                r02,
                r10,
                r11,
                r12,
                r00 * gx,
                r01 * gy,
                r02 * gz,
                r10 * gx,
                r11 * gy,
                r12 * gz,
                rb0,
                rb1,
            ]
        )
        # Random-walk prediction P += Q. Q is isotropic in the horizontal plane of the
        # earth frame and scaled by bias_vertical_forgetting along the vertical v (the
        # third row of R(q6), in sensor coordinates): the accelerometer never observes
        # the vertical component, so its confidence from rest must not leak away. The
        # scale errors forget over the same time, to gyro_scale_sigma².
        P = self._P
        q = p.bias_sigma_init**2 * dt / p.bias_forgetting_time
        qv = q * (1.0 - p.bias_vertical_forgetting)
        P[0] += q - qv * v0 * v0
        P[7] += q - qv * v1 * v1
        P[14] += q - qv * v2 * v2
        P[1] -= qv * v0 * v1
        P[2] -= qv * v0 * v2
        P[8] -= qv * v1 * v2
        P[6], P[12], P[13] = P[1], P[2], P[8]
        qs = p.gyro_scale_sigma**2 * dt / p.bias_forgetting_time
        P[21] += qs
        P[28] += qs
        P[35] += qs
        if self._at_rest:
            # Observation y = low-passed gyro = b + v, v ~ N(0, sigma_rest²).
            self._kf_update3(glp[0], glp[1], glp[2], p.bias_sigma_rest**2)
            self._restart_bias_window()
        elif hold:
            self._restart_bias_window()
        else:
            # The tilt correction rate c = cx/dt, cy/dt cancels the drift of the strapdown
            # integration, -R(e - ê) (horizontal rows, e = b + s ω_meas the gyro error),
            # seen through the accelerometer low-pass. Hence
            # y = LP(R ê) - c = LP(R) b + LP(R diag(ω_meas)) s. Per sample, c is dominated
            # by the derivative of the low-passed accelerometer noise; its window mean is
            # a telescoping difference that shrinks as 1/T, so the filter is updated once
            # per window of bias_window seconds with the window means of y and the rows.
            win = self._win
            for i in range(12):
                win[i] += lp[i] * adv
            win[12] += lp[12] * adv - cx
            win[13] += lp[13] * adv - cy
            # Rate-proportional errors (misalignment, what the scale does not explain)
            # drift like a bias.
            self._win_w2 += (gx * gx + gy * gy + gz * gz) * adv
            self._win_t += adv
            if self._win_t >= p.bias_window:
                it = 1.0 / self._win_t
                r = p.bias_sigma_motion**2 + p.bias_rate_noise**2 * self._win_w2 * it
                self._kf_update2(
                    (win[0] * it, win[1] * it, win[2] * it, win[6] * it, win[7] * it, win[8] * it),
                    (win[3] * it, win[4] * it, win[5] * it, win[9] * it, win[10] * it, win[11] * it),
                    win[12] * it,
                    win[13] * it,
                    r,
                )
                self._restart_bias_window()
        self._clip_bias()

        # ---- magnetometer: heading correction about the vertical
        if gap:  # the heading's running mean restarts (class Notes, Gap)
            self._mag_n = min(self._mag_n, self._gap_prior_count())
        self._mag_k = 0.0
        self._mag_k_unknown = False
        if mag is not None:
            self._mag_step(mx, my, mz, gx, gy, gz, dc, adv)
        dw, dz = math.cos(0.5 * self._delta), math.sin(0.5 * self._delta)
        self._q9 = mul_unpacked_s(dw, 0.0, 0.0, dz, *q6)

    def _rate(self, gx, gy, gz):
        """The gyro rate with the estimated errors taken out, rad/s: ``ω = g − b − s g``
        (the gyro reads ``(1 + s) ω + b`` to first order)."""
        b, sc = self._b, self._s
        return gx - b[0] - sc[0] * gx, gy - b[1] - sc[1] * gy, gz - b[2] - sc[2] * gz

    def _restart_bias_window(self) -> None:
        """Discard the motion-bias window: its sums of ``LP(R_xy)``, ``LP(R_xy diag(ω))``,
        ``y`` and ``|ω|²`` and its time (at rest, after a gap or while held, and after each
        update)."""
        self._win = [0.0] * 14
        self._win_t = 0.0
        self._win_w2 = 0.0

    def _gap_prior_count(self) -> int:
        """Samples the estimate's own gravity and heading count for after a gap."""
        return max(1, int(GAP_PRIOR_TIME / self.dt + 0.5))

    def _gap_restart(self):
        """Start the tilt's re-acquisition after a gap from the estimate's own gravity."""
        af = self._acc_lp.y
        g = math.sqrt(af[0] * af[0] + af[1] * af[1] + af[2] * af[2])
        self._gap_mean = list(rotate_inv_s(self._qa, (0.0, 0.0, g)))
        self._gap_n = self._gap_prior_count()
        self._gap_time = 0.0
        self._gap_hold = (GAP_RESTART_TAUS + GAP_HOLD_TAUS) * self.params.tau_acc

    def _gap_step(self, aix, aiy, aiz, ds):
        """One sample of the re-acquisition: the running mean of ``a_I`` (m/s², frame I),
        handed over to the Butterworth, started in steady state at the mean, after
        ``GAP_RESTART_TAUS · tau_acc``."""
        m = self._gap_mean
        self._gap_n += 1
        k = 1.0 / self._gap_n
        m[0] += k * (aix - m[0])
        m[1] += k * (aiy - m[1])
        m[2] += k * (aiz - m[2])
        self._gap_time += ds
        if self._gap_time >= GAP_RESTART_TAUS * self.params.tau_acc:
            self._gap_n = 0
            self._acc_lp.reset()
            return self._acc_lp.step(m)
        return m

    def _initialise(self, ax, ay, az, mag, adv):
        """Tilt from the first accelerometer sample, heading from the first magnetometer one."""
        an = math.sqrt(ax * ax + ay * ay + az * az)
        if an < 1e-9:
            return
        self._acc_lp.step([ax, ay, az])
        ex, ey, ez = ax / an, ay / an, az / an
        cw = math.sqrt(0.5 * (1.0 + ez)) if ez > -1.0 else 0.0
        if cw > 1e-6:
            self._qa = normalize_s((cw, 0.5 * ey / cw, -0.5 * ex / cw, 0.0))
        else:
            self._qa = (0.0, 1.0, 0.0, 0.0)
        self._qg = (1.0, 0.0, 0.0, 0.0)
        self._q6 = self._qa
        r0, r1, _ = to_matrix_s(self._q6)
        self._rb_lp.step([*r0, *r1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        self._init = True
        self._mag_k = 0.0
        self._mag_k_unknown = False
        if mag is not None:
            self._mag_step(mag[0], mag[1], mag[2], 0.0, 0.0, 0.0, self._dt_c, adv)
        dw, dz = math.cos(0.5 * self._delta), math.sin(0.5 * self._delta)
        self._q9 = mul_unpacked_s(dw, 0.0, 0.0, dz, *self._q6)

    def _mag_step(self, mx, my, mz, gx, gy, gz, dt, adv):
        # dt: the step the gains are for; adv: the time the timers see (class Notes).
        p = self.params
        # A magnetometer slower than the IMU is read out again unchanged until its next
        # conversion (on BROAD 29 % of the rows repeat the one before, a ~200 Hz field at
        # 285.7 Hz; benchmarks/sensor_delay.py): such a row was measured when it first
        # came, so it goes into E' with the orientation of then.
        # A new row was measured mag_delay before the gyro sample it comes with: the
        # orientation of then is q6 ⊗ exp(-ω mag_delay / 2) (the rate of now held; at a
        # duplicate time, adv = 0, the rate read is not used, as by the integration).
        # exp is taken to first order, (1, -ω mag_delay / 2) normalised with the product:
        # the half-angle is at most 0.14 rad (BROAD's peak 1450 °/s over 11 ms), where
        # that turns 0.7 % short, and it spares a sin, a cos and a square root per row
        # (the trig cost 17 % of the compiled run).
        if self._mag_row == (mx, my, mz):
            q6 = self._mag_row_q6
        else:
            self._mag_row = (mx, my, mz)
            q6 = self._q6
            if p.mag_delay > 0.0 and adv > 0.0:
                h = -0.5 * p.mag_delay
                q6 = normalize_s(mul_unpacked_s(*q6, 1.0, h * gx, h * gy, h * gz))
            self._mag_row_q6 = q6
        if self._mag_online is not None:
            cal = self._mag_online_step(mx, my, mz, gx, gy, gz, adv)
            if cal is None:
                return
            mx, my, mz = cal
        ex, ey, ez = rotate_s(q6, (mx, my, mz))
        norm = math.sqrt(ex * ex + ey * ey + ez * ez)
        if norm < 1e-9:
            return
        self._has_mag = True
        dip = math.asin(max(-1.0, min(1.0, ez / norm)))
        self._magcur_lp.set_step(dt)
        cur = self._magcur_lp.step([norm, dip])
        cn, cd = cur[0], cur[1]

        # ---- disturbance detection against the learned reference
        if self._mag_ref_valid:
            undisturbed = (
                abs(cn - self._mag_ref_norm) < p.mag_norm_th * self._mag_ref_norm
                and abs(cd - self._mag_ref_dip) < p.mag_dip_th
            )
        else:
            undisturbed = False
        # Hysteresis: after a disturbance the field must match the reference for
        # mag_min_match_time before it is trusted again. A magnet moving with the sensor
        # sweeps norm and dip through the reference values now and then; a single
        # matching instant is no evidence that the disturbance is over.
        if undisturbed:
            self._mag_match_time += adv
            undisturbed = self._mag_match_time >= p.mag_min_match_time or not self._mag_was_disturbed
        else:
            self._mag_match_time = 0.0
        if undisturbed:
            self._mag_was_disturbed = False
        elif self._mag_ref_valid:
            self._mag_was_disturbed = True
        if undisturbed:
            k = 1.0 - math.exp(-dt / p.mag_ref_tau)
            self._mag_ref_norm += k * (cn - self._mag_ref_norm)
            self._mag_ref_dip += k * (cd - self._mag_ref_dip)
            self._mag_reject_time = max(0.0, self._mag_reject_time - p.mag_rejection_factor * adv)
        else:
            self._mag_reject_time += adv
        # ---- candidate for a new reference: a self-consistent field held while moving
        if not undisturbed:
            if (
                self._mag_cand_norm > 0.0
                and abs(cn - self._mag_cand_norm) < p.mag_norm_th * self._mag_cand_norm
                and abs(cd - self._mag_cand_dip) < p.mag_dip_th
            ):
                k = 1.0 - math.exp(-dt / p.mag_ref_tau)
                self._mag_cand_norm += k * (cn - self._mag_cand_norm)
                self._mag_cand_dip += k * (cd - self._mag_cand_dip)
                # The first reference needs no motion; a replacement does, so that a
                # field carried along with the sensor (an attached magnet seen while
                # still) is not adopted.
                if not self._mag_ref_valid or gx * gx + gy * gy + gz * gz >= p.mag_new_min_gyr**2:
                    self._mag_cand_time += adv
                need = p.mag_new_time if self._mag_ref_valid else p.mag_new_first_time
                if self._mag_cand_time >= need:
                    self._mag_ref_norm = self._mag_cand_norm
                    self._mag_ref_dip = self._mag_cand_dip
                    self._mag_ref_valid = True
                    self._mag_reject_time = 0.0
                    self._mag_cand_norm = -1.0
                    undisturbed = True
            else:
                self._mag_cand_norm, self._mag_cand_dip, self._mag_cand_time = cn, cd, 0.0
        else:
            self._mag_cand_norm = -1.0
        self._mag_undisturbed = undisturbed

        # ---- hard-iron compensation while disturbed
        compensated = False
        if undisturbed or not self._mag_ref_valid:
            self._hi_active = False
        else:
            compensated, ex, ey, ez = self._hard_iron_step(q6, mx, my, mz, ex, ey, ez, dt, adv)
            if compensated:
                self._mag_reject_time = max(0.0, self._mag_reject_time - p.mag_rejection_factor * adv)

        # ---- heading correction, delta* = atan2(m_E,x, m_E,y) puts the field's
        # horizontal part on North (+y in ENU).
        target = math.atan2(ex, ey)
        # A hard-iron-only online calibration (stage 1) ignores the soft iron: for the
        # error model its field is as good as a disturbed one (mag_disturbed_factor).
        rough = self._mag_online is not None and self._mag_online.stage == 1
        if self._mag_n == 0:
            self._delta = target
            self._mag_n = 1
            self._mag_k, self._mag_k_disturbed = 1.0, rough  # covariance hooks
            return
        trusted = undisturbed or compensated or not self._mag_ref_valid
        if trusted:
            k = 1.0 - math.exp(-dt / p.tau_mag)
        elif self._mag_reject_time > p.mag_max_rejection_time:
            k = (1.0 - math.exp(-dt / p.tau_mag)) / p.mag_rejection_factor
        else:
            return
        # Running mean at start-up: converges as 1/n until the low-pass gain takes over.
        self._mag_n += 1
        k = max(k, 1.0 / self._mag_n)
        self._delta = _wrap(self._delta + k * _wrap(target - self._delta))
        self._mag_k, self._mag_k_disturbed = k, not trusted or rough  # covariance hooks

    def _mag_online_step(self, mx, my, mz, gx, gy, gz, adv):
        """Feed the online calibration; the calibrated field, or None to hold heading.

        Until the sensor has first turned (:attr:`OnlineMagCalibration.turned`), the field
        is used as given; from then until the calibration has converged, the heading is
        held on the gyro, and throughout the covariance hook says it is unknown. When the
        estimate changes stage (a first hard-iron solution, then the first full one) and
        with it the calibration (not a first stage 1 of zero hard iron: the field as given),
        the heading restarts from the newly calibrated field (the next sample sets it, then
        the running mean) and so does the disturbance reference.
        """
        cal = self._mag_online
        was, hard, soft = cal.stage, cal.hard, cal.soft
        disturbed = self._mag_ref_valid and not self._mag_undisturbed
        cal.step(mx, my, mz, gx, gy, gz, adv, disturbed)
        if not cal.converged:
            self._mag_k_unknown = True  # covariance hook
            if not cal.turned:
                # Until the sensor has turned, every hard iron fits its readings alike:
                # the field as given is followed, as with the calibration off (on a
                # calibrated sensor its heading; on a raw one no worse than the first
                # sample's).
                return mx, my, mz
            if self._mag_n > 0:
                self._has_mag = True
                return None
            return mx, my, mz
        if cal.stage != was and (cal.hard != hard or cal.soft != soft):
            # (A first stage 1 of zero hard iron is the field as given: nothing restarts.)
            self._mag_n = 0
            self._mag_ref_valid = False
            self._mag_cand_norm = -1.0
            self._mag_was_disturbed = False
            self._hi_active = False
            self._magcur_lp.reset()
        return cal.apply(mx, my, mz)

    def _hard_iron_step(self, q6, mx, my, mz, ex, ey, ez, dt, adv):
        """Track a sensor-fixed field offset h while disturbed; return the compensated field.

        With the reference field ``m_ref = n (0, cos dip, sin dip)`` in ENU and the
        current estimate q9, the sensor should read ``R(q9)ᵀ m_ref``; the difference
        ``h_meas = m - R(q9)ᵀ m_ref`` is low-passed into ``h``. A magnet attached to the
        sensor makes ``h_meas`` constant while the sensor turns, so its spread about
        ``h`` stays small; a field fixed in the world (a magnet near the path) makes
        ``h_meas`` turn with the sensor, the spread grows and nothing is compensated.
        While still, ``h`` also absorbs any heading error, so the compensated field
        agrees with the gyro-propagated heading: no correction, never a wrong one.

        Returns (usable, ex, ey, ez): whether the compensated field passes the norm and
        dip tests against the reference, and that field in the frame E'.
        """
        p = self.params
        n, dip = self._mag_ref_norm, self._mag_ref_dip
        rx, ry, rz = 0.0, n * math.cos(dip), n * math.sin(dip)
        sx, sy, sz = rotate_inv_s(self._q9, (rx, ry, rz))
        hx, hy, hz = mx - sx, my - sy, mz - sz
        if not self._hi_active:
            self._hi_active = True
            self._hi = [hx, hy, hz]
            self._hi_var = (p.mag_hard_iron_th * n) ** 2 * 4.0
            self._hi_time = 0.0
            return False, ex, ey, ez
        h = self._hi
        k = 1.0 - math.exp(-dt / p.mag_hard_iron_tau)
        h[0] += k * (hx - h[0])
        h[1] += k * (hy - h[1])
        h[2] += k * (hz - h[2])
        dx, dy, dz = hx - h[0], hy - h[1], hz - h[2]
        kv = 1.0 - math.exp(-dt / p.mag_hard_iron_spread_tau)
        self._hi_var += kv * (dx * dx + dy * dy + dz * dz - self._hi_var)
        self._hi_time += adv
        if self._hi_time < p.mag_hard_iron_min_time or self._hi_var > (p.mag_hard_iron_th * n) ** 2:
            return False, ex, ey, ez
        cx, cy, cz = rotate_s(q6, (mx - h[0], my - h[1], mz - h[2]))
        cn = math.sqrt(cx * cx + cy * cy + cz * cz)
        if cn < 1e-9:
            return False, ex, ey, ez
        cd = math.asin(max(-1.0, min(1.0, cz / cn)))
        ok = abs(cn - n) < p.mag_norm_th * n and abs(cd - dip) < p.mag_dip_th
        return ok, cx, cy, cz

    @property
    def hard_iron(self) -> np.ndarray:
        """Sensor-fixed field offset being compensated during a disturbance, µT, (3,); zeros when none."""
        return np.array(self._hi if self._hi_active else [0.0, 0.0, 0.0])

    def _kf_update3(self, y0, y1, y2, r):
        """Kalman update with a direct observation of the bias, ``y = b + v``, ``v ~ N(0, r I)``."""
        P, b, sc = self._P, self._b, self._s
        # S = P_bb + r I; K = P[:, :3] S^-1 (6x3); x += K (y - b); P -= K P[:3, :]
        si = _inv3([P[0] + r, P[1], P[2], P[6], P[7] + r, P[8], P[12], P[13], P[14] + r])
        e0, e1, e2 = y0 - b[0], y1 - b[1], y2 - b[2]
        k = [0.0] * 18
        for i in range(6):
            p0, p1, p2 = P[6 * i], P[6 * i + 1], P[6 * i + 2]
            k0 = p0 * si[0] + p1 * si[3] + p2 * si[6]
            k1 = p0 * si[1] + p1 * si[4] + p2 * si[7]
            k2 = p0 * si[2] + p1 * si[5] + p2 * si[8]
            k[3 * i], k[3 * i + 1], k[3 * i + 2] = k0, k1, k2
            d = k0 * e0 + k1 * e1 + k2 * e2
            if i < 3:
                b[i] += d
            else:
                sc[i - 3] += d
        top = P[:18]  # P[:3, :] before the update
        for i in range(6):
            k0, k1, k2 = k[3 * i], k[3 * i + 1], k[3 * i + 2]
            for j in range(i, 6):
                P[6 * i + j] -= k0 * top[j] + k1 * top[6 + j] + k2 * top[12 + j]
        _mirror_upper6(P)

    def _kf_update2(self, h0, h1, y0, y1, r):
        """Kalman update with ``y = H x + v``, ``H`` 2x6 (rows ``h0``, ``h1``), ``v ~ N(0, r I)``."""
        P, b, sc = self._P, self._b, self._s
        # PHᵀ (6x2): columns a, c
        a = [sum(P[6 * i + j] * h0[j] for j in range(6)) for i in range(6)]
        c = [sum(P[6 * i + j] * h1[j] for j in range(6)) for i in range(6)]
        # S = H P Hᵀ + r I (2x2)
        s00 = sum(h0[j] * a[j] for j in range(6)) + r
        s01 = sum(h0[j] * c[j] for j in range(6))
        s11 = sum(h1[j] * c[j] for j in range(6)) + r
        det = s00 * s11 - s01 * s01
        if det <= 0.0:
            return
        i00, i01, i11 = s11 / det, -s01 / det, s00 / det
        x = (b[0], b[1], b[2], sc[0], sc[1], sc[2])
        e0 = y0 - sum(h0[j] * x[j] for j in range(6))
        e1 = y1 - sum(h1[j] * x[j] for j in range(6))
        for i in range(6):
            # K = PHᵀ S^-1 (6x2); x += K e; P -= K (H P) = K PHᵀᵀ (upper triangle, mirrored)
            k0, k1 = a[i] * i00 + c[i] * i01, a[i] * i01 + c[i] * i11
            d = k0 * e0 + k1 * e1
            if i < 3:
                b[i] += d
            else:
                sc[i - 3] += d
            for j in range(i, 6):
                P[6 * i + j] -= k0 * a[j] + k1 * c[j]
        _mirror_upper6(P)

    def _clip_bias(self):
        """Bound the bias and scale estimates and cap their variances at
        ``bias_sigma_init**2`` and ``gyro_scale_sigma**2``."""
        p = self.params
        b, sc, P = self._b, self._s, self._P
        c, cs = p.bias_clip, p.gyro_scale_clip
        for i in range(3):
            if b[i] > c:
                b[i] = c
            elif b[i] < -c:
                b[i] = -c
            if sc[i] > cs:
                sc[i] = cs
            elif sc[i] < -cs:
                sc[i] = -cs
        cap, caps = p.bias_sigma_init**2, p.gyro_scale_sigma**2
        d = [1.0] * 6
        capped = False
        for i in range(6):
            v, m = P[7 * i], cap if i < 3 else caps
            if v > m:
                # Congruence D P D with a diagonal D keeps P symmetric positive definite.
                d[i] = math.sqrt(m / v)
                capped = True
        if capped:
            for i in range(6):
                for j in range(6):
                    P[6 * i + j] *= d[i] * d[j]


def _mirror_upper6(P):
    """Copy the upper triangle of the row-major 6x6 ``P`` onto its lower one (the Kalman
    updates compute the upper triangle only)."""
    for i in range(6):
        for j in range(i):
            P[6 * i + j] = P[6 * j + i]


def _inv3(m):
    a, b, c, d, e, f, g, h, i = m
    A, B, C = e * i - f * h, -(d * i - f * g), d * h - e * g
    det = a * A + b * B + c * C
    inv = 1.0 / det
    return [
        A * inv,
        -(b * i - c * h) * inv,
        (b * f - c * e) * inv,
        B * inv,
        (a * i - c * g) * inv,
        -(a * f - c * d) * inv,
        C * inv,
        -(a * h - b * g) * inv,
        (a * e - b * d) * inv,
    ]


__all__ = ["RobustFilter", "RobustParams"]
