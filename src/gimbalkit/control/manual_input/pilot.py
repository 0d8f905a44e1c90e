"""The manual pilot: input devices' commands applied to the control loop's modes.

:class:`ManualPilot` is a loop observer (like the ROS 2 target commands): readers post
:class:`~gimbalkit.control.manual_input.actions.Command` values from their own threads,
and once per cycle, in the loop's thread, the pilot

1. applies them: a rate command drives its :class:`~gimbalkit.control.modes.Manual` mode
   (switching the controller to it, starting from the commanded pointing), the mode
   actions switch the controller to the rig's own mode, to :class:`~gimbalkit.control.modes.Park`,
   or back to the base's forward axis (``centre``), ``quit`` stops the loop;
2. applies the dead-man rule (:class:`~gimbalkit.control.manual_input.deadman.DeadMan`):
   a non-zero rate with no input for the timeout is set to zero (the world pointing
   held), recorded as a failsafe event ``manual input silent`` / ``hold``; a device that
   is lost holds at once;
3. shows its state in the status line (``manual=`` and, while moving, ``man_rate=``).

Everything the pilot commands goes through the controller's slerp trajectory (rate and
acceleration limits) and its inverse kinematics (joint limits, counted in
``ik_clamped_cycles``), like every other command. A manual pointing that runs into a joint
limit is pulled back to what the joints reach, so it does not wind up beyond the limit.
"""

from __future__ import annotations

import collections
import math
from typing import Any

from gimbalkit.config import ManualSpec
from gimbalkit.control.manual_input.actions import Command
from gimbalkit.control.manual_input.deadman import DeadMan
from gimbalkit.control.manual_input.mapping import camera_rate
from gimbalkit.control.modes import Manual, Mode, Park, Stabilise
from gimbalkit.control.targets import az_el_from_direction

#: Mode changes kept in :meth:`ManualPilot.summary` (later ones are only counted).
MAX_CHANGES = 1000


class ManualPilot:
    """Applies manual input commands to a running :class:`~gimbalkit.control.loop.ControlLoop`.

    Parameters
    ----------
    spec : ManualSpec
        Dead-man timeout and rates (``[manual]`` in rig.toml).
    input_name : str
        What drives it, for the report (``keyboard``, ``gamepad:/dev/input/event3``).

    Attributes
    ----------
    mode_name : str
        The mode the controller runs: ``manual``, ``stabilise`` or ``park``
        (:attr:`state` tells holding from moving).
    right, up : float
        The rate command in force, rad/s (turn right, nose up).
    """

    def __init__(self, spec: ManualSpec | None = None, input_name: str = "manual"):
        self.spec = spec or ManualSpec()
        self.input_name = input_name
        self.deadman = DeadMan(self.spec.deadman)
        self.manual = Manual(frame="camera")
        self._queue: collections.deque[Command] = collections.deque()
        self._active: Mode | None = None  # the mode the pilot last gave the controller
        self.controller: Any = None
        self.rig_mode: Mode | None = None
        self.park: Park | None = None
        self.mode_name = "stabilise"
        self.right = 0.0
        self.up = 0.0
        self.counts: collections.Counter[str] = collections.Counter()
        self.changes: list[dict] = []
        self.changes_total = 0
        self.lost = ""
        self._commanded: tuple | None = None
        self._t0: float | None = None

    # -- from the readers' threads ------------------------------------------------------
    def post(self, command: Command) -> None:
        """Queue one command (thread-safe; applied at the loop's next cycle)."""
        self._queue.append(command)  # deque.append is atomic: no lock needed

    # -- in the loop's thread -----------------------------------------------------------
    def bind(self, controller) -> None:
        """Drive ``controller`` (a :class:`~gimbalkit.control.modes.PointingController`);
        its present mode is the rig's own mode (``stabilise``)."""
        self.controller = controller
        base = controller.mode
        self.park = Park(controller.rig)
        if isinstance(base, Manual):
            # The rig runs manual already ([mode] name = "manual"): the input drives it,
            # holding until the first rate; "stabilise" is then a plain Stabilise.
            self.rig_mode = Stabilise()
            self._switch(self.manual, "manual")
        else:
            self.rig_mode = base
            self._active = base

    @property
    def moving(self) -> bool:
        """Whether a non-zero rate is in force (in manual mode)."""
        return self.mode_name == "manual" and not self._displaced and (self.right != 0.0 or self.up != 0.0)

    @property
    def _displaced(self) -> bool:
        """Whether something else (the ROS 2 mode topic) switched the controller's mode."""
        return self.controller is not None and self.controller.mode is not self._active

    def __call__(self, loop, t: float, out) -> None:
        """Loop observer: apply the queued commands and the dead-man rule at cycle time ``t``."""
        if self.controller is None:
            self.bind(loop.controller)
        if self._t0 is None:
            self._t0 = loop.stats.t_start
        if out is not None:
            self._commanded = out.commanded
            if out.ik.clamped and self.controller.mode is self.manual:
                # Anti-windup: continue from what the joints reach, not from beyond the limit.
                rig = self.controller.rig
                q_wb = rig.base_in_world(tuple(loop.q))
                self.manual.start_at(rig.forward_in_world(q_wb, out.pan, out.tilt))
        batch = []
        while self._queue:
            batch.append(self._queue.popleft())
        for cmd in batch:
            self.counts[cmd.kind] += 1
            self._apply(loop, t, cmd)
        if batch and not self.lost:
            self.deadman.touch(t)
        if self.deadman.check(t, self.moving):
            self._set_rate(0.0, 0.0)
            self._record(t, f"dead-man: no input for {self.spec.deadman:g} s")
            loop.failsafe(t, f"manual input silent for {self.spec.deadman:g} s", "hold")
        self._status(loop)

    def _apply(self, loop, t: float, cmd: Command) -> None:
        kind = cmd.kind
        why = f"{kind} ({cmd.detail})" if cmd.detail else kind
        if kind == "alive":
            return
        if kind == "lost":
            self.lost = cmd.detail or "device lost"
            self._set_rate(0.0, 0.0)
            self._to_manual()
            self._record(t, why)
            loop.failsafe(t, f"manual input lost: {self.lost}", "hold")
            return
        if kind == "rate":
            right = self.right if cmd.right is None else float(cmd.right)
            up = self.up if cmd.up is None else float(cmd.up)
            was = self.state
            if (self.mode_name != "manual" or self._displaced) and (right != 0.0 or up != 0.0):
                self._to_manual()
            if self.mode_name == "manual":
                self._set_rate(right, up)
            if self.state != was:
                self._record(t, why)
            return
        if kind in ("manual", "hold"):
            self._set_rate(0.0, 0.0)
            self._to_manual()
        elif kind == "centre":
            self._set_rate(0.0, 0.0)
            self.manual.reset()  # restarts along the base's forward axis, levelled
            self._switch(self.manual, "manual")
        elif kind == "stabilise":
            self._set_rate(0.0, 0.0)
            if self.rig_mode is not None:
                self.rig_mode.reset()
                self._switch(self.rig_mode, "stabilise")
        elif kind == "park":
            self._set_rate(0.0, 0.0)
            if self.park is not None:
                self._switch(self.park, "park")
        elif kind == "quit":
            loop.stop()
        else:
            return  # faster / slower change the keyboard's own rate; counted only
        self._record(t, why)

    def _to_manual(self) -> None:
        """Switch to the manual mode, continuing from the commanded pointing."""
        if self.controller.mode is not self.manual:
            if self._commanded is not None:
                self.manual.start_at(self._commanded)
            else:
                self.manual.reset()
        self._switch(self.manual, "manual")

    def _switch(self, mode: Mode, name: str) -> None:
        self.controller.mode = mode
        self._active = mode
        self.mode_name = name

    def _set_rate(self, right: float, up: float) -> None:
        self.right, self.up = right, up
        self.manual.set_rate(camera_rate(right, up))

    @property
    def state(self) -> str:
        """The pilot's state word: ``manual`` (moving), ``hold`` (manual, still), ``stabilise``,
        ``park``, ``lost`` (the device is gone: holding), or the name of a mode something
        else switched to (the ROS 2 ``mode`` topic)."""
        if self.lost:
            return "lost"
        if self._displaced:
            return str(getattr(self.controller.mode, "name", "") or "other")
        if self.mode_name == "manual":
            return "manual" if self.moving else "hold"
        return self.mode_name

    def _record(self, t: float, why: str) -> None:
        self.changes_total += 1
        if len(self.changes) >= MAX_CHANGES:
            return
        entry = {"t": round(t - (self._t0 or 0.0), 4), "state": self.state, "why": why}
        if self._commanded is not None:
            az, el = az_el_from_direction(self._commanded)
            entry["commanded_az_deg"] = round(math.degrees(az), 3)
            entry["commanded_el_deg"] = round(math.degrees(el), 3)
        self.changes.append(entry)

    def status_text(self) -> dict[str, str]:
        """The status line's fields: ``manual`` (state) and, while moving, ``man_rate``."""
        state = self.state
        if self.deadman.tripped and state == "hold":
            state = "hold(dead-man)"
        fields = {"manual": state}
        if self.moving:
            fields["man_rate"] = f"{math.degrees(self.right):+.0f}/{math.degrees(self.up):+.0f}°/s"
        return fields

    def _status(self, loop) -> None:
        fields = self.status_text()
        loop.status_fields.pop("man_rate", None)
        loop.status_fields.update(fields)

    def summary(self) -> dict:
        """What the pilot did, JSON-ready: input, settings, command counts, mode changes."""
        return {
            "input": self.input_name,
            "deadman_s": self.spec.deadman,
            "state": self.state,
            "commands": dict(sorted(self.counts.items())),
            "deadman_trips": self.deadman.trips,
            "lost": self.lost,
            "changes": list(self.changes),
            "changes_total": self.changes_total,
        }


__all__ = ["MAX_CHANGES", "ManualPilot"]
