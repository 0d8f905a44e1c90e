"""The publisher thread: snapshots in, messages out, never in the producer's way.

The producer (the control loop's thread, ``record``'s or ``replay``'s) calls
:meth:`ViewPublisher.offer`, which appends to a bounded queue and returns without waking
anyone (the publishing thread looks at the queue every ``poll`` s): when the queue is
full (the publishing thread fell behind) the snapshot is dropped and counted in
:attr:`ViewPublisher.dropped`, never waited for. The thread turns each snapshot into the
messages of the topics it is due on and logs them on the SDK's channels; the SDK itself
queues per client (``message_backlog_size``) and drops a slow client's oldest messages,
so a client that stops reading costs the loop nothing.
"""

from __future__ import annotations

import collections
import logging
import os
import threading

from gimbalkit.view import channels as ch
from gimbalkit.view.messages import MessageBuilder
from gimbalkit.view.snapshot import Snapshot

log = logging.getLogger(__name__)


class Schedule:
    """Decides, from a snapshot's time, which topics it is due on (:data:`~gimbalkit.view.channels.RATES_HZ`).

    Parameters
    ----------
    topics : iterable of str
        The topics that exist in this session.
    rates : dict, optional
        Overrides of the channels' maximum rates, Hz (0 = every snapshot).
    """

    def __init__(self, topics, rates: dict | None = None) -> None:
        rates = {**ch.RATES_HZ, **(rates or {})}
        self._dec = {t: ch.Decimator(rates[t]) for t in topics if t != ch.TOPIC_EVENTS}

    def due(self, t: float) -> frozenset:
        """The topics due at time ``t`` (s); advances their decimators."""
        return frozenset(topic for topic, d in self._dec.items() if d.due(t))


class ViewPublisher:
    """Publishes snapshots on the view's channels from its own thread.

    Parameters
    ----------
    channels : dict
        ``topic -> channel`` (:func:`~gimbalkit.view.channels.create_channels`).
    builder : MessageBuilder
    max_queue : int
        Snapshots waiting beyond this are dropped (and counted).
    poll : float
        s between the thread's looks at the queue. The producer never wakes the thread:
        a wake-up per snapshot cost the loop's thread ~0.8 ms (waking a thread that then
        wants the interpreter lock), a deque append costs it well under a microsecond.
        The price is up to ``poll`` s of extra latency.

    Attributes
    ----------
    dropped : int
        Snapshots dropped because the queue was full.
    published : dict
        Messages logged per topic.
    errors : int
        Snapshots whose publishing raised (logged, the thread goes on).
    """

    def __init__(
        self, channels: dict, builder: MessageBuilder, max_queue: int = 512, poll: float = 0.01
    ) -> None:
        if max_queue < 1:
            raise ValueError(f"max_queue must be >= 1, got {max_queue}")
        if not poll > 0:
            raise ValueError(f"poll must be > 0 s, got {poll}")
        self.poll = float(poll)
        self.channels = channels
        self.builder = builder
        self.max_queue = int(max_queue)
        self.dropped = 0
        self.errors = 0
        self.published: dict[str, int] = dict.fromkeys(channels, 0)
        self._q: collections.deque = collections.deque()
        self._wake = threading.Event()
        self._stop = False
        self._rt_priority: int | None = None
        self._rt_cpu: int | None = None
        #: How the publishing thread is scheduled (see :meth:`follow_priority`).
        self.scheduling = "normal"
        self._idle = threading.Event()
        self._idle.set()
        self._thread = threading.Thread(target=self._run, name="view-publisher", daemon=True)
        self._thread.start()

    def follow_priority(self, scheduling: str, cpu: int | None = None) -> None:
        """Run the publishing thread at real-time priority one below a loop's, on its CPU.

        Parameters
        ----------
        scheduling : str
            The loop's scheduling (:attr:`ControlLoop.scheduling`): ``"SCHED_FIFO N"``
            makes this thread ``SCHED_FIFO N-1`` from its next wake-up; anything else
            changes nothing.
        cpu : int, optional
            The loop's CPU (:attr:`ControlLoop.scheduling_cpu`): the thread is pinned to
            it, so it fills the loop's idle time there and never takes a CPU from the
            processes kept off the loop's (the demo's twins).

        Notes
        -----
        The publishing thread holds the interpreter lock while it builds messages. At
        normal priority on a busy machine the OS can preempt it in the middle, and a
        SCHED_FIFO loop thread then waits for the lock until the preempted thread is
        scheduled again (a priority inversion: the demo saw a 0.9 s cycle under a load
        of 12 on 2 CPUs). Just below the loop's priority, on the loop's CPU, it runs
        while the loop sleeps, is preempted only by the loop, and lets go of the lock
        within the interpreter's switch interval when the loop wants it.
        """
        parts = str(scheduling).split()
        if len(parts) == 2 and parts[0] == "SCHED_FIFO" and parts[1].isdigit():
            self._rt_priority = max(1, int(parts[1]) - 1)
            self._rt_cpu = cpu
            self._wake.set()

    def _apply_priority(self) -> None:
        want, self._rt_priority = self._rt_priority, None
        if want is None or not hasattr(os, "sched_setscheduler"):
            return
        where = ""
        if self._rt_cpu is not None and hasattr(os, "sched_setaffinity"):
            try:
                os.sched_setaffinity(0, {int(self._rt_cpu)})
                where = f" on CPU {int(self._rt_cpu)}"
            except OSError:
                pass  # any CPU will do
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(want))  # 0: this thread
            self.scheduling = f"SCHED_FIFO {want}{where}"
        except OSError as exc:
            self.scheduling = f"normal (SCHED_FIFO refused: {exc.strerror or exc})"

    def offer(self, snap: Snapshot) -> bool:
        """Queue ``snap`` for publishing; False (and counted) when the queue is full."""
        if len(self._q) >= self.max_queue:
            self.dropped += 1
            return False
        self._idle.clear()
        self._q.append(snap)  # no wake-up: the thread polls (see ``poll``)
        return True

    def flush(self, timeout: float = 10.0) -> bool:
        """Wait until every queued snapshot is published; False on timeout."""
        self._wake.set()
        return self._idle.wait(timeout)

    def _run(self) -> None:
        while True:
            self._wake.wait(self.poll)
            self._wake.clear()
            if self._rt_priority is not None:
                self._apply_priority()
            while self._q:
                snap = self._q.popleft()
                try:
                    self.publish(snap)
                except Exception as exc:  # a bad snapshot must not end the publishing thread
                    self.errors += 1
                    log.error("view publishing failed: %s: %s", type(exc).__name__, exc)
            if not self._q:
                self._idle.set()
            if self._stop and not self._q:
                return

    def _sinks(self, topic: str) -> bool:
        channel = self.channels.get(topic)
        return channel is not None and channel.has_sinks()

    def _log(self, topic: str, msg, ns: int) -> None:
        channel = self.channels.get(topic)
        if channel is None or msg is None:
            return
        channel.log(msg, log_time=ns)
        self.published[topic] += 1

    def publish(self, s: Snapshot) -> None:
        """Log the messages of snapshot ``s`` on the topics it is due on (this thread)."""
        b = self.builder
        ns = b.stamps.ns(s.t)
        # Only what some sink (a subscribed client, the MCAP file) takes is built at all:
        # with nobody watching the view costs the producer's process next to nothing.
        due = {t for t in s.due if self._sinks(t)}
        for ev in s.events if self._sinks(ch.TOPIC_EVENTS) else ():
            self._log(ch.TOPIC_EVENTS, b.log(b.stamps.ns(ev.t), ev), b.stamps.ns(ev.t))
        if ch.TOPIC_TF in due:
            self._log(ch.TOPIC_TF, b.transforms(ns, s), ns)
        if ch.TOPIC_SCENE in due:
            self._log(ch.TOPIC_SCENE, b.scene(ns, s), ns)
        if ch.TOPIC_CAMERA_POSE in due:
            q_wc = b.camera_in_world(s)
            if q_wc is not None:
                self._log(ch.TOPIC_CAMERA_POSE, b.camera_pose(ns, q_wc), ns)
        if ch.TOPIC_CAMERA_TRUE in due and s.true_camera is not None:
            self._log(ch.TOPIC_CAMERA_TRUE, b.camera_pose(ns, s.true_camera), ns)
        if s.sample is not None:
            ns_s = b.stamps.ns(s.sample.t)
            if ch.TOPIC_IMU_RAW in due:
                self._log(ch.TOPIC_IMU_RAW, b.imu(ns_s, s, "raw"), ns_s)
            if ch.TOPIC_IMU_CALIBRATED in due:
                self._log(ch.TOPIC_IMU_CALIBRATED, b.imu(ns_s, s, "calibrated"), ns_s)
        if ch.TOPIC_ORIENTATION in due:
            self._log(ch.TOPIC_ORIENTATION, b.orientation(ns, s), ns)
        if ch.TOPIC_FILTER in due:
            self._log(ch.TOPIC_FILTER, b.filter_state(ns, s), ns)
        if ch.TOPIC_JOINTS in due and (s.command is not None or s.present is not None or s.holding):
            self._log(ch.TOPIC_JOINTS, b.joints(ns, s), ns)
        if ch.TOPIC_LOOP in due and s.cycles:
            self._log(ch.TOPIC_LOOP, b.loop(ns, s), ns)
        if ch.TOPIC_POINTING_ERROR in due and s.pointing_error_deg is not None:
            self._log(ch.TOPIC_POINTING_ERROR, {"t": ns / 1e9, "error_deg": float(s.pointing_error_deg)}, ns)

    def close(self, timeout: float = 10.0) -> None:
        """Publish what is queued, then stop the thread."""
        self._stop = True
        self._wake.set()
        self._thread.join(timeout)


__all__ = ["Schedule", "ViewPublisher"]
