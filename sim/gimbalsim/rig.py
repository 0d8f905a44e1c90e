"""A simulated pan-tilt rig: a handheld base, servos that really move the camera, and truth.

The pieces:

- :class:`HandheldMotion`: the base's scripted motion (an operator holding the rig still,
  then walking with it): slow yaw sweeps, roll/pitch sway, walking jitter and the vertical
  bob of the steps. It gives the true orientation ``q_WB(t)``, body angular rate and world
  linear acceleration at any time, deterministically from a seed.
- :class:`RigTruth`: the camera's true pointing, from the base's true orientation and the
  servos' *true* horn angles (read from the Dynamixel simulator's servo state, converted
  back through the rig's servo directions and offsets), and the true IMU signals of the
  base (gyro, specific force, magnetic field, in the IMU's mounted sensor frame).
- :class:`PointingErrorMeter`: angle between the true camera forward axis and the
  commanded world direction, accumulated after a warm-up.
- :class:`MotionImuSource` and :class:`SimServoJoints`: in-process stand-ins for the
  serial IMU and the servo bus, stepping on an injected clock, for fast deterministic
  loop tests (the demo uses the real pty simulators instead).

World frame ENU; the magnetic field is a typical mid-latitude field (49 µT, dip 64°
down, pointing North).
"""

from __future__ import annotations

import math
import os
import struct
import subprocess

import numpy as np

from gimbalkit import quat
from gimbalkit.control.kinematics import vector_angle
from gimbalkit.devices.sample import Sample
from gimbalkit.devices.sink import JointLimits, JointSink
from gimbalkit.devices.source import Source

GRAVITY = 9.81
#: Earth field in ENU, µT: 49 µT total, 64° dip below the horizon, toward North.
EARTH_FIELD = (0.0, 49.0 * math.cos(math.radians(64.0)), -49.0 * math.sin(math.radians(64.0)))

SCENARIOS = ("handheld", "zenith-wrap")


def _smoothstep(x: float) -> float:
    x = min(1.0, max(0.0, x))
    return x * x * x * (x * (6.0 * x - 15.0) + 10.0)


class HandheldMotion:
    """Scripted motion of a handheld rig's base.

    Parameters
    ----------
    seed : int
        Seeds the phases and small frequency spreads of the motion components.
    rest : float
        Seconds held still at the start (the filter settles and learns gyro bias).
    ramp : float
        Seconds over which the motion fades in after the rest.
    heading : float
        Initial heading of the base's forward axis, rad from East (CCW).
    yaw_amplitude, yaw_period : float
        The operator's slow look-around sweep, rad and s.
    sway : float
        Roll/pitch sway amplitude, rad (two incommensurate components each).
    jitter : float
        Walking jitter amplitude, rad, at the step frequency and its harmonics.
    step_hz : float
        Step frequency, Hz.
    bob : float
        Vertical bob of the steps, m/s² peak.
    scale : float
        Multiplies every amplitude (0 = still).
    """

    def __init__(
        self,
        seed: int = 1,
        rest: float = 2.0,
        ramp: float = 1.0,
        heading: float = math.radians(30.0),
        yaw_amplitude: float = math.radians(35.0),
        yaw_period: float = 12.0,
        sway: float = math.radians(6.0),
        jitter: float = math.radians(1.2),
        step_hz: float = 1.8,
        bob: float = 1.2,
        scale: float = 1.0,
    ):
        rng = np.random.default_rng(seed)
        self.rest, self.ramp, self.heading = float(rest), float(ramp), float(heading)
        s = float(scale)
        f_step = step_hz * (1.0 + 0.05 * rng.uniform(-1, 1))
        ph = rng.uniform(0, 2 * math.pi, size=16)
        # (amplitude rad, frequency Hz, phase) per axis: yaw, pitch, roll.
        self._yaw = [
            (s * yaw_amplitude, 1.0 / yaw_period, ph[0]),
            (s * 0.3 * yaw_amplitude, 2.3 / yaw_period, ph[1]),
            (s * 0.5 * jitter, f_step / 2.0, ph[2]),
        ]
        self._pitch = [
            (s * sway, 0.31, ph[3]),
            (s * 0.5 * sway, 0.77, ph[4]),
            (s * jitter, f_step, ph[5]),
            (s * 0.4 * jitter, 2 * f_step, ph[6]),
        ]
        self._roll = [
            (s * sway, 0.23, ph[7]),
            (s * 0.6 * sway, 0.59, ph[8]),
            (s * jitter, f_step / 2.0, ph[9]),
            (s * 0.5 * jitter, 1.5 * f_step, ph[10]),
        ]
        self._bob = [(s * bob, f_step, ph[11]), (s * 0.3 * bob, 2 * f_step, ph[12])]
        self._sideways = [(s * 0.4 * bob, f_step / 2.0, ph[13])]

    def _env(self, t: float) -> tuple[float, float]:
        """Fade-in envelope and its time derivative."""
        if self.ramp <= 0:
            return float(t >= self.rest), 0.0
        x = (t - self.rest) / self.ramp
        if x <= 0.0 or x >= 1.0:
            return (0.0 if x <= 0.0 else 1.0), 0.0
        return _smoothstep(x), 30.0 * x * x * (x - 1.0) * (x - 1.0) / self.ramp

    @staticmethod
    def _sum(comps, t: float) -> tuple[float, float]:
        """Sum of components and its derivative; each starts at 0 when the rest ends."""
        v = dv = 0.0
        for a, f, p in comps:
            w = 2.0 * math.pi * f
            v += a * (math.sin(w * t + p) - math.sin(p))
            dv += a * w * math.cos(w * t + p)
        return v, dv

    def angles(self, t: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """ZYX angles (yaw, pitch, roll) of the base at t, rad, and their rates, rad/s.

        Only used to build the motion (the truth is the quaternion and body rate)."""
        e, de = self._env(t)
        tt = max(0.0, t - self.rest)
        out, rates = [], []
        for comps in (self._yaw, self._pitch, self._roll):
            v, dv = self._sum(comps, tt)
            out.append(e * v)
            rates.append(de * v + e * dv)
        out[0] += self.heading
        return tuple(out), tuple(rates)

    def state(self, t: float):
        """(q_WB, body rate rad/s, world linear acceleration m/s²) at t, as float tuples.

        ``q_WB = Rz(yaw) Ry(pitch) Rx(roll)`` (intrinsic ZYX); the body rate follows from
        the Euler-rate kinematics of that sequence,
        ``ω_b = (φ' - ψ' sinθ, θ' cosφ + ψ' cosθ sinφ, -θ' sinφ + ψ' cosθ cosφ)``.
        """
        (yaw, pitch, roll), (dyaw, dpitch, droll) = self.angles(t)
        q = quat.mul_s(
            quat.mul_s(
                quat.from_axis_angle_s((0.0, 0.0, 1.0), yaw), quat.from_axis_angle_s((0.0, 1.0, 0.0), pitch)
            ),
            quat.from_axis_angle_s((1.0, 0.0, 0.0), roll),
        )
        sp, cp = math.sin(pitch), math.cos(pitch)
        sr, cr = math.sin(roll), math.cos(roll)
        w = (droll - dyaw * sp, dpitch * cr + dyaw * cp * sr, -dpitch * sr + dyaw * cp * cr)
        return q, w, self._linear(t)

    def _linear(self, t: float) -> tuple:
        e, _ = self._env(t)
        tt = max(0.0, t - self.rest)
        # Zero-mean oscillations (no offset term): a constant acceleration would be a real,
        # ever-faster translation, which no filter can tell from a tilt.
        side = sum(a * math.sin(2 * math.pi * f * tt + p) for a, f, p in self._sideways)
        bob = sum(a * math.sin(2 * math.pi * f * tt + p) for a, f, p in self._bob)
        return (0.0, e * side, e * bob)

    def orientation(self, t: float) -> np.ndarray:
        """True base-to-ENU orientation ``q_WB`` at time t (s), shape (4,)."""
        return np.array(self.state(t)[0])

    def angular_velocity(self, t: float) -> np.ndarray:
        """True angular rate in the base frame, rad/s, shape (3,)."""
        return np.array(self.state(t)[1])

    def acceleration(self, t: float) -> np.ndarray:
        """True linear acceleration of the IMU's position, world frame, m/s², shape (3,)."""
        return np.array(self._linear(t))


class RigTruth:
    """The simulator's truth about a rig: base pose, camera pointing, IMU signals.

    Parameters
    ----------
    rig : gimbalkit.control.kinematics.RigModel
        The *true* geometry (mounting, servo directions and offsets).
    motion : HandheldMotion
        The base's motion; times are seconds since ``t0``.
    servo_angles : callable () -> (float, float)
        True horn angles (pan servo, tilt servo), rad, e.g. read from the Dynamixel
        simulator's ``servo(id).position_rad``.
    t0 : float
        Clock time at which the motion's time 0 falls.
    """

    def __init__(self, rig, motion, servo_angles, t0: float = 0.0):
        self.rig = rig
        self.motion = motion
        self.servo_angles = servo_angles
        self.t0 = float(t0)

    def base(self, t: float) -> tuple:
        """``q_WB`` at clock time t, 4-tuple."""
        return self.motion.state(t - self.t0)[0]

    def joints(self) -> tuple[float, float]:
        """True rig joints (pan, tilt), rad, from the servos' true horn angles."""
        sp, stl = self.servo_angles()
        return self.rig.to_joints(sp, stl)

    def camera_forward(self, t: float) -> tuple:
        """True camera forward axis in ENU at clock time t, 3-tuple."""
        pan, tilt = self.joints()
        return quat.rotate_s(self.base(t), self.rig.forward_in_base(pan, tilt))

    def imu(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ideal (gyr rad/s, acc m/s², mag µT) of the base-mounted IMU, sensor frame."""
        q_wb, w_b, a_w = self.motion.state(t - self.t0)
        q_bs = self.rig.mount
        q_sw = quat.conj_s(quat.mul_s(q_wb, q_bs))
        gyr = quat.rotate_inv_s(q_bs, w_b)
        acc = quat.rotate_s(q_sw, (a_w[0], a_w[1], a_w[2] + GRAVITY))
        mag = quat.rotate_s(q_sw, EARTH_FIELD)
        return np.array(gyr), np.array(acc), np.array(mag)

    def sensor_orientation(self, t: float) -> np.ndarray:
        """True ``q_WS`` of the IMU at clock time t, shape (4,)."""
        return np.array(quat.mul_s(self.base(t), self.rig.mount))


class PointingErrorMeter:
    """Pointing error of the camera vs the commanded world direction, from truth.

    The loop commands directions in the *estimated* world frame. With a 6-axis IMU that
    frame's heading is arbitrary (set at start-up), so at the end of the warm-up the meter
    takes the heading offset between the estimated and the true frame (yaw only: tilt is
    observable and any tilt error counts) and holds it; drift after that counts as error.

    Parameters
    ----------
    truth : RigTruth
    warmup : float
        Seconds after ``t_start`` before errors are accumulated.
    t_start : float
        Clock time of the run's start.
    reference : callable (t) -> direction, optional
        What to measure against (default: each cycle's commanded direction).
    """

    def __init__(self, truth: RigTruth, warmup: float = 2.0, t_start: float = 0.0, reference=None):
        self.truth = truth
        #: Optional callable t -> world direction (estimated frame) to measure against
        #: instead of the controller's commanded direction (e.g. a moving target's true
        #: path: a latency-compensated command leads it by design).
        self.reference = reference
        self.warmup = float(warmup)
        self.t_start = float(t_start)
        self.align: tuple[float, float, float, float] | None = None
        self.align_yaw = 0.0
        self.errors: list[float] = []
        self.times: list[float] = []
        self.all_times: list[float] = []
        self.all_errors: list[float] = []
        #: Signed (azimuth·cos(elevation), elevation) error components, deg, after warm-up.
        self.components: list[tuple[float, float]] = []
        self.last = math.nan

    def _yaw_align(self, t: float, q_est_ws) -> tuple:
        q_true = quat.mul_s(self.truth.base(t), self.truth.rig.mount)
        d = quat.mul_s(q_true, quat.conj_s(tuple(float(c) for c in q_est_ws)))
        f = quat.rotate_s(d, (1.0, 0.0, 0.0))
        self.align_yaw = math.atan2(f[1], f[0])
        return quat.from_axis_angle_s((0.0, 0.0, 1.0), self.align_yaw)

    def __call__(self, loop, t: float, out) -> None:
        """Loop observer: measure the error at cycle time t."""
        if out is None or loop.q is None:
            return
        if self.align is None and t - self.t_start >= self.warmup:
            self.align = self._yaw_align(t, loop.q)
        align = self.align if self.align is not None else self._yaw_align(t, loop.q)
        ref = out.commanded if self.reference is None else self.reference(t)
        cmd = quat.rotate_s(align, tuple(ref))
        cam = self.truth.camera_forward(t)
        err = math.degrees(vector_angle(cam, cmd))
        self.last = err
        self.all_times.append(t - self.t_start)
        self.all_errors.append(err)
        if self.align is not None:
            self.errors.append(err)
            self.times.append(t - self.t_start)
            self.components.append(_error_components(cam, cmd))
        loop.status_fields["err"] = f"{err:5.2f}°"

    def summary(self) -> dict:
        """RMS and max error after the warm-up, degrees, and the heading alignment used."""
        if not self.errors:
            return {
                "pointing_error_rms_deg": None,
                "pointing_error_max_deg": None,
                "pointing_error_p95_deg": None,
                "vibration_range_deg": None,
                "pointing_samples": 0,
            }
        e = np.asarray(self.errors)
        return {
            "pointing_error_rms_deg": float(np.sqrt(np.mean(e * e))),
            "pointing_error_max_deg": float(e.max()),
            "pointing_error_p95_deg": float(np.percentile(e, 95)),
            "vibration_range_deg": vibration_range(self.components),
            "pointing_samples": int(e.size),
            "heading_alignment_deg": math.degrees(self.align_yaw),
        }


def _error_components(cam, cmd) -> tuple[float, float]:
    """Signed pointing error of the camera axis vs the commanded one, deg: (azimuth error
    times cos(elevation), elevation error)."""
    az_c, el_c = math.atan2(cam[1], cam[0]), math.atan2(cam[2], math.hypot(cam[0], cam[1]))
    az_d, el_d = math.atan2(cmd[1], cmd[0]), math.atan2(cmd[2], math.hypot(cmd[0], cmd[1]))
    return (
        math.degrees(math.remainder(az_c - az_d, 2 * math.pi) * math.cos(el_d)),
        math.degrees(el_c - el_d),
    )


def vibration_range(components) -> float | None:
    """Angular vibration range, deg: the ± half of the peak-to-peak signed residual
    pointing error, the larger of its two axes (how gimbal makers quote stabilisation).

    Parameters
    ----------
    components : sequence of (float, float)
        Signed (cross-elevation, elevation) errors, deg.
    """
    if not len(components):
        return None
    c = np.asarray(components, dtype=np.float64)
    return float(np.max((c.max(axis=0) - c.min(axis=0)) / 2.0))


class MotionImuSource(Source):
    """An in-process IMU source sampling :class:`RigTruth` on an injected clock.

    Parameters
    ----------
    truth : RigTruth
    clock : object with ``now()``
    rate : float
        Sample rate, Hz.
    gyro_bias : sequence of 3 floats
        Constant gyro bias, rad/s.
    gyro_noise, acc_noise, mag_noise : float
        White-noise standard deviation per sample (rad/s, m/s², µT).
    with_mag : bool
        Provide the magnetometer.
    seed : int
    """

    def __init__(
        self,
        truth: RigTruth,
        clock,
        rate: float = 200.0,
        gyro_bias=(0.0, 0.0, 0.0),
        gyro_noise: float = 0.0,
        acc_noise: float = 0.0,
        mag_noise: float = 0.0,
        with_mag: bool = False,
        seed: int = 0,
    ):
        super().__init__()
        self.truth, self.clock, self.rate = truth, clock, float(rate)
        self.gyro_bias = np.asarray(gyro_bias, dtype=np.float64)
        self.noise = (gyro_noise, acc_noise, mag_noise)
        self.with_mag = with_mag
        self._rng = np.random.default_rng(seed)
        self._next = 0.0  # set by open()
        self._seq = 0
        #: Set True to stop producing samples (a stalled or unplugged IMU).
        self.paused = False

    def open(self) -> MotionImuSource:
        self.info.chip = "simulated"
        self.info.rate_hz = self.rate
        self._next = self.clock.now()
        return self

    def close(self) -> None:
        pass

    def read(self, timeout=None) -> list[Sample]:
        now = self.clock.now()
        out = []
        while self._next <= now + 1e-12:
            t = self._next
            self._next += 1.0 / self.rate
            if self.paused:
                continue
            gyr, acc, mag = self.truth.imu(t)
            gn, an, mn = self.noise
            gyr = gyr + self.gyro_bias + (gn * self._rng.standard_normal(3) if gn else 0.0)
            acc = acc + (an * self._rng.standard_normal(3) if an else 0.0)
            m = (mag + (mn * self._rng.standard_normal(3) if mn else 0.0)) if self.with_mag else None
            out.append(Sample(t=t, gyr=gyr, acc=acc, mag=m, seq=self._seq))
            self._seq += 1
        self.counters.frames += len(out)
        return out


class SimServoJoints(JointSink):
    """In-process joints over :class:`gimbalsim.dynamixel_sim.SimServo` objects.

    Writes Goal Position and Torque Enable straight into the servos' control tables (no
    bus), so a loop test steps deterministically on an injected clock. Positions are servo
    radians relative to the centre tick, as :attr:`SimServo.position_rad` reports them.

    Parameters
    ----------
    servos : sequence of SimServo
        (pan, tilt).
    limits : sequence of JointLimits
    safe : {"hold", "torque-off"}
    fail : callable () -> bool, optional
        Returns True to make the next write raise ``OSError`` (an injected bus fault).
    """

    names = ("pan", "tilt")

    def __init__(self, servos, limits, safe: str = "torque-off", fail=None):
        self.servos = list(servos)
        self.limits = tuple(limits)
        self.safe = safe
        self.fail = fail
        self.writes = 0
        self.safe_calls = 0

    def _ticks(self, servo, rad: float) -> int:
        m = servo.model
        centre = (m.position_range[1] + 1) / 2
        return int(round(centre + rad * m.ticks_per_rev / (2 * math.pi)))

    def open(self) -> SimServoJoints:
        for s in self.servos:
            if s.model.protocol == 2.0 and abs(self.limits[0].upper - self.limits[0].lower) > 2 * math.pi:
                s.set("operating_mode", 4)  # extended position for multi-turn pan
            s.set("torque_enable", 1)
        return self

    def write(self, positions_rad) -> None:
        pos = self.check_limits(positions_rad)
        if self.fail is not None and self.fail():
            raise OSError(110, "simulated bus timeout")
        for s, p in zip(self.servos, pos):
            s.advance()
            s.set("goal_position", self._ticks(s, float(p)))
        self.writes += 1

    def read(self) -> np.ndarray:
        return np.array([s.position_rad for s in self.servos])

    def safe_state(self) -> None:
        self.safe_calls += 1
        for s in self.servos:
            s.advance()
            if self.safe == "torque-off":
                s.set("torque_enable", 0)
            else:
                s.set("goal_position", round(s.position))

    def close(self) -> None:
        self.safe_state()


class PayloadCoupling:
    """The camera's reaction on the pan and tilt servos of a moving base, from truth.

    The payload (mass ``m``, centre of mass ``r`` along the camera's forward axis from the
    joints' intersection) feels gravity and the base's linear acceleration, a torque
    ``(r × m (g − a))·axis`` about each joint axis, and resists the base's angular
    acceleration ``α`` about that axis with its inertia (the servo sees ``−J α``). Both
    come back in servo coordinates (the rig's servo directions applied), as
    :attr:`gimbalsim.dynamixel_sim.SimServo.load` and the hobby servo models take them.

    Parameters
    ----------
    truth : RigTruth
    payload : gimbalsim.actuators.Payload
    servo_angles : callable () -> (float, float)
        The servos' horn angles, rad, read without advancing any model.
    period : float
        The torques are re-evaluated every ``period`` s (held in between); the base's
        angular acceleration is the difference of its rate over one period.
    """

    def __init__(self, truth: RigTruth, payload, servo_angles, period: float = 2e-3):
        self.truth, self.payload, self.servo_angles = truth, payload, servo_angles
        self.period = float(period)
        self._t: float | None = None
        self._w: tuple | None = None
        self._out = ((0.0, 0.0), (0.0, 0.0))

    def _compute(self, t: float):
        if self._t is not None and 0.0 <= t - self._t < self.period:
            return self._out
        rig, m = self.truth.rig, self.payload
        tm = t - self.truth.t0
        q_wb, w, a_w = self.truth.motion.state(tm)
        if self._w is None or self._t is None or t <= self._t:
            alpha = (0.0, 0.0, 0.0)
        else:
            alpha = tuple((b - a) / (t - self._t) for a, b in zip(self._w, w))
        self._w = w
        pan, tilt = rig.to_joints(*self.servo_angles())
        f = quat.rotate_inv_s(q_wb, (-a_w[0], -a_w[1], -GRAVITY - a_w[2]))
        f = (m.mass * f[0], m.mass * f[1], m.mass * f[2])
        c = rig.forward_in_base(pan, tilt)
        c = (m.offset * c[0], m.offset * c[1], m.offset * c[2])
        tau = (c[1] * f[2] - c[2] * f[1], c[2] * f[0] - c[0] * f[2], c[0] * f[1] - c[1] * f[0])
        # Pan about the base's z; tilt about the panned -y (kinematics.RigModel).
        tilt_axis = (math.sin(pan), -math.cos(pan), 0.0)
        out_pan = (tau[2], alpha[2])
        out_tilt = (
            sum(a * b for a, b in zip(tau, tilt_axis)),
            sum(a * b for a, b in zip(alpha, tilt_axis)),
        )
        dp, dt = rig.pan_servo.direction, rig.tilt_servo.direction
        self._t = t
        self._out = ((dp * out_pan[0], dp * out_pan[1]), (dt * out_tilt[0], dt * out_tilt[1]))
        return self._out

    def pan(self, t: float) -> tuple[float, float]:
        """(torque N·m, base angular acceleration rad/s²) about the pan servo at clock t."""
        return self._compute(t)[0]

    def tilt(self, t: float) -> tuple[float, float]:
        """(torque N·m, base angular acceleration rad/s²) about the tilt servo at clock t."""
        return self._compute(t)[1]


class ZenithSweep:
    """Scripted target for the zenith/wrap scenario (a :class:`~gimbalkit.control.modes.Mode`).

    Phase 1 (``hold`` s): point *behind* the base (world azimuth = the base's first heading
    + 180°), low above the horizon; the handheld yaw sweep then carries pan back and forth
    across ±180°, the wrap-around of the pan angle. Phase 2 (``rise`` s): the target climbs
    along a great circle over the zenith and down the other side to ``over`` (a
    great-circle angle above the starting horizon: 150° = 30° elevation on the far side),
    pauses, and comes back the same way; then repeats.

    Parameters
    ----------
    t_start : float
        Clock time the script starts.
    hold, rise, pause : float
        Phase durations, s.
    elevation0, over : float
        Start and turning great-circle angles, rad.
    """

    name = "zenith-sweep"

    def __init__(
        self,
        t_start: float = 0.0,
        hold: float = 6.0,
        rise: float = 6.0,
        pause: float = 1.0,
        elevation0: float = math.radians(10.0),
        over: float = math.radians(150.0),
    ):
        self.t_start, self.hold, self.rise, self.pause = t_start, hold, rise, pause
        self.elevation0, self.over = elevation0, over
        self.az0: float | None = None

    def reset(self) -> None:
        self.az0 = None

    def angle(self, t: float) -> float:
        """Great-circle angle above the starting horizon at clock time t, rad."""
        tt = t - self.t_start
        if tt < self.hold:
            return self.elevation0
        cycle = 2 * self.rise + 2 * self.pause
        u = (tt - self.hold) % cycle
        span = self.over - self.elevation0
        if u < self.rise:
            f = 0.5 - 0.5 * math.cos(math.pi * u / self.rise)
        elif u < self.rise + self.pause:
            f = 1.0
        elif u < 2 * self.rise + self.pause:
            f = 0.5 + 0.5 * math.cos(math.pi * (u - self.rise - self.pause) / self.rise)
        else:
            f = 0.0
        return self.elevation0 + f * span

    def target(self, t: float, q_world_base) -> tuple:
        from gimbalkit.control.targets import heading_of

        if self.az0 is None:
            self.az0 = heading_of(q_world_base) + math.pi
        az = self.az0
        b = self.angle(t)
        c = math.cos(b)
        return (c * math.cos(az), c * math.sin(az), math.sin(b))


class EulerBaselineController:
    """The naive baseline: servo angles straight from Euler angles of the base orientation.

    ``pan = target azimuth - base yaw`` and ``tilt = target elevation - base nose-up
    pitch`` (ZYX Euler of ``q_WB``), wrapped and clamped into the joint limits; the base's
    roll is ignored and there is no slerp. This is what many hobby gimbal scripts do; it is
    exact only when the base is level, and it couples roll into the pointing as soon as
    the camera is panned away from the base's forward axis. Same interface as
    :class:`~gimbalkit.control.modes.PointingController`.

    Parameters
    ----------
    rig : RigModel
    mode : a Mode (its target direction is used)
    """

    def __init__(self, rig, mode):
        self.rig = rig
        self.mode = mode
        self.joints = (0.0, 0.0)

    def reset(self, joints=(0.0, 0.0)) -> None:
        self.mode.reset()
        self.joints = tuple(joints)

    def step(self, t: float, dt: float, q_world_sensor):
        import warnings

        from gimbalkit.control.kinematics import IKResult
        from gimbalkit.control.modes import ControlOutput

        q_wb = np.asarray(self.rig.base_in_world(tuple(q_world_sensor)))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # gimbal-lock warnings: the baseline's problem
            yaw, pitch, _roll = quat.to_euler(q_wb, "ZYX")
        d = self.mode.target(t, q_wb)
        az = math.atan2(d[1], d[0])
        el = math.atan2(d[2], math.hypot(d[0], d[1]))
        # ZYX pitch is about +y: positive pitch tips the nose *down*, so nose-up = -pitch.
        pan = math.remainder(az - yaw, 2 * math.pi)
        tilt = el + pitch
        pan_c = self.rig.pan_range.clamp(pan)
        tilt_c = self.rig.tilt_range.clamp(tilt)
        self.joints = (pan_c, tilt_c)
        ik = IKResult(pan_c, tilt_c, clamped=(pan_c != pan or tilt_c != tilt))
        return ControlOutput(pan_c, tilt_c, self.rig.to_servo(pan_c, tilt_c), d, d, ik)


class Scenario:
    """A demo scenario: the rig's true geometry, the base's motion and the target script.

    Attributes
    ----------
    name : str
    rig : RigModel
    motion : HandheldMotion
    description : str
    """

    def __init__(self, name, rig, motion, make_mode, description):
        self.name, self.rig, self.motion = name, rig, motion
        self._make_mode = make_mode
        self.description = description

    def mode(self, t_start: float):
        """The control mode (target script) for a run starting at clock time t_start."""
        return self._make_mode(t_start)


def build_scenario(name: str = "handheld", seed: int = 1) -> Scenario:
    """The named demo scenario (see :data:`SCENARIOS`).

    ``handheld``: stabilise, heading-lock, level, straight ahead of the base's first
    heading; pan ±170°, tilt ±80°.
    ``zenith-wrap``: :class:`ZenithSweep` (base nearly level, turning on the spot) with the
    pan servo mounted so that its centre
    points backwards (pan joint range 5°..355°, zero offset -180°, so the target behind
    the base sits mid-travel and the pan angle crosses ±180° there), tilt -30°..170° so
    the camera can go over the top.
    """
    from gimbalkit.control.kinematics import JointRange, RigModel, ServoMap
    from gimbalkit.control.modes import Stabilise

    d = math.radians
    # The IMU is mounted turned 90° about the base's up axis (its x axis points to the
    # base's left), so the mounting quaternion is exercised in every demo.
    mount = quat.from_axis_angle([0.0, 0.0, 1.0], d(90.0))
    if name == "handheld":
        rig = RigModel(
            mount=mount, pan_range=JointRange(d(-170), d(170)), tilt_range=JointRange(d(-80), d(80))
        )
        return Scenario(
            name,
            rig,
            HandheldMotion(seed=seed),
            lambda t0: Stabilise(elevation=0.0, heading="lock"),
            "handheld base (yaw sweeps, sway, walking jitter); hold a level world direction, heading-lock",
        )
    if name == "zenith-wrap":
        # Hold cone 6°: the target passes up to ~2° from the pan axis (sway + filter tilt
        # error); inside the cone pan is held, so the camera goes over the top instead of
        # swinging pan 180° in a fraction of a second (the keyhole).
        rig = RigModel(
            mount=mount,
            pan_range=JointRange(d(5), d(355)),
            tilt_range=JointRange(d(-30), d(170)),
            singular=d(6.0),
            pan_servo=ServoMap(1, -math.pi),
        )
        # The operator turns on the spot (yaw sweeps carry pan across ±180°) but holds the
        # rig nearly level: a target passing over the world zenith then passes within ~1.5°
        # of the pan axis, inside the hold cone. (With ±6° sway it would pass up to 6° from
        # it: the keyhole every two-axis gimbal has, where pan must swing 180° quickly.)
        return Scenario(
            name,
            rig,
            HandheldMotion(seed=seed, sway=math.radians(0.8), jitter=math.radians(0.3), bob=0.5),
            lambda t0: ZenithSweep(t_start=t0),
            "target behind the base (pan crosses ±180°), then over the zenith "
            "and down the far side, and back",
        )
    raise ValueError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}")


def _serve_serial_imu(scenario: str, seed: int, rate_hz: int, noise: bool) -> int:
    """Child body of :class:`SerialImuProcess`: prints ``PORT T_START RATE``, streams until
    stdin closes (or SIGTERM).

    The base holds its rest pose (motion time 0) until a line ``start T`` arrives on stdin:
    motion time 0 is then the monotonic time T (shared by both processes), so the parent
    starts the script when its loop starts, whatever the start-up took.
    """
    import signal
    import sys

    from gimbalsim.serial_imu import SerialIMUSimulator, TrueState

    scen = build_scenario(scenario, seed=seed)
    truth = RigTruth(scen.rig, scen.motion, lambda: (0.0, 0.0))
    origin = [math.inf]  # motion time 0, in the simulator's time since its start

    def state(t_rel: float) -> TrueState:
        tm = max(0.0, t_rel - origin[0])
        gyr, acc, mag = truth.imu(tm)  # truth.t0 = 0: tm is motion time
        return TrueState(gyr, acc, mag, truth.sensor_orientation(tm))

    sim = SerialIMUSimulator(rate_hz=rate_hz, motion=state, with_mag=False, noise=noise, seed=seed)
    signal.signal(signal.SIGTERM, lambda *_: sys.stdin.close())
    _device_priority()
    sim.start()
    try:
        # SerialIMUSimulator has no public accessor for the time its motion starts from;
        # the value start() stored is read here so the parent's rig truth shares it.
        t_start = sim._t_start
        print(sim.port, repr(t_start), sim.rate_hz, flush=True)
        for line in sys.stdin:
            word, _, value = line.partition(" ")
            if word == "start":
                origin[0] = float(value) - t_start
    except (OSError, ValueError):
        pass
    finally:
        sim.stop()
    return 0


def _device_priority() -> None:
    """Give a twin's threads real-time priority when the OS allows it.

    A real IMU streams and a real servo answers on their own clocks, whatever load the
    host carries; a twin starved by the host's scheduler would not (a Dynamixel reply
    delayed by 30 ms, say). Threads started after this call inherit SCHED_FIFO.
    """
    from gimbalkit.control.loop import request_realtime

    # Below the control loop's 20: the twins' own work must not delay the loop they serve.
    request_realtime(10)
    # And off the last CPU, where the demo pins its loop (gimbalkit.commands.demo).
    n = os.cpu_count() or 1
    if n > 1 and hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, set(range(n - 1)))
        except OSError:
            pass


def _wait_for_eof() -> None:
    import sys

    try:
        sys.stdin.read()  # EOF (the parent closed the pipe, or died) means stop
    except (OSError, ValueError):
        pass


#: Shared-memory layout of published servo angles: u64 sequence, then one f64 per servo.
_SEQ = struct.Struct("<Q")


def _serve_dynamixel(
    ids: str, model: str, baud: int, shm_name: str, period: float, servo_model: str = "realistic"
) -> int:
    """Child body of :class:`DynamixelSimProcess`: prints ``PORT``, serves the bus and
    publishes every servo's true horn angle (rad) to shared memory every ``period`` s."""
    import signal
    import sys
    import threading
    from multiprocessing import resource_tracker, shared_memory

    from gimbalsim.dynamixel_sim import DynamixelBusSim

    id_list = [int(i) for i in ids.split(",")]
    shm = shared_memory.SharedMemory(name=shm_name)
    # The parent owns the segment; keep this process's tracker from unlinking it.
    resource_tracker.unregister(shm._name, "shared_memory")  # type: ignore[attr-defined]  # the tracker knows it by its private name
    _device_priority()
    from gimbalsim.actuators import Payload

    # The demo's camera: 120 g, its centre of mass 15 mm off the axis (its inertia; the
    # base's reaction needs the motion, which the in-process bench couples).
    payload = Payload(0.12, 0.015) if servo_model == "realistic" else None
    bus = DynamixelBusSim(
        ids=id_list, model=model, baud=baud, servo_model=servo_model, payload=payload
    ).start()
    stop = threading.Event()
    fmt = struct.Struct(f"<{len(id_list)}d")

    def publish():
        seq = 0
        while not stop.is_set():
            angles = [bus.servo(i).position_rad for i in id_list]
            # Seqlock: odd while writing, so a reader never takes a half-written set. The
            # values are packed first and copied in one slice assignment (struct.pack_into
            # zero-fills its target before packing, which a reader could catch).
            data = fmt.pack(*angles)
            shm.buf[0 : _SEQ.size] = _SEQ.pack(seq + 1)
            shm.buf[_SEQ.size : _SEQ.size + len(data)] = data
            seq += 2
            shm.buf[0 : _SEQ.size] = _SEQ.pack(seq)
            stop.wait(period)

    th = threading.Thread(target=publish, name="servo-truth", daemon=True)
    th.start()
    signal.signal(signal.SIGTERM, lambda *_: sys.stdin.close())
    try:
        print(bus.port, flush=True)
        _wait_for_eof()
    finally:
        stop.set()
        th.join(timeout=2.0)
        bus.stop()
        shm.close()
    return 0


class _ChildSim:
    """A simulator in a child process (``python -m gimbalsim.rig KIND ...``) that prints one
    line when ready and stops when its stdin closes."""

    def __init__(self, argv):
        self._argv = argv
        self._proc = None

    def _start(self, timeout: float) -> str:
        import select
        import sys

        self._proc = subprocess.Popen(
            [sys.executable, "-m", "gimbalsim.rig", *self._argv],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
            # Its own process group: a Ctrl-C at the terminal interrupts the parent only,
            # which then stops the child by closing its stdin (no KeyboardInterrupt
            # traceback from a twin mid-frame, no port torn down under the parent).
            process_group=0,
        )
        ready, _, _ = select.select([self._proc.stdout], [], [], timeout)
        line = self._proc.stdout.readline() if ready else ""
        if not line.strip():
            self.stop()
            raise RuntimeError(f"simulator process {' '.join(self._argv)!r} did not start")
        return line

    def stop(self) -> None:
        """Stop the child and wait for it. Safe to call twice."""
        p, self._proc = self._proc, None
        if p is None:
            return
        try:
            if p.stdin is not None:
                p.stdin.close()
        except OSError:
            pass
        try:
            p.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            p.terminate()
            try:
                p.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                # A stopped (SIGSTOP) or wedged child ignores SIGTERM until it runs again;
                # SIGKILL ends it regardless.
                p.kill()
                p.wait(timeout=5.0)
        if p.stdout is not None:
            p.stdout.close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


class SerialImuProcess(_ChildSim):
    """The serial IMU simulator in a child process, streaming the rig base's motion.

    The simulator (:class:`gimbalsim.serial_imu.SerialIMUSimulator`) is given the
    scenario's base motion as its motion function, so the frames on its pty are the true
    IMU signals of the rig base (plus the simulator's MPU-6050 noise). In its own process
    its frame generation does not compete with the control loop for the interpreter lock.
    The base rests until :meth:`start_motion` names the monotonic time (both processes read
    the system's monotonic clock) at which the script starts; :class:`RigTruth` in the
    parent uses the same time line (``truth.t0 = proc.t_start``).

    Parameters
    ----------
    scenario : str
    seed : int
    rate_hz : int
    noise : bool
    """

    def __init__(self, scenario: str = "handheld", seed: int = 1, rate_hz: int = 500, noise: bool = True):
        super().__init__(["imu", scenario, str(int(seed)), str(int(rate_hz)), "1" if noise else "0"])
        self.port = ""
        self.t_start = math.nan
        self.rate_hz = rate_hz

    def start(self, timeout: float = 30.0) -> SerialImuProcess:
        """Start the child and wait for its port; returns self. The base rests until
        :meth:`start_motion`."""
        line = self._start(timeout)
        port, t_start, rate_hz = line.split()
        self.port, self.t_start, self.rate_hz = port, float(t_start), int(rate_hz)
        return self

    def start_motion(self, t: float) -> None:
        """Start the scripted motion with motion time 0 at monotonic time ``t`` (s)."""
        self._proc.stdin.write(f"start {t!r}\n")
        self._proc.stdin.flush()
        self.t_start = float(t)


class DynamixelSimProcess(_ChildSim):
    """The Dynamixel bus simulator in a child process, with its servos' truth shared.

    :class:`gimbalsim.dynamixel_sim.DynamixelBusSim` serves the pty in the child; a
    thread there publishes every servo's true horn angle (``SimServo.position_rad``) to a
    shared-memory block every ``period`` s, which :meth:`positions` reads (a seqlock keeps
    the pair consistent). In its own process the bus simulator does not compete with the
    control loop for the interpreter lock.

    Parameters
    ----------
    ids : sequence of int
    model : str
    baud : int
    period : float
        Truth publishing period, s (the horn moves at most ~0.3° in 1 ms at full speed,
        ~0.03° at the demo's typical rates).
    servo_model : {"realistic", "ideal"}
        The servos' motion model (:class:`gimbalsim.dynamixel_sim.SimServo`); realistic
        horns carry a 120 g camera 15 mm off the axis.
    """

    def __init__(
        self,
        ids=(1, 2),
        model: str = "xl430",
        baud: int = 1_000_000,
        period: float = 0.001,
        servo_model: str = "realistic",
    ):
        from multiprocessing import shared_memory

        self.ids = tuple(int(i) for i in ids)
        self._fmt = struct.Struct(f"<{len(self.ids)}d")
        shm = shared_memory.SharedMemory(create=True, size=_SEQ.size + self._fmt.size)
        self._shm: shared_memory.SharedMemory | None = shm
        buf = shm.buf
        assert buf is not None  # a segment just created is mapped
        self._buf: memoryview = buf
        self._last = (0.0,) * len(self.ids)
        _SEQ.pack_into(self._buf, 0, 0)
        self._fmt.pack_into(self._buf, _SEQ.size, *([0.0] * len(self.ids)))
        super().__init__(
            [
                "dynamixel",
                ",".join(map(str, self.ids)),
                model,
                str(int(baud)),
                self._shm.name,
                repr(float(period)),
                servo_model,
            ]
        )
        self.port = ""

    def start(self, timeout: float = 30.0) -> DynamixelSimProcess:
        """Start the child and wait for its port; returns self."""
        self.port = self._start(timeout).strip()
        return self

    def positions(self) -> tuple:
        """The servos' latest true horn angles, rad, in ``ids`` order.

        If the child is preempted in the middle of publishing, the last consistent set is
        returned (at most one publishing period older)."""
        buf = self._buf
        for _ in range(200):
            s0 = _SEQ.unpack_from(buf, 0)[0]
            vals = self._fmt.unpack_from(buf, _SEQ.size)
            if not s0 & 1 and _SEQ.unpack_from(buf, 0)[0] == s0:
                self._last = vals
                return vals
        return self._last

    def stop(self) -> None:
        super().stop()
        if self._shm is not None:
            self._shm.close()
            self._shm.unlink()
            self._shm = None


def joint_limits(rig) -> tuple[JointLimits, JointLimits]:
    """Servo-side JointLimits (rad) of a rig model's joint ranges."""
    return (
        JointLimits(*rig.pan_servo.servo_range(rig.pan_range)),
        JointLimits(*rig.tilt_servo.servo_range(rig.tilt_range)),
    )


__all__ = [
    "EARTH_FIELD",
    "EulerBaselineController",
    "GRAVITY",
    "HandheldMotion",
    "MotionImuSource",
    "PayloadCoupling",
    "PointingErrorMeter",
    "RigTruth",
    "SCENARIOS",
    "DynamixelSimProcess",
    "Scenario",
    "SerialImuProcess",
    "SimServoJoints",
    "ZenithSweep",
    "build_scenario",
    "joint_limits",
    "vibration_range",
]


if __name__ == "__main__":  # the children of SerialImuProcess and DynamixelSimProcess
    import sys

    _kind, *_a = sys.argv[1:]
    if _kind == "imu":
        sys.exit(_serve_serial_imu(_a[0], int(_a[1]), int(_a[2]), _a[3] == "1"))
    sys.exit(_serve_dynamixel(_a[0], _a[1], int(_a[2]), _a[3], float(_a[4]), _a[5]))
