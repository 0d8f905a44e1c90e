"""Control modes: what the camera should point at, as a world direction, each cycle.

Every mode answers ``target(t, q_world_base) -> direction`` (unit 3-tuple, ENU). The
controller (:class:`PointingController`) turns that into a target orientation (the
commanded one swung by the shortest arc onto the direction), slerps the commanded
orientation toward it (:mod:`gimbalkit.control.trajectory`), brings
the commanded pointing into the base frame with the filter's estimate, and only then
decomposes it into pan and tilt (:mod:`gimbalkit.control.kinematics`).

- :class:`Stabilise` holds a world pointing while the base moves. ``heading="lock"`` keeps
  the azimuth fixed in the world; ``heading="follow"`` lets the azimuth follow the base's
  heading through a first-order low-pass with time constant ``smoothing`` (s), so slow
  pans of a handheld rig are followed and fast shakes are rejected.
- :class:`LookAt` points at a fixed world direction, or at a world point from the rig's
  position.
- :class:`Manual` integrates rate commands given in the camera or the world frame (the
  keyboard and gamepad of :mod:`gimbalkit.control.manual_input` drive it).
- :class:`Park` points along the base's forward axis (the joints' zero), following the base.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gimbalkit.control.kinematics import IKResult, RigModel, unit_vector
from gimbalkit.control.targets import (
    direction_from_az_el,
    forward_of,
    heading_of,
    level_orientation,
    swing_to,
)
from gimbalkit.control.trajectory import SlerpTrajectory
from gimbalkit.quat import from_rotvec_s, mul_s, normalize_s, rotate_s

HEADING_MODES = ("lock", "follow")
MANUAL_FRAMES = ("camera", "world")


class Mode:
    """Base class of the control modes."""

    name = ""

    def reset(self) -> None:
        """Forget state (the next call re-initialises from the base's pose)."""

    def target(self, t: float, q_world_base) -> tuple:
        """World direction (unit 3-tuple, ENU) the camera should point along at time t (s)."""
        raise NotImplementedError


class Stabilise(Mode):
    """Hold a world pointing while the base moves.

    Parameters
    ----------
    elevation : float
        Pointing elevation above the horizon, rad.
    azimuth : float or None
        World azimuth, rad from East counter-clockwise. None: the base's heading at the
        first cycle plus ``azimuth_offset``.
    heading : {"lock", "follow"}
        Keep the azimuth fixed, or follow the base heading with ``smoothing``.
    smoothing : float
        Follow-heading time constant, s (> 0).
    azimuth_offset : float
        Added to the base heading, rad (follow mode, or lock mode without an azimuth).
    """

    name = "stabilise"

    def __init__(
        self,
        elevation: float = 0.0,
        azimuth: float | None = None,
        heading: str = "lock",
        smoothing: float = 2.0,
        azimuth_offset: float = 0.0,
    ):
        if heading not in HEADING_MODES:
            raise ValueError(f"heading must be one of {HEADING_MODES}, got {heading!r}")
        if not (math.isfinite(smoothing) and smoothing > 0):
            raise ValueError(f"smoothing must be > 0 s, got {smoothing!r}")
        self.elevation = float(elevation)
        self.azimuth = None if azimuth is None else float(azimuth)
        self.heading = heading
        self.smoothing = float(smoothing)
        self.azimuth_offset = float(azimuth_offset)
        self.reset()

    def reset(self) -> None:
        self._az = self.azimuth
        self._t = None

    def _base_heading(self, q_world_base, fallback: float) -> float:
        try:
            return heading_of(q_world_base)
        except ValueError:
            return fallback

    def target(self, t, q_world_base):
        if self._az is None:
            self._az = self._base_heading(q_world_base, 0.0) + self.azimuth_offset
            self._t = t
        elif self.heading == "follow":
            want = self._base_heading(q_world_base, self._az - self.azimuth_offset) + self.azimuth_offset
            dt = 0.0 if self._t is None else max(0.0, t - self._t)
            # First-order low-pass on the circle: move by the wrapped difference.
            err = math.remainder(want - self._az, 2.0 * math.pi)
            self._az += err * (1.0 - math.exp(-dt / self.smoothing))
        self._t = t
        return direction_from_az_el(self._az, self.elevation)


class LookAt(Mode):
    """Point at a world direction, or at a world point seen from the rig.

    Parameters
    ----------
    direction : sequence of 3 floats, optional
        World direction (ENU).
    point : sequence of 3 floats, optional
        World point, m (ENU); the direction is ``point - position``.
    position : sequence of 3 floats
        The rig's position, m (ENU), for ``point``.
    """

    name = "look-at"

    def __init__(self, direction=None, point=None, position=(0.0, 0.0, 0.0)):
        if (direction is None) == (point is None):
            raise ValueError("look-at needs exactly one of direction or point")
        if point is not None:
            d = tuple(float(p) - float(o) for p, o in zip(point, position))
            try:
                self.direction = unit_vector(d)
            except ValueError:
                raise ValueError(f"look-at point {tuple(point)} coincides with the rig position") from None
        else:
            self.direction = unit_vector(tuple(float(c) for c in direction))

    def set_direction(self, direction) -> None:
        """Change the world direction (e.g. a tracker updating its target)."""
        self.direction = unit_vector(tuple(float(c) for c in direction))

    def target(self, t, q_world_base):
        return self.direction


class Manual(Mode):
    """Integrate rate commands into a pointing.

    Parameters
    ----------
    frame : {"camera", "world"}
        Frame in which :meth:`set_rate` rates are given. The camera frame is the level
        pointing frame (x forward, y left and horizontal, z up as far as the pointing
        allows): a pan-tilt cannot roll, so the roll that composed yaw and pitch rates
        would build up is dropped every step, and "right" stays right in the picture.
    """

    name = "manual"

    def __init__(self, frame: str = "camera"):
        if frame not in MANUAL_FRAMES:
            raise ValueError(f"manual frame must be one of {MANUAL_FRAMES}, got {frame!r}")
        self.frame = frame
        self.rate = (0.0, 0.0, 0.0)
        self.reset()

    def reset(self) -> None:
        self._q: tuple | None = None
        self._t: float | None = None

    def start_at(self, direction) -> None:
        """Continue from the world ``direction`` (ENU, any non-zero length), levelled.

        A mode switch into manual starts from where the camera is commanded to point,
        not from the base's forward axis (which is where :meth:`reset` starts)."""
        self._q = level_orientation(direction, self._q)

    def set_rate(self, rate) -> None:
        """Angular rate command, rad/s, shape (3,), in :attr:`frame`."""
        r = tuple(float(c) for c in rate)
        if len(r) != 3 or not all(math.isfinite(c) for c in r):
            raise ValueError(f"manual rate must be 3 finite rad/s values, got {rate!r}")
        self.rate = r

    def target(self, t, q_world_base):
        if self._q is None:
            # Start where the base's forward axis points, levelled.
            self._q = level_orientation(rotate_s(tuple(q_world_base), (1.0, 0.0, 0.0)))
            self._t = t
            return forward_of(self._q)
        dt = 0.0 if self._t is None else max(0.0, t - self._t)
        self._t = t
        wx, wy, wz = self.rate
        if dt > 0.0 and (wx != 0.0 or wy != 0.0 or wz != 0.0):
            dq = from_rotvec_s((wx * dt, wy * dt, wz * dt))
            # Body-frame rates compose on the right, world-frame rates on the left.
            if self.frame == "camera":
                q = normalize_s(mul_s(self._q, dq))
                self._q = level_orientation(forward_of(q), q)
            else:
                self._q = normalize_s(mul_s(dq, self._q))
        return forward_of(self._q)


class Park(Mode):
    """Point along the base's forward axis (the joints' zero), following the base.

    Parameters
    ----------
    rig : RigModel
    """

    name = "park"

    def __init__(self, rig: RigModel):
        self.rig = rig

    def target(self, t, q_world_base):
        return self.rig.forward_in_world(q_world_base, 0.0, 0.0)


@dataclass
class ControlOutput:
    """One controller step.

    Attributes
    ----------
    pan, tilt : float
        Rig joint commands, rad (within limits).
    servo : tuple of 2 floats
        The same as servo positions, rad (direction and zero offset applied).
    target : tuple of 3 floats
        The mode's world direction.
    commanded : tuple of 3 floats
        The trajectory's commanded world direction (what the joints point at).
    ik : IKResult
        Clamping / singularity flags.
    """

    pan: float
    tilt: float
    servo: tuple
    target: tuple
    commanded: tuple
    ik: IKResult


class PointingController:
    """Mode → level target → slerp trajectory → base frame → pan, tilt.

    Parameters
    ----------
    rig : RigModel
    mode : Mode
    trajectory : SlerpTrajectory
    """

    def __init__(self, rig: RigModel, mode: Mode, trajectory: SlerpTrajectory):
        self.rig = rig
        self.mode = mode
        self.trajectory = trajectory
        self.joints = (0.0, 0.0)
        self.clamped = 0

    def reset(self, joints=(0.0, 0.0)) -> None:
        """Start over from the given joints (rad), trajectory at rest."""
        self.mode.reset()
        self.trajectory.reset()
        self.joints = (float(joints[0]), float(joints[1]))

    def step(self, t: float, dt: float, q_world_sensor) -> ControlOutput:
        """Compute the joint command for one cycle.

        Parameters
        ----------
        t : float
            Cycle time, s.
        dt : float
            Time since the previous step, s.
        q_world_sensor : sequence of 4 floats
            The filter's sensor-to-ENU estimate.
        """
        q_wb = self.rig.base_in_world(tuple(q_world_sensor))
        target_dir = self.mode.target(t, q_wb)
        if self.trajectory.q is None:
            q_target = level_orientation(target_dir)
        else:
            # Swing the commanded orientation's forward axis onto the target: the roll about
            # it is irrelevant to a pan-tilt, and a level target frame would flip by 180°
            # at the zenith and drag the slerp around the long way.
            q_target = swing_to(self.trajectory.q, target_dir)
        q_cmd = self.trajectory.step(q_target, dt)
        commanded = forward_of(q_cmd)
        ik = self.rig.point_in_world(q_wb, commanded, self.joints)
        if ik.clamped:
            self.clamped += 1
        self.joints = (ik.pan, ik.tilt)
        return ControlOutput(ik.pan, ik.tilt, self.rig.to_servo(ik.pan, ik.tilt), target_dir, commanded, ik)


__all__ = [
    "ControlOutput",
    "HEADING_MODES",
    "LookAt",
    "MANUAL_FRAMES",
    "Manual",
    "Mode",
    "Park",
    "PointingController",
    "Stabilise",
]
