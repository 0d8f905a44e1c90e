"""Pan-tilt rig kinematics: the one place in gimbalkit where angles appear.

Frames (all right-handed):

- **W**, the world, ENU (x East, y North, z Up).
- **S**, the IMU's sensor frame; the filter estimates ``q_WS`` (sensor-to-world).
- **B**, the rig's base: x forward, y left, z up. The IMU is mounted on the base with the
  constant rotation ``q_BS`` (sensor-to-base) from the rig config, so
  ``q_WB = q_WS ⊗ q_BS*``.
- **C**, the camera (tilt link). At zero joint angles C coincides with B. Pan turns about the
  base's up axis ``z_B``; tilt then turns about the panned *right* axis ``-y``, so a positive
  tilt raises the camera's forward axis:
  ``q_BC(pan, tilt) = Rz(pan) ⊗ R(-y, tilt)``.

The camera's forward axis is ``+x_C`` by default; a forward axis tilted in the x-z plane of
the link (a camera mounted looking slightly up or down) is folded in as a constant tilt
offset. A forward axis with a component along the tilt axis cannot reach every pointing
and is rejected by :class:`RigModel`.

Servo joints: each servo has a direction (+1/-1) and a zero offset, so
``servo_rad = direction * joint_rad + zero_offset``; joint limits are stated in the rig's
joint angles (pan, tilt), before direction and offset.

Inverse kinematics works on the *pointing* only (a pan-tilt has two degrees of freedom,
the camera's roll about its forward axis follows the base). For a desired forward
direction ``d`` in the base frame every solution is one of

    (atan2(dy, dx) + 2πk, atan2(dz, |d_xy|))   or   (atan2(dy, dx) + π + 2πk, π - atan2(dz, |d_xy|))

and the solver picks the one within the joint limits nearest to the current joints (pan is
unwrapped, no 359°→0° swings; the camera can go "over the top" with tilt beyond 90° when
the limits allow). Within ``singular_deg`` of tilt ±90° pan is undefined and held; tilt
then follows the target along the held pan's meridian. A direction outside the reachable
set is clamped to the nearest reachable pointing and flagged in :class:`IKResult`.

Per-cycle work is on plain floats (a numpy call on a 4-vector costs ~15 µs, a float
expression ~1 µs), so the quaternion algebra here is the scalar path of
:mod:`gimbalkit.quat`; :func:`unit_vector` and :func:`vector_angle` are the 3-vector
helpers the control modules share.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from gimbalkit.quat import conj_s, from_axis_angle_s, mul_s, normalize_s, rotate_inv_s, rotate_s

_TWO_PI = 2.0 * math.pi


# -- 3-vectors on floats ---------------------------------------------------------------


def _dot3(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def unit_vector(v) -> tuple:
    """``v / |v|`` for a 3-tuple of floats; ValueError when ``v`` has no direction."""
    n = math.sqrt(_dot3(v, v))
    if not n > 0.0 or not math.isfinite(n):
        raise ValueError(f"vector {v} has no direction")
    return (v[0] / n, v[1] / n, v[2] / n)


def vector_angle(a, b) -> float:
    """Angle between unit 3-vectors ``a`` and ``b``, rad in [0, π], accurate near 0 and π."""
    cx = a[1] * b[2] - a[2] * b[1]
    cy = a[2] * b[0] - a[0] * b[2]
    cz = a[0] * b[1] - a[1] * b[0]
    return math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), _dot3(a, b))


def _as_quat(q) -> tuple:
    """Any 4-element array-like as a unit 4-tuple of floats (ValueError on a zero norm)."""
    return normalize_s(tuple(float(c) for c in np.asarray(q, dtype=np.float64).reshape(4)))


# -- the rig model ---------------------------------------------------------------------


@dataclass(frozen=True)
class JointRange:
    """Joint-angle range of one axis, rad, in rig joint angles (before servo mapping)."""

    lower: float
    upper: float

    def __post_init__(self):
        if not (math.isfinite(self.lower) and math.isfinite(self.upper) and self.lower < self.upper):
            raise ValueError(f"joint range needs finite lower < upper, got {self.lower}, {self.upper}")

    def clamp(self, x: float) -> float:
        """``x`` clamped into ``[lower, upper]``."""
        return min(max(x, self.lower), self.upper)

    def contains(self, x: float, tol: float = 1e-12) -> bool:
        """Whether ``lower - tol <= x <= upper + tol``."""
        return self.lower - tol <= x <= self.upper + tol


@dataclass(frozen=True)
class ServoMap:
    """How one rig joint maps onto its servo: ``servo = direction * joint + zero_offset``.

    Attributes
    ----------
    direction : int
        +1 or -1 (servo turns the other way round).
    zero_offset : float
        Servo position, rad, at which the rig joint reads zero.
    """

    direction: int = 1
    zero_offset: float = 0.0

    def __post_init__(self):
        if self.direction not in (1, -1):
            raise ValueError(f"servo direction must be +1 or -1, got {self.direction!r}")
        if not math.isfinite(self.zero_offset):
            raise ValueError(f"servo zero offset must be finite, got {self.zero_offset!r}")

    def to_servo(self, joint: float) -> float:
        """Rig joint angle (rad) to servo position (rad)."""
        return self.direction * joint + self.zero_offset

    def to_joint(self, servo: float) -> float:
        """Servo position (rad) to rig joint angle (rad)."""
        return self.direction * (servo - self.zero_offset)

    def servo_range(self, rng: JointRange) -> tuple[float, float]:
        """The servo-position interval (lower, upper), rad, of a joint range."""
        a, b = self.to_servo(rng.lower), self.to_servo(rng.upper)
        return (min(a, b), max(a, b))


@dataclass(frozen=True)
class IKResult:
    """Solution of the pointing inverse kinematics.

    Attributes
    ----------
    pan, tilt : float
        Rig joint angles, rad, within the limits.
    clamped : bool
        True when the requested direction was not reachable and the nearest reachable
        pointing was returned instead.
    error : float
        Angle between the requested and the achieved forward direction, rad (0 unless
        clamped, or near the singularity where pan is held).
    singular : bool
        True when the direction was within ``singular`` of the pan axis and pan was held.
    """

    pan: float
    tilt: float
    clamped: bool = False
    error: float = 0.0
    singular: bool = False


@dataclass(frozen=True)
class RigModel:
    """Geometry and limits of a pan-tilt rig.

    Parameters
    ----------
    mount : array_like, shape (4,)
        ``q_BS``, the IMU's sensor-to-base rotation, ``[w, x, y, z]``.
    pan_range, tilt_range : JointRange
        Joint limits, rad, in rig joint angles.
    pan_servo, tilt_servo : ServoMap
        Direction and zero offset of each servo.
    camera_forward : array_like, shape (3,)
        The camera's forward axis in the tilt-link frame at zero joints; must be
        perpendicular to the tilt axis (y); default +x.
    singular : float
        Half-angle, rad, of the cone about the pan axis in which pan is held (default 2°).
    """

    mount: tuple | np.ndarray = (1.0, 0.0, 0.0, 0.0)
    pan_range: JointRange = field(default_factory=lambda: JointRange(-math.pi, math.pi))
    tilt_range: JointRange = field(default_factory=lambda: JointRange(-math.pi / 2, math.pi / 2))
    pan_servo: ServoMap = field(default_factory=ServoMap)
    tilt_servo: ServoMap = field(default_factory=ServoMap)
    camera_forward: tuple = (1.0, 0.0, 0.0)
    singular: float = math.radians(2.0)

    def __post_init__(self):
        object.__setattr__(self, "mount", _as_quat(self.mount))
        f = tuple(float(c) for c in np.asarray(self.camera_forward, dtype=np.float64).reshape(3))
        f = unit_vector(f)
        if abs(f[1]) > 1e-9:
            raise ValueError(
                f"camera_forward {f} must be perpendicular to the tilt axis (y of the "
                "tilt link), otherwise some pointings are unreachable"
            )
        object.__setattr__(self, "camera_forward", f)
        if not (0.0 < self.singular < math.radians(30.0)):
            raise ValueError(f"singular must be in (0, 30°), got {math.degrees(self.singular)}°")

    # Tilt offset of the camera's forward axis above the link's x axis, rad.
    @property
    def forward_elevation(self) -> float:
        """Elevation, rad, of the camera's forward axis above the tilt link's x axis."""
        f = self.camera_forward
        return math.atan2(f[2], f[0])

    # -- forward kinematics ---------------------------------------------------------
    def camera_in_base(self, pan: float, tilt: float) -> tuple:
        """``q_BC``: camera (tilt link) to base rotation at joints (pan, tilt), rad."""
        return mul_s(from_axis_angle_s((0.0, 0.0, 1.0), pan), from_axis_angle_s((0.0, -1.0, 0.0), tilt))

    def forward_in_base(self, pan: float, tilt: float) -> tuple:
        """The camera's forward axis in the base frame at joints (pan, tilt), unit 3-tuple."""
        t = tilt + self.forward_elevation
        ct = math.cos(t)
        return (ct * math.cos(pan), ct * math.sin(pan), math.sin(t))

    def base_in_world(self, q_world_sensor) -> tuple:
        """``q_WB = q_WS ⊗ q_BS*``: base orientation from the IMU's estimate."""
        return mul_s(tuple(q_world_sensor), conj_s(self.mount))

    def camera_in_world(self, q_world_sensor, pan: float, tilt: float) -> tuple:
        """``q_WC``: camera orientation in the world from the IMU's orientation and joints."""
        return mul_s(self.base_in_world(q_world_sensor), self.camera_in_base(pan, tilt))

    def forward_in_world(self, q_world_base, pan: float, tilt: float) -> tuple:
        """The camera's forward axis in the world, from the base orientation ``q_WB``."""
        return rotate_s(tuple(q_world_base), self.forward_in_base(pan, tilt))

    # -- servo mapping ------------------------------------------------------------------
    def to_servo(self, pan: float, tilt: float) -> tuple[float, float]:
        """Rig joints (rad) to servo positions (rad)."""
        return (self.pan_servo.to_servo(pan), self.tilt_servo.to_servo(tilt))

    def to_joints(self, servo_pan: float, servo_tilt: float) -> tuple[float, float]:
        """Servo positions (rad) to rig joints (rad)."""
        return (self.pan_servo.to_joint(servo_pan), self.tilt_servo.to_joint(servo_tilt))

    # -- inverse kinematics -----------------------------------------------------------
    def _pan_equivalents(self, pan: float, current: float) -> list[float]:
        """Every pan ≡ ``pan`` (mod 2π) within limits, nearest to ``current`` first."""
        lo, hi = self.pan_range.lower, self.pan_range.upper
        k0 = math.ceil((lo - pan) / _TWO_PI - 1e-12)
        out = []
        p = pan + k0 * _TWO_PI
        while p <= hi + 1e-12:
            out.append(min(max(p, lo), hi))
            p += _TWO_PI
        out.sort(key=lambda x: abs(x - current))
        return out

    def _tilt_equivalents(self, tilt: float) -> list[float]:
        lo, hi = self.tilt_range.lower, self.tilt_range.upper
        return [
            min(max(t, lo), hi)
            for t in (tilt - _TWO_PI, tilt, tilt + _TWO_PI)
            if lo - 1e-12 <= t <= hi + 1e-12
        ]

    def inverse(self, direction_base, current: tuple[float, float] = (0.0, 0.0)) -> IKResult:
        """Joints that point the camera's forward axis along ``direction_base``.

        Parameters
        ----------
        direction_base : sequence of 3 floats
            Desired forward direction in the base frame (any non-zero length).
        current : (float, float)
            Present joints (pan, tilt), rad: the solution nearest to them is chosen, pan
            is held near the singularity and unwrapped around them.

        Returns
        -------
        IKResult
            Joints within the limits, with the clamping and singularity flags.
        """
        d = unit_vector((float(direction_base[0]), float(direction_base[1]), float(direction_base[2])))
        cur_pan, cur_tilt = float(current[0]), float(current[1])
        e0 = self.forward_elevation
        horiz = math.hypot(d[0], d[1])
        if horiz < math.sin(self.singular):
            # Near the pan axis: hold pan, follow the target along its meridian.
            pan = self.pan_range.clamp(cur_pan)
            along = d[0] * math.cos(pan) + d[1] * math.sin(pan)
            t_link = math.atan2(d[2], along) - e0
            cands = [(pan, t) for t in self._tilt_equivalents(t_link)]
            if cands:
                best = min(cands, key=lambda c: abs(c[1] - cur_tilt))
                err = vector_angle(d, self.forward_in_base(*best))
                return IKResult(best[0], best[1], clamped=False, error=err, singular=True)
            # tilt out of range even on the held meridian: fall through to clamping.
        else:
            az = math.atan2(d[1], d[0])
            el = math.atan2(d[2], horiz)
            exact = []
            for pan0, t0 in ((az, el - e0), (az + math.pi, math.pi - el - e0)):
                for t in self._tilt_equivalents(t0):
                    if not self.tilt_range.contains(t):
                        continue
                    for p in self._pan_equivalents(pan0, cur_pan):
                        if self.pan_range.contains(p):
                            exact.append((p, t))
            if exact:
                best = min(exact, key=lambda c: self._joint_distance(c, cur_pan, cur_tilt))
                return IKResult(best[0], best[1])
        return self._nearest_reachable(d, cur_pan, cur_tilt)

    def _joint_distance(self, c, cur_pan, cur_tilt) -> float:
        return abs(c[0] - cur_pan) + abs(c[1] - cur_tilt)

    def _nearest_reachable(self, d, cur_pan, cur_tilt) -> IKResult:
        """Clamp an unreachable direction to the nearest reachable pointing.

        The optimum lies on an edge of the joint rectangle; along each edge the cosine of
        the pointing error is a sinusoid of the free joint, whose maximum over an interval
        is at its unconstrained peak (if inside) or at an end, so the candidates below are
        exhaustive.
        """
        e0 = self.forward_elevation
        pr, tr = self.pan_range, self.tilt_range
        cands = []
        # Edges pan = const: best tilt along that meridian.
        for pan in (pr.lower, pr.upper, pr.clamp(cur_pan)):
            along = d[0] * math.cos(pan) + d[1] * math.sin(pan)
            t_peak = math.atan2(d[2], along) - e0
            for t in (*self._tilt_equivalents(t_peak), tr.lower, tr.upper):
                cands.append((pan, tr.clamp(t)))
        # Edges tilt = const: best pan on that cone.
        az = math.atan2(d[1], d[0])
        for tilt in (tr.lower, tr.upper):
            for p0 in (az, az + math.pi):
                for p in self._pan_equivalents(p0, cur_pan):
                    cands.append((p, tilt))
            cands.append((pr.lower, tilt))
            cands.append((pr.upper, tilt))

        def score(c):
            return (
                round(vector_angle(d, self.forward_in_base(*c)), 9),
                self._joint_distance(c, cur_pan, cur_tilt),
            )

        best = min(cands, key=score)
        err = vector_angle(d, self.forward_in_base(*best))
        return IKResult(best[0], best[1], clamped=err > 1e-9, error=err)

    def inverse_orientation(self, q_base_camera, current=(0.0, 0.0)) -> IKResult:
        """Joints for a desired camera orientation ``q_BC`` in the base frame.

        Only the pointing of the forward axis is reachable with two joints; the camera's
        roll about it follows from the joints.
        """
        return self.inverse(rotate_s(_as_quat(q_base_camera), self.camera_forward), current)

    def point_in_world(self, q_world_base, direction_world, current=(0.0, 0.0)) -> IKResult:
        """Joints that point the camera along a world direction, given the base orientation.

        Parameters
        ----------
        q_world_base : sequence of 4 floats
            ``q_WB``, base-to-world.
        direction_world : sequence of 3 floats
            Desired forward direction, world frame (ENU).
        current : (float, float)
            Present joints, rad.
        """
        d_base = rotate_inv_s(tuple(q_world_base), tuple(direction_world))
        return self.inverse(d_base, current)


@dataclass(frozen=True)
class Frames:
    """The frame ids the rig's outputs carry (ROS 2 topics, the live view), REP-103/105 names.

    ``world`` (ENU), ``base_link`` (the rig's base B: x forward, y left, z up),
    ``imu_link`` (the IMU's sensor frame S), ``pan_link``, ``tilt_link``, ``camera_link``
    (x along the camera's forward axis) and ``camera_true`` (a simulator's true camera
    pose, in the same world frame). One definition, so a ROS 2 robot and a Foxglove view of
    the same rig name its frames alike.
    """

    world: str = "world"
    base: str = "base_link"
    imu: str = "imu_link"
    pan: str = "pan_link"
    tilt: str = "tilt_link"
    camera: str = "camera_link"
    camera_true: str = "camera_true"


__all__ = ["Frames", "IKResult", "JointRange", "RigModel", "ServoMap", "unit_vector", "vector_angle"]
