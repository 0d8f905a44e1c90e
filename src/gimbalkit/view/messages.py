"""Snapshots to messages: the transform tree, the scene, the plots' JSON, the event log.

Runs on the publisher's thread only. The transform tree follows
:class:`~gimbalkit.control.kinematics.RigModel` exactly (zero translations: the model has
rotations only):

- ``world`` → ``base_link``: ``q_WB = q_WS ⊗ q_BS*`` (:meth:`RigModel.base_in_world`);
- ``base_link`` → ``imu_link``: the mounting ``q_BS``;
- ``base_link`` → ``pan_link``: ``Rz(pan)``; ``pan_link`` → ``tilt_link``: ``R(-y, tilt)``
  (so ``q_B,tilt = RigModel.camera_in_base(pan, tilt)``);
- ``tilt_link`` → ``camera_link``: ``R(-y, forward_elevation)``, so the camera link's x is
  the camera's forward axis;
- in the demo ``world`` → ``camera_true``: the simulator's true camera pose.

Foxglove's ``FrameTransform.rotation`` is the child frame's orientation in the parent
(it rotates child-frame vectors into the parent), which is gimbalkit's ``q_parent_child``.
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from gimbalkit import quat
from gimbalkit.control.targets import level_orientation
from gimbalkit.quat import from_axis_angle_s, mul_s
from gimbalkit.view.channels import Frames

_Z = (0.0, 0.0, 1.0)
_MINUS_Y = (0.0, -1.0, 0.0)
_NS = 1_000_000_000


class StampClock:
    """Maps a time line in seconds (the loop's monotonic clock, a log's stamps) to ns on
    the Unix epoch, with one offset fixed at creation.

    Parameters
    ----------
    t_now : float, optional
        The time (s, on the mapped time line) that is "now": it lands on the current
        ``time.time_ns()``. Default: the host's monotonic clock now (live runs).
    """

    def __init__(self, t_now: float | None = None) -> None:
        if t_now is None:
            self.offset_ns = time.time_ns() - time.monotonic_ns()
        else:
            self.offset_ns = time.time_ns() - int(round(float(t_now) * 1e9))

    def ns(self, t: float) -> int:
        """``t`` (s) as ns since the Unix epoch."""
        return int(round(t * 1e9)) + self.offset_ns


def joint_rotations(rig, pan: float, tilt: float) -> dict:
    """The rotations of the rig's chain at joints (pan, tilt), rad.

    Parameters
    ----------
    rig : RigModel
    pan, tilt : float
        Rig joint angles, rad.

    Returns
    -------
    dict
        ``"imu"`` (``q_BS``), ``"pan"`` (base → pan), ``"tilt"`` (pan → tilt),
        ``"camera"`` (tilt → camera), each a 4-tuple ``[w, x, y, z]``.
    """
    return {
        "imu": tuple(rig.mount),
        "pan": from_axis_angle_s(_Z, pan),
        "tilt": from_axis_angle_s(_MINUS_Y, tilt),
        "camera": from_axis_angle_s(_MINUS_Y, rig.forward_elevation),
    }


class MessageBuilder:
    """Builds the view's messages from snapshots.

    Parameters
    ----------
    rig : RigModel or None
        Kinematics for the transform tree (None, for ``record`` and ``replay``: an IMU
        alone, ``world`` → ``imu_link``).
    stamps : StampClock
    frames : Frames
    calibration : CalibrationFile, optional
        The source's calibration: the raw channel carries its inverse applied to the
        calibrated sample (:meth:`CalibrationFile.unapply`, exact: every correction is an
        invertible affine map).
    """

    def __init__(self, rig, stamps: StampClock, frames: Frames | None = None, calibration=None) -> None:
        import foxglove.messages as fm

        self.fm = fm
        self.calibration = calibration
        self.rig = rig
        self.stamps = stamps
        self.frames = frames or Frames()
        self._white = fm.Color(r=1.0, g=1.0, b=1.0, a=1.0)

    # -- helpers ------------------------------------------------------------------------
    def stamp(self, ns: int):
        """A ``foxglove.messages.Timestamp`` for ``ns`` since the epoch."""
        return self.fm.Timestamp(sec=ns // _NS, nsec=ns % _NS)

    def _quat(self, q):
        return self.fm.Quaternion(x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0]))

    def _tf(self, ts, parent: str, child: str, q):
        fm = self.fm
        return fm.FrameTransform(
            timestamp=ts,
            parent_frame_id=parent,
            child_frame_id=child,
            translation=fm.Vector3(x=0.0, y=0.0, z=0.0),
            rotation=self._quat(q),
        )

    # -- geometry -----------------------------------------------------------------------
    def transforms(self, ns: int, s):
        """``FrameTransforms`` of the tree at snapshot ``s`` (see the module's list)."""
        f, rig = self.frames, self.rig
        ts = self.stamp(ns)
        out = []
        if s.q is not None:
            if rig is not None:
                out.append(self._tf(ts, f.world, f.base, rig.base_in_world(s.q)))
            else:  # an IMU alone (record, replay): its own frame in the world
                out.append(self._tf(ts, f.world, f.imu, tuple(s.q)))
        if rig is not None:
            rot = joint_rotations(rig, *(s.command if s.command is not None else (0.0, 0.0)))
            out.append(self._tf(ts, f.base, f.imu, rot["imu"]))
            if s.command is not None:
                out.append(self._tf(ts, f.base, f.pan, rot["pan"]))
                out.append(self._tf(ts, f.pan, f.tilt, rot["tilt"]))
                out.append(self._tf(ts, f.tilt, f.camera, rot["camera"]))
        if s.true_camera is not None:
            out.append(self._tf(ts, f.world, f.camera_true, s.true_camera))
        return self.fm.FrameTransforms(transforms=out)

    def camera_pose(self, ns: int, q_wc):
        """``PoseInFrame`` of a camera orientation ``q_WC`` in ``world``."""
        fm = self.fm
        return fm.PoseInFrame(
            timestamp=self.stamp(ns),
            frame_id=self.frames.world,
            pose=fm.Pose(position=fm.Vector3(x=0.0, y=0.0, z=0.0), orientation=self._quat(q_wc)),
        )

    def camera_in_world(self, s):
        """The estimated ``q_WC`` (with the forward axis as x) of snapshot ``s``, or None."""
        if s.q is None or s.command is None or self.rig is None:
            return None
        rig = self.rig
        q = rig.camera_in_world(s.q, *s.command)
        return mul_s(q, from_axis_angle_s(_MINUS_Y, rig.forward_elevation))

    def _arrow(self, q, length: float, color):
        fm = self.fm
        return fm.ArrowPrimitive(
            pose=fm.Pose(position=fm.Vector3(x=0.0, y=0.0, z=0.0), orientation=self._quat(q)),
            shaft_length=0.85 * length,
            shaft_diameter=0.02,
            head_length=0.15 * length,
            head_diameter=0.06,
            color=color,
        )

    def scene(self, ns: int, s):
        """``SceneUpdate``: the camera's pointing ray (in ``camera_link``), the target's and
        the commanded direction (arrows in ``world``) and a sphere at the target, a plate
        for the base (in ``base_link``)."""
        fm, f = self.fm, self.frames
        ts = self.stamp(ns)
        life = fm.Duration(sec=1, nsec=0)
        ents = []
        if s.command is not None:
            ents.append(
                fm.SceneEntity(
                    timestamp=ts,
                    frame_id=f.camera,
                    id="pointing_ray",
                    lifetime=life,
                    frame_locked=True,
                    arrows=[self._arrow((1.0, 0.0, 0.0, 0.0), 1.5, fm.Color(r=1.0, g=0.8, b=0.0, a=1.0))],
                )
            )
        if s.target is not None:
            d = s.target
            ents.append(
                fm.SceneEntity(
                    timestamp=ts,
                    frame_id=f.world,
                    id="target",
                    lifetime=life,
                    arrows=[self._arrow(level_orientation(d), 1.2, fm.Color(r=0.1, g=0.9, b=0.2, a=0.8))],
                    spheres=[
                        fm.SpherePrimitive(
                            pose=fm.Pose(
                                position=fm.Vector3(x=1.3 * d[0], y=1.3 * d[1], z=1.3 * d[2]),
                                orientation=fm.Quaternion(w=1.0),
                            ),
                            size=fm.Vector3(x=0.1, y=0.1, z=0.1),
                            color=fm.Color(r=0.1, g=0.9, b=0.2, a=1.0),
                        )
                    ],
                )
            )
        if s.commanded is not None:
            ents.append(
                fm.SceneEntity(
                    timestamp=ts,
                    frame_id=f.world,
                    id="commanded",
                    lifetime=life,
                    arrows=[
                        self._arrow(level_orientation(s.commanded), 1.0, fm.Color(r=0.2, g=0.5, b=1.0, a=0.8))
                    ],
                )
            )
        ents.append(
            fm.SceneEntity(
                timestamp=ts,
                frame_id=f.base,
                id="base",
                lifetime=life,
                frame_locked=True,
                cubes=[
                    fm.CubePrimitive(
                        pose=fm.Pose(
                            position=fm.Vector3(x=0.0, y=0.0, z=-0.05), orientation=fm.Quaternion(w=1.0)
                        ),
                        size=fm.Vector3(x=0.4, y=0.3, z=0.02),
                        color=fm.Color(r=0.6, g=0.6, b=0.65, a=0.6),
                    )
                ],
            )
        )
        return fm.SceneUpdate(entities=ents)

    # -- plots (JSON) ---------------------------------------------------------------------
    @staticmethod
    def _v(v) -> dict:
        return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}

    def imu(self, ns: int, s, which: str) -> dict | None:
        """``gimbalkit.ImuSample`` of the snapshot's sample: ``which`` ``"raw"`` or ``"calibrated"``."""
        smp = s.sample
        if smp is None:
            return None
        gyr, acc, mag = smp.gyr, smp.acc, smp.mag
        cal = self.calibration
        if which == "raw" and cal is not None:
            gyr, acc, mag = cal.unapply(gyr, acc, mag, getattr(smp, "temp", None))
        out: dict = {"t": ns / 1e9, "gyr": self._v(gyr), "acc": self._v(acc)}
        if mag is not None:
            out["mag"] = self._v(mag)
        if getattr(smp, "temp", None) is not None:
            out["temp"] = float(smp.temp)
        out["calibrated"] = which == "calibrated" and cal is not None
        return out

    def orientation(self, ns: int, s) -> dict | None:
        """``gimbalkit.Orientation``: the quaternion and intrinsic Z-Y-X angles (degrees)."""
        if s.q is None:
            return None
        w, x, y, z = (float(c) for c in s.q)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", quat.GimbalLockWarning)  # a valid triple all the same
            yaw, pitch, roll = (float(a) for a in quat.to_euler(np.array((w, x, y, z)), "ZYX", degrees=True))
        return {
            "t": ns / 1e9,
            "q": {"w": w, "x": x, "y": y, "z": z},
            "ypr_deg": {"yaw": yaw, "pitch": pitch, "roll": roll},
        }

    def filter_state(self, ns: int, s) -> dict:
        """``gimbalkit.FilterState``: bias, rest and disturbance flags (those the filter has)."""
        out: dict = {"t": ns / 1e9}
        if s.gyro_bias is not None:
            b = s.gyro_bias
            out["gyro_bias"] = self._v(b)
            out["gyro_bias_norm_dps"] = math.degrees(math.sqrt(sum(float(c) ** 2 for c in b)))
        if s.at_rest is not None:
            out["at_rest"] = bool(s.at_rest)
        if s.mag_disturbed is not None:
            out["mag_disturbed"] = bool(s.mag_disturbed)
        return out

    def joints(self, ns: int, s) -> dict:
        """``gimbalkit.Joints``: commands and present positions in degrees."""
        out: dict = {"t": ns / 1e9, "servo_errors": int(s.servo_errors), "holding": bool(s.holding)}
        if s.command is not None:
            out["command_deg"] = {"pan": math.degrees(s.command[0]), "tilt": math.degrees(s.command[1])}
        if s.present is not None:
            out["present_deg"] = {"pan": math.degrees(s.present[0]), "tilt": math.degrees(s.present[1])}
        return out

    def loop(self, ns: int, s) -> dict:
        """``gimbalkit.LoopTiming``."""
        out: dict = {"t": ns / 1e9, "deadline_misses": int(s.deadline_misses), "cycles": int(s.cycles)}
        if s.compute_s is not None:
            out["compute_us"] = 1e6 * s.compute_s
        if s.period_s is not None:
            out["period_ms"] = 1e3 * s.period_s
        return out

    def log(self, ns: int, ev):
        """A ``foxglove.Log`` message for one :class:`~gimbalkit.view.snapshot.Event`."""
        fm = self.fm
        level = {"info": fm.LogLevel.Info, "warning": fm.LogLevel.Warning, "error": fm.LogLevel.Error}
        return fm.Log(
            timestamp=self.stamp(ns),
            level=level.get(ev.level, fm.LogLevel.Info),
            message=ev.text,
            name="gimbalkit",
        )


__all__ = ["MessageBuilder", "StampClock", "joint_rotations"]
