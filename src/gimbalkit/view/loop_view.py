"""The loop's side of the view: taps on the rig's source and sink, and a loop observer.

:class:`LoopView` is a :class:`~gimbalkit.control.loop.ControlLoop` observer (the same
mechanism the ROS 2 publisher and the demo's pointing-error meter use). Each cycle it asks
the :class:`~gimbalkit.view.publisher.Schedule` which topics are due, and only when some
are (or an event happened) copies the loop's state into a
:class:`~gimbalkit.view.snapshot.Snapshot` and offers it to the publisher thread: a few
attribute reads and float compares per cycle on the loop's thread, no encoding, no I/O.

The latest sample comes from a :class:`~gimbalkit.devices.sample_tap.SampleTap` around
the rig's source, the servos' present positions from a :class:`SinkTap` around its sink
(whose ``read`` the loop's servo worker calls every ``read_every`` s: the tap keeps the
reading, it never reads itself).
"""

from __future__ import annotations

import math

from gimbalkit.devices.sample_tap import SampleTap
from gimbalkit.quat import from_axis_angle_s, mul_s
from gimbalkit.view.publisher import Schedule, ViewPublisher
from gimbalkit.view.snapshot import Event, Snapshot

#: Loop time, s, between two events about the same kind of fault (servo, source errors).
FAULT_EVENT_EVERY = 1.0


class SinkTap:
    """A joint sink passing everything through and keeping the last read-back.

    Parameters
    ----------
    sink : JointSink
        The wrapped sink; every attribute but ``read`` is its own.

    Attributes
    ----------
    last : tuple of floats or None
        The last positions ``read`` returned (servo radians).
    """

    def __init__(self, sink) -> None:
        self.inner = sink
        self.last: tuple | None = None

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def read(self):
        """The wrapped sink's ``read``, kept as :attr:`last`."""
        pos = self.inner.read()
        self.last = tuple(float(p) for p in pos)
        return pos


class LoopView:
    """A loop observer that feeds the view (see the module's notes).

    Parameters
    ----------
    publisher : ViewPublisher
    schedule : Schedule
    rig : RigModel
        Servo positions to rig joints.
    sample_tap : SampleTap, optional
        Where the latest sample comes from.
    sink_tap : SinkTap, optional
        Where the servos' present positions come from.
    truth : object, optional
        The simulator's truth (the demo's ``RigTruth``: ``base(t)`` → ``q_WB``,
        ``joints()`` → true (pan, tilt), ``rig``), for the true camera pose.
    pointing_error : callable, optional
        ``() -> float`` the current true pointing error, degrees.
    """

    def __init__(
        self,
        publisher: ViewPublisher,
        schedule: Schedule,
        rig,
        sample_tap: SampleTap | None = None,
        sink_tap: SinkTap | None = None,
        truth=None,
        pointing_error=None,
    ) -> None:
        self.publisher = publisher
        self.schedule = schedule
        self.rig = rig
        self.sample_tap = sample_tap
        self.sink_tap = sink_tap
        self.truth = truth
        self.pointing_error = pointing_error
        self._t_prev: float | None = None
        self._compute = (0, 0.0)
        self._failsafes = 0
        self._faults = {"servo": (0, -math.inf), "source": (0, -math.inf)}
        self._mode: str | None = None
        self._started = False

    def _events(self, loop, t: float) -> list:
        st = loop.stats
        events = []
        if not self._started:
            self._started = True
            self.publisher.follow_priority(loop.scheduling, loop.scheduling_cpu)
            events.append(Event(t, "info", f"view attached: loop at {loop.settings.rate_hz:g} Hz"))
        if st.failsafes_total != self._failsafes:
            kept = st.failsafes[self._failsafes :] if self._failsafes < len(st.failsafes) else []
            for e in kept:
                level = "info" if e.action == "resume" else "warning"
                events.append(Event(e.t, level, f"failsafe: {e.reason} -> {e.action}"))
            self._failsafes = st.failsafes_total
        for kind, count, text in (
            ("servo", st.servo_errors, st.last_servo_error),
            ("source", st.source_errors, st.last_source_error),
        ):
            seen, when = self._faults[kind]
            if count != seen and t - when >= FAULT_EVENT_EVERY:
                events.append(Event(t, "error", f"{kind} errors: {count} so far; last: {text}"))
                self._faults[kind] = (count, t)
        mode = getattr(getattr(loop.controller, "mode", None), "__class__", None)
        name = None if mode is None else mode.__name__
        if name != self._mode:
            if self._mode is not None or name is not None:
                events.append(Event(t, "info", f"mode: {self._mode or '-'} -> {name or '-'}"))
            self._mode = name
        return events

    def __call__(self, loop, t: float, out) -> None:
        """Observe one cycle at loop time ``t`` (s); ``out`` None while the loop holds."""
        st = loop.stats
        period = None if self._t_prev is None else t - self._t_prev
        self._t_prev = t
        comp = st.compute
        compute = None
        if comp.count == self._compute[0] + 1:
            compute = comp.total - self._compute[1]
        self._compute = (comp.count, comp.total)
        events = self._events(loop, t)
        due = self.schedule.due(t)
        if not due and not events:
            return
        f = loop.filter
        bias = getattr(f, "gyro_bias", None)
        rig = self.rig
        present = None
        if self.sink_tap is not None and self.sink_tap.last is not None and len(self.sink_tap.last) == 2:
            present = rig.to_joints(*self.sink_tap.last)
        true_camera = None
        if self.truth is not None and ("/tf" in due or "/camera/pose_true" in due):
            tr = self.truth
            q_bc = tr.rig.camera_in_base(*tr.joints())
            fwd = from_axis_angle_s((0.0, -1.0, 0.0), tr.rig.forward_elevation)
            true_camera = mul_s(mul_s(tuple(tr.base(t)), q_bc), fwd)
        err = None
        if self.pointing_error is not None and out is not None:
            err = self.pointing_error()
        snap = Snapshot(
            t=t,
            due=due,
            sample=None if self.sample_tap is None else self.sample_tap.last,
            q=None if loop.q is None else tuple(float(c) for c in loop.q),
            gyro_bias=None if bias is None else tuple(float(c) for c in bias),
            at_rest=getattr(f, "at_rest", None),
            mag_disturbed=getattr(f, "mag_disturbed", None),
            command=None if out is None else (float(out.pan), float(out.tilt)),
            present=present,
            target=None if out is None else tuple(out.target),
            commanded=None if out is None else tuple(out.commanded),
            servo_errors=st.servo_errors,
            holding=loop.holding,
            compute_s=compute,
            period_s=period,
            deadline_misses=st.deadline_misses,
            cycles=st.cycles,
            pointing_error_deg=err,
            true_camera=true_camera,
            events=events,
        )
        self.publisher.offer(snap)


__all__ = ["FAULT_EVENT_EVERY", "LoopView", "SinkTap"]
