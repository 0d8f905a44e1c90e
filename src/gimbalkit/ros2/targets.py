"""Pointing targets and mode changes from a ROS 2 graph, fed to the rig's controller.

Topics (relative to the rig's namespace), accepted only when ``[ros2] targets = true``:

- ``target/point`` (``geometry_msgs/PointStamped``): look at that point, m;
- ``target/direction`` (``geometry_msgs/Vector3Stamped``): point along that direction;
- ``target/orientation`` (``geometry_msgs/QuaternionStamped``): hold that camera attitude
  (a pan-tilt sets the camera's forward axis; the roll about it follows the base);
- ``mode`` (``std_msgs/String``): ``stabilize`` | ``look-at`` | ``manual`` | ``park``.

Frames: the world frame (``map`` by default, ENU as REP-103/REP-105 define it; the rig at
``position``) and the rig's base frame (``base_link``: x forward, y left, z up). A
message in another frame is rejected and the reason logged; so is one whose header stamp
is older than ``timeout`` s on arrival. A target received more than ``timeout`` s ago
(host time) is no longer followed: the controller falls back to the mode it ran before
the target came. Targets outside the joint limits are clamped by the controller's
inverse kinematics and counted in the loop's ``ik_clamped_cycles``, like every command.
Callbacks run on Zenoh's threads; mode switches are applied in the loop's own thread by
:meth:`TargetCommands.__call__` (a loop observer).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from typing import Any

from gimbalkit.control.kinematics import unit_vector
from gimbalkit.control.modes import Manual, Mode, Park, Stabilise
from gimbalkit.control.targets import forward_of
from gimbalkit.quat import rotate_s
from gimbalkit.ros2 import cdr
from gimbalkit.ros2.graph import POINT_STAMPED, QUATERNION_STAMPED, STRING, VECTOR3_STAMPED
from gimbalkit.ros2.node import Node, Received

log = logging.getLogger(__name__)

#: Mode names accepted on the ``mode`` topic (ROS spelling; "stabilize" is gimbalkit's stabilise).
MODE_NAMES = ("stabilize", "look-at", "manual", "park")


class GraphTarget(Mode):
    """The latest target from the graph as a mode; ``fallback`` once it is stale.

    Parameters
    ----------
    fallback : Mode
        Followed when no fresh target is held.
    timeout : float
        s after its arrival (on ``now``'s clock, the loop's clock) a target goes stale.
    position : sequence of 3 floats
        The rig's position in the world frame, m (for points).
    now : callable
        The loop's clock (``time.monotonic`` for real runs).
    """

    name = "look-at"

    def __init__(self, fallback: Mode, timeout: float, position=(0.0, 0.0, 0.0), now=time.monotonic):
        self.fallback = fallback
        self.timeout = float(timeout)
        self.position = tuple(float(c) for c in position)
        self.now = now
        self._lock = threading.Lock()
        self._target: tuple | None = None  # (kind, in_world, xyz or quaternion, received at)

    def set(self, kind: str, in_world: bool, value: tuple) -> None:
        """Hold a new target: kind ``point`` / ``direction`` / ``orientation``, world or base frame."""
        with self._lock:
            self._target = (kind, in_world, value, self.now())

    def fresh(self, t: float) -> bool:
        """Whether a target is held and younger than the timeout at time ``t``."""
        tgt = self._target
        return tgt is not None and t - tgt[3] <= self.timeout

    def reset(self) -> None:
        self.fallback.reset()

    def target(self, t, q_world_base):
        with self._lock:
            tgt = self._target
        if tgt is None or t - tgt[3] > self.timeout:
            return self.fallback.target(t, q_world_base)
        kind, in_world, value, _ = tgt
        if kind == "point":
            if in_world:
                d = tuple(p - o for p, o in zip(value, self.position))
            else:
                d = rotate_s(tuple(q_world_base), value)
        elif kind == "direction":
            d = value if in_world else rotate_s(tuple(q_world_base), value)
        else:
            q = (value[3], value[0], value[1], value[2])  # ROS (x, y, z, w) -> [w, x, y, z]
            f = forward_of(q)
            d = f if in_world else rotate_s(tuple(q_world_base), f)
        try:
            return unit_vector(d)
        except ValueError:
            return self.fallback.target(t, q_world_base)


class TargetCommands:
    """Subscribes the target and mode topics and drives a :class:`PointingController`.

    Parameters
    ----------
    node : Node
        An open node (the rig's namespace).
    controller : PointingController, optional
        Its ``mode`` is switched (in the loop thread); default: the observed loop's.
    timeout : float
        Target timeout, s.
    world_frame, base_frame : str
        The frame ids accepted.
    position : sequence of 3 floats
        The rig's world position, m.
    now : callable
        The loop's clock.

    Attributes
    ----------
    rejected : list of str
        Why messages were rejected (also logged), newest last (at most 100 kept).
    accepted : int
        Messages accepted.
    """

    def __init__(
        self,
        node: Node,
        controller=None,
        timeout: float = 1.0,
        world_frame: str = "map",
        base_frame: str = "base_link",
        position=(0.0, 0.0, 0.0),
        now=time.monotonic,
    ):
        self.timeout = float(timeout)
        self.world_frame = world_frame
        self.base_frame = base_frame
        self.now = now
        self.rejected: list[str] = []
        self.accepted = 0
        self.controller: Any = None
        self.graph = GraphTarget(Stabilise(), timeout, position, now)
        self.modes: dict[str, Mode] = {}
        self._pending: str | None = None
        self._lock = threading.Lock()
        if controller is not None:
            self.bind(controller)
        node.subscribe("target/point", POINT_STAMPED, lambda m: self._on_xyz(m, "point"))
        node.subscribe("target/direction", VECTOR3_STAMPED, lambda m: self._on_xyz(m, "direction"))
        node.subscribe("target/orientation", QUATERNION_STAMPED, self._on_orientation)
        node.subscribe("mode", STRING, self._on_mode)

    def bind(self, controller) -> None:
        """Drive ``controller`` (a :class:`PointingController`): its present mode is the fallback."""
        base_mode = controller.mode
        self.graph.fallback = base_mode
        self.modes = {
            "stabilize": base_mode if isinstance(base_mode, Stabilise) else Stabilise(),
            "look-at": self.graph,
            "manual": Manual(),
            "park": Park(controller.rig),
        }
        self.controller = controller

    def _reject(self, why: str) -> None:
        log.warning("ROS 2 target rejected: %s", why)
        self.rejected.append(why)
        del self.rejected[:-100]

    def _frame(self, topic: str, frame: str, stamp_ns: int) -> bool | None:
        """True for the world frame, False for the base frame, None (rejected) otherwise."""
        age = (time.time_ns() - stamp_ns) * 1e-9
        if age > self.timeout:
            self._reject(f"{topic}: stamp is {age:.3f} s old (timeout {self.timeout:g} s)")
            return None
        if frame == self.world_frame:
            return True
        if frame == self.base_frame:
            return False
        self._reject(f"{topic}: unknown frame {frame!r} (known: {self.world_frame}, {self.base_frame})")
        return None

    def _request(self, mode: str) -> None:
        with self._lock:
            self._pending = mode

    def _on_xyz(self, msg: Received, kind: str) -> None:
        topic = f"target/{kind}"
        try:
            m = cdr.decode_stamped3(msg.payload, topic)
        except cdr.CdrError as exc:
            self._reject(str(exc))
            return
        in_world = self._frame(topic, m.frame_id, m.stamp_ns)
        if in_world is None:
            return
        if not all(math.isfinite(c) for c in m.xyz) or (kind == "direction" and not any(m.xyz)):
            self._reject(f"{topic}: {m.xyz} is not a usable {kind}")
            return
        self.graph.set(kind, in_world, m.xyz)
        self.accepted += 1
        self._request("look-at")

    def _on_orientation(self, msg: Received) -> None:
        try:
            m = cdr.decode_quaternion_stamped(msg.payload)
        except cdr.CdrError as exc:
            self._reject(str(exc))
            return
        in_world = self._frame("target/orientation", m.frame_id, m.stamp_ns)
        if in_world is None:
            return
        n = math.sqrt(sum(c * c for c in m.xyzw))
        if not (math.isfinite(n) and n > 1e-9):
            self._reject(f"target/orientation: {m.xyzw} is not a rotation")
            return
        self.graph.set("orientation", in_world, tuple(c / n for c in m.xyzw))
        self.accepted += 1
        self._request("look-at")

    def _on_mode(self, msg: Received) -> None:
        try:
            name = cdr.decode_string(msg.payload).strip().lower()
        except cdr.CdrError as exc:
            self._reject(str(exc))
            return
        if name == "stabilise":
            name = "stabilize"
        if name not in MODE_NAMES:
            self._reject(f"mode: unknown mode {name!r} (known: {', '.join(MODE_NAMES)})")
            return
        self.accepted += 1
        self._request(name)

    def __call__(self, loop, t: float, out) -> None:
        """Loop observer: apply a requested mode switch in the loop's thread."""
        if self.controller is None:
            self.bind(loop.controller)
        with self._lock:
            name, self._pending = self._pending, None
        if name is None:
            return
        mode = self.modes[name]
        if self.controller.mode is not mode:
            mode.reset()
            self.controller.mode = mode
            log.info("ROS 2: mode %s", name)


__all__ = ["GraphTarget", "MODE_NAMES", "Park", "TargetCommands"]
