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

import numpy as np

from gimbalkit import quat
from gimbalkit.io.joints import JointLimits, JointSink
from gimbalkit.io.sample import Sample
from gimbalkit.io.source import Source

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

    def __init__(self, seed: int = 1, rest: float = 2.0, ramp: float = 1.0,
                 heading: float = math.radians(30.0), yaw_amplitude: float = math.radians(35.0),
                 yaw_period: float = 12.0, sway: float = math.radians(6.0),
                 jitter: float = math.radians(1.2), step_hz: float = 1.8, bob: float = 1.2,
                 scale: float = 1.0):
        rng = np.random.default_rng(seed)
        self.rest, self.ramp, self.heading = float(rest), float(ramp), float(heading)
        s = float(scale)
        f_step = step_hz * (1.0 + 0.05 * rng.uniform(-1, 1))
        ph = rng.uniform(0, 2 * math.pi, size=16)
        # (amplitude rad, frequency Hz, phase) per axis: yaw, pitch, roll.
        self._yaw = [(s * yaw_amplitude, 1.0 / yaw_period, ph[0]),
                     (s * 0.3 * yaw_amplitude, 2.3 / yaw_period, ph[1]),
                     (s * 0.5 * jitter, f_step / 2.0, ph[2])]
        self._pitch = [(s * sway, 0.31, ph[3]), (s * 0.5 * sway, 0.77, ph[4]),
                       (s * jitter, f_step, ph[5]), (s * 0.4 * jitter, 2 * f_step, ph[6])]
        self._roll = [(s * sway, 0.23, ph[7]), (s * 0.6 * sway, 0.59, ph[8]),
                      (s * jitter, f_step / 2.0, ph[9]), (s * 0.5 * jitter, 1.5 * f_step, ph[10])]
        self._bob = [(s * bob, f_step, ph[11]), (s * 0.3 * bob, 2 * f_step, ph[12])]
        self._sideways = [(s * 0.4 * bob, f_step / 2.0, ph[13])]

    def _env(self, t: float) -> float:
        return _smoothstep((t - self.rest) / self.ramp) if self.ramp > 0 else float(t >= self.rest)

    @staticmethod
    def _sum(comps, t: float) -> float:
        # Each component starts at zero phase offset so it is zero at the end of the rest.
        return sum(a * (math.sin(2 * math.pi * f * t + p) - math.sin(p)) for a, f, p in comps)

    def angles(self, t: float) -> tuple[float, float, float]:
        """(yaw, pitch, roll) of the base at time t, rad (only used to build the motion)."""
        e = self._env(t)
        tt = max(0.0, t - self.rest)
        return (self.heading + e * self._sum(self._yaw, tt), e * self._sum(self._pitch, tt),
                e * self._sum(self._roll, tt))

    def orientation(self, t: float) -> np.ndarray:
        """True base-to-ENU orientation ``q_WB`` at time t (s), shape (4,)."""
        yaw, pitch, roll = self.angles(t)
        return quat.from_euler("ZYX", [yaw, pitch, roll])

    def angular_velocity(self, t: float, h: float = 1e-4) -> np.ndarray:
        """True angular rate in the base frame, rad/s, shape (3,) (central difference)."""
        q0, q1 = self.orientation(t - h), self.orientation(t + h)
        dq = quat.multiply(quat.conjugate(q0), q1)
        return quat.to_rotvec(dq) / (2 * h)

    def acceleration(self, t: float) -> np.ndarray:
        """True linear acceleration of the IMU's position, world frame, m/s², shape (3,)."""
        e = self._env(t)
        tt = max(0.0, t - self.rest)
        # Zero-mean oscillations (no offset term): a constant acceleration would be a real,
        # ever-faster translation, which no filter can tell from a tilt.
        side = sum(a * math.sin(2 * math.pi * f * tt + p) for a, f, p in self._sideways)
        bob = sum(a * math.sin(2 * math.pi * f * tt + p) for a, f, p in self._bob)
        return np.array([0.0, e * side, e * bob])


class ZenithWrapMotion(HandheldMotion):
    """The handheld motion with a larger, faster yaw sweep (base turning on the spot).

    Used by the zenith/wrap scenario, where the *target* goes over the top and the base's
    turning forces pan across its ±180° wrap-around.
    """

    def __init__(self, seed: int = 1, **kw):
        kw.setdefault("yaw_amplitude", math.radians(120.0))
        kw.setdefault("yaw_period", 16.0)
        kw.setdefault("sway", math.radians(3.0))
        super().__init__(seed=seed, **kw)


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

    def base(self, t: float) -> np.ndarray:
        """``q_WB`` at clock time t."""
        return self.motion.orientation(t - self.t0)

    def joints(self) -> tuple[float, float]:
        """True rig joints (pan, tilt), rad, from the servos' true horn angles."""
        sp, stl = self.servo_angles()
        return self.rig.to_joints(sp, stl)

    def camera_forward(self, t: float) -> np.ndarray:
        """True camera forward axis in ENU at clock time t, shape (3,)."""
        pan, tilt = self.joints()
        return quat.rotate(self.base(t), np.array(self.rig.forward_in_base(pan, tilt)))

    def imu(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ideal (gyr rad/s, acc m/s², mag µT) of the base-mounted IMU, sensor frame."""
        tm = t - self.t0
        q_wb = self.motion.orientation(tm)
        q_bs = np.array(self.rig.mount)
        q_ws = quat.multiply(q_wb, q_bs)
        gyr = quat.rotate(quat.conjugate(q_bs), self.motion.angular_velocity(tm))
        f_world = self.motion.acceleration(tm) + np.array([0.0, 0.0, GRAVITY])
        acc = quat.rotate(quat.conjugate(q_ws), f_world)
        mag = quat.rotate(quat.conjugate(q_ws), np.array(EARTH_FIELD))
        return gyr, acc, mag

    def sensor_orientation(self, t: float) -> np.ndarray:
        """True ``q_WS`` of the IMU at clock time t."""
        return quat.multiply(self.base(t), np.array(self.rig.mount))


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
    """

    def __init__(self, truth: RigTruth, warmup: float = 2.0, t_start: float = 0.0):
        self.truth = truth
        self.warmup = float(warmup)
        self.t_start = float(t_start)
        self.align = None
        self.align_yaw = 0.0
        self.errors: list[float] = []
        self.times: list[float] = []
        self.all_times: list[float] = []
        self.all_errors: list[float] = []
        self.last = math.nan

    def _yaw_align(self, q_est_ws) -> np.ndarray:
        q_true = self.truth.sensor_orientation(self._t)
        d = quat.multiply(q_true, quat.conjugate(np.asarray(q_est_ws, dtype=np.float64)))
        f = quat.rotate(d, np.array([1.0, 0.0, 0.0]))
        self.align_yaw = math.atan2(f[1], f[0])
        return quat.from_axis_angle([0.0, 0.0, 1.0], self.align_yaw)

    def __call__(self, loop, t: float, out) -> None:
        """Loop observer: measure the error at cycle time t."""
        if out is None or loop.q is None:
            return
        self._t = t
        if self.align is None and t - self.t_start >= self.warmup:
            self.align = self._yaw_align(loop.q)
        align = self.align if self.align is not None else self._yaw_align(loop.q)
        cmd = quat.rotate(align, np.asarray(out.commanded, dtype=np.float64))
        cam = self.truth.camera_forward(t)
        c = np.cross(cam, cmd)
        err = math.degrees(math.atan2(float(np.linalg.norm(c)), float(np.dot(cam, cmd))))
        self.last = err
        self.all_times.append(t - self.t_start)
        self.all_errors.append(err)
        if self.align is not None:
            self.errors.append(err)
            self.times.append(t - self.t_start)
        loop.status_fields["err"] = f"{err:5.2f}°"

    def summary(self) -> dict:
        """RMS and max error after the warm-up, degrees, and the heading alignment used."""
        if not self.errors:
            return {"pointing_error_rms_deg": None, "pointing_error_max_deg": None,
                    "pointing_error_p95_deg": None, "pointing_samples": 0}
        e = np.asarray(self.errors)
        return {"pointing_error_rms_deg": float(np.sqrt(np.mean(e * e))),
                "pointing_error_max_deg": float(e.max()),
                "pointing_error_p95_deg": float(np.percentile(e, 95)),
                "pointing_samples": int(e.size),
                "heading_alignment_deg": math.degrees(self.align_yaw)}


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

    def __init__(self, truth: RigTruth, clock, rate: float = 200.0, gyro_bias=(0.0, 0.0, 0.0),
                 gyro_noise: float = 0.0, acc_noise: float = 0.0, mag_noise: float = 0.0,
                 with_mag: bool = False, seed: int = 0):
        super().__init__()
        self.truth, self.clock, self.rate = truth, clock, float(rate)
        self.gyro_bias = np.asarray(gyro_bias, dtype=np.float64)
        self.noise = (gyro_noise, acc_noise, mag_noise)
        self.with_mag = with_mag
        self._rng = np.random.default_rng(seed)
        self._next = None
        self._seq = 0
        #: Set True to stop producing samples (a stalled or unplugged IMU).
        self.paused = False

    def open(self) -> "MotionImuSource":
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

    def open(self) -> "SimServoJoints":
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


def joint_limits(rig) -> tuple[JointLimits, JointLimits]:
    """Servo-side JointLimits (rad) of a rig model's joint ranges."""
    return (JointLimits(*rig.pan_servo.servo_range(rig.pan_range)),
            JointLimits(*rig.tilt_servo.servo_range(rig.tilt_range)))


__all__ = ["EARTH_FIELD", "GRAVITY", "HandheldMotion", "MotionImuSource", "PointingErrorMeter",
           "RigTruth", "SCENARIOS", "SimServoJoints", "ZenithWrapMotion", "joint_limits"]
