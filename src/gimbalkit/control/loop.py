"""The fixed-rate control loop: source → filter → controller → servos → recorder.

Each cycle (default 200 Hz) the loop

1. takes every sample that has arrived from the source without waiting
   (``read(timeout=0)``) and feeds each to the filter with its own time step;
2. if no sample arrived for ``stale_timeout`` seconds, *holds*: no new servo command is
   sent (the servos keep the last one) until samples flow again;
3. otherwise asks the controller for the joint command and hands it to the servo sink;
4. queues samples, the estimate and the command to the recorder (which writes in its own
   thread, so recording never slows the loop);
5. sleeps until the next slot of its fixed schedule.

It measures each cycle's compute time and counts *deadline misses*: cycles that finish
after the start of the next slot (the schedule then skips the missed slots rather than
bursting to catch up). The clock is injected (:class:`MonotonicClock` for real runs,
:class:`SimulatedClock` for deterministic tests), so the loop never reads time itself.

A slow servo bus never stalls the loop: with ``threaded_sink=True`` the sink is written by
a worker thread through a one-slot mailbox (a command the worker has not sent yet is
replaced by the newer one and counted in ``servo_overwritten``); while no command comes
(holding) it keeps reading the servos back every ``read_every`` s, so a servo watchdog
only fires when the host really stopped talking.

Failsafes follow a :class:`~gimbalkit.control.safety.SafetyPolicy`: a lost IMU holds,
then escalates (park, torque off or exit) and resumes when samples return; servo
read-backs that keep failing (``max_servo_errors`` in a row, timeouts and corrupt replies
counted even when the sink rode through them) or one hardware alert end the run. Each is
recorded as ``{t, reason, action}`` in :attr:`LoopStats.failsafes`, in the report and in
the log (a recorder with ``record_event``).

On every exit — end of duration, end of a log, Ctrl-C, a failsafe, an error — the sink is
put in its configured safe state (torque off, or hold) before :meth:`ControlLoop.run`
returns; that attempt has a deadline (``safe_state_timeout``), after which the run ends
anyway with ``safe_state_ok`` False and the reason in ``last_servo_error``.
"""

from __future__ import annotations

import gc
import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gimbalkit.control.cycle_stats import CycleTimes
from gimbalkit.control.safety import FailsafeEvent, SafetyPolicy
from gimbalkit.control.status import rest_word
from gimbalkit.devices.sink import JointLimitError
from gimbalkit.errors import DeviceError, ProtocolError

#: What a sink's write or read may raise that the loop counts and rides through: a device
#: or bus failure (transports raise OSError), or a command its limits refused (nothing sent).
SINK_ERRORS = (DeviceError, OSError, JointLimitError)
#: What a source's read may raise that the loop counts and rides through: a device,
#: transport or framing failure.
SOURCE_ERRORS = (DeviceError, ProtocolError, OSError)

#: Why a run ended.
END_DURATION = "duration"
END_SOURCE = "source ended"
END_INTERRUPT = "interrupted"
END_SERVO = "servo failure"
END_STOP = "stopped"
END_FAILSAFE = "failsafe"

#: Failsafe events kept in :attr:`LoopStats.failsafes` (later ones are only counted).
MAX_FAILSAFE_EVENTS = 1000


_DEFAULT_POLICY = SafetyPolicy()


def is_hardware_alert(exc: BaseException) -> bool:
    """True for a sink error that reports a servo's own hardware fault (an exception with
    a true ``hardware_alert`` attribute, e.g. a Dynamixel overload: the servo goes limp)."""
    return bool(getattr(exc, "hardware_alert", False))


class MonotonicClock:
    """The host's monotonic clock; :meth:`sleep_until` sleeps (no busy-waiting)."""

    def now(self) -> float:
        """Seconds on :func:`time.monotonic`."""
        return time.monotonic()

    def sleep_until(self, t: float) -> None:
        """Sleep until monotonic time ``t`` (returns at once if it has passed)."""
        dt = t - time.monotonic()
        if dt > 0:
            time.sleep(dt)


class SimulatedClock:
    """A clock that only moves when told to, for deterministic loop runs.

    Parameters
    ----------
    t0 : float
        Start time, s.

    Notes
    -----
    Simulators register with :meth:`on_advance` and step their state whenever the loop
    sleeps, so a whole run is reproducible bit for bit.
    """

    def __init__(self, t0: float = 0.0):
        self.t = float(t0)
        self._listeners: list[Callable[[float], None]] = []

    def now(self) -> float:
        """Current simulated time, s."""
        return self.t

    def advance(self, dt: float) -> None:
        """Move time forward by ``dt`` s (e.g. to model compute time or a stall)."""
        self.sleep_until(self.t + dt)

    def sleep_until(self, t: float) -> None:
        """Jump to ``t`` (never backwards) and notify listeners (simulators stepping along)."""
        if t > self.t:
            self.t = float(t)
            for fn in self._listeners:
                fn(self.t)

    def on_advance(self, fn) -> None:
        """Call ``fn(t)`` every time the clock moves."""
        self._listeners.append(fn)


def request_realtime(priority: int = 20) -> str:
    """Ask the OS to run the calling thread at real-time priority (Linux SCHED_FIFO).

    A control loop that sleeps most of each period needs little CPU but must wake on time;
    on a busy machine the normal scheduler can delay a wake-up by several milliseconds.
    Needs root or CAP_SYS_NICE (or an rtprio limit); without it nothing changes.

    Parameters
    ----------
    priority : int
        SCHED_FIFO priority, 1-99 (20 leaves room above for kernel threads and IRQs).

    Returns
    -------
    str
        ``"SCHED_FIFO <priority>"`` on success, else why not (the scheduling is unchanged).
    """
    if not hasattr(os, "sched_setscheduler"):
        return "normal (this OS has no sched_setscheduler)"
    try:
        # pid 0 = the calling thread on Linux; the simulator and writer threads stay normal.
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError) as exc:
        return f"normal (SCHED_FIFO refused: {exc.strerror or exc})"
    return f"SCHED_FIFO {priority}"


def release_realtime() -> None:
    """Return the calling thread to the normal scheduler (undoes :func:`request_realtime`)."""
    if hasattr(os, "sched_setscheduler"):
        try:
            os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except OSError:
            pass


@dataclass
class LoopSettings:
    """Loop parameters.

    Attributes
    ----------
    rate_hz : float
        Cycle rate, Hz.
    stale_timeout : float
        s without a sample after which the loop holds (stops commanding motion).
    status_every : float
        s between status lines (when a status callback is given).
    max_servo_errors : int or None
        Consecutive failed servo writes, or consecutive failed read-backs, that end the
        run (servo failure); single errors are counted and ridden through. None: the
        safety policy's.
    threaded_sink : bool
        Write the servos from a worker thread (real runs) or inline (deterministic tests).
    read_every : float
        s between read-backs of the present joint positions (0 = never); done by the
        worker thread when ``threaded_sink``, inline otherwise.
    cpu : int or None
        Pin the loop thread (and the threads it starts) to this CPU while it runs; with
        ``realtime``, a CPU that takes few interrupts (Linux routes most to CPU 0) cuts
        the worst wake-up latency.
    freeze_gc : bool
        ``gc.freeze()`` everything alive when the run starts, so the garbage collector's
        full passes stay short (undone at the end).
    realtime : bool
        Run the loop thread at SCHED_FIFO priority while it cycles (see
        :func:`request_realtime`); it returns to normal scheduling before the safe state
        is applied (drivers that busy-wait for replies must not starve other threads).
    safety : SafetyPolicy or None
        Failsafes: IMU-lost escalation, servo fault limits, the safe state's deadline.
        None: the defaults (a :class:`~gimbalkit.control.rig.Rig` fills in its config's).
    """

    rate_hz: float = 200.0
    stale_timeout: float = 0.1
    status_every: float = 0.5
    max_servo_errors: int | None = None
    threaded_sink: bool = True
    read_every: float = 0.1
    realtime: bool = False
    freeze_gc: bool = True
    cpu: int | None = None
    safety: SafetyPolicy | None = None

    @property
    def policy(self) -> SafetyPolicy:
        """The safety policy in force (the defaults when ``safety`` is None)."""
        return self.safety if self.safety is not None else _DEFAULT_POLICY

    @property
    def servo_error_limit(self) -> int:
        """The consecutive servo failures that end a run."""
        return int(
            self.max_servo_errors if self.max_servo_errors is not None else self.policy.max_servo_errors
        )

    def __post_init__(self):
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"loop rate must be > 0 Hz, got {self.rate_hz!r}")
        if not (self.stale_timeout > 0):
            raise ValueError(f"stale_timeout must be > 0 s, got {self.stale_timeout!r}")


@dataclass
class LoopStats:
    """What the loop counted and measured over a run (all times in s), in fixed memory
    (per-cycle compute times go into a :class:`CycleTimes` histogram)."""

    cycles: int = 0
    deadline_misses: int = 0
    samples: int = 0
    commands: int = 0
    servo_errors: int = 0
    servo_overwritten: int = 0
    consecutive_servo_errors: int = 0
    read_errors: int = 0
    consecutive_read_errors: int = 0
    hardware_alerts: int = 0
    last_servo_error: str = ""
    source_errors: int = 0
    last_source_error: str = ""
    stale_cycles: int = 0
    stale_events: int = 0
    clamped: int = 0
    t_start: float = 0.0
    t_end: float = 0.0
    end_reason: str = ""
    safe_state_ok: bool = False
    compute: CycleTimes = field(default_factory=CycleTimes)
    failsafes: list = field(default_factory=list)
    failsafes_total: int = 0

    def compute_summary(self) -> dict:
        """Median, p99 (within 1 %, :class:`CycleTimes`), mean and max per-cycle compute
        time, µs."""
        return self.compute.summary_us()

    def rate_hz(self) -> float:
        """Achieved cycle rate, Hz."""
        span = self.t_end - self.t_start
        return self.cycles / span if span > 0 else 0.0


class _SinkWorker:
    """Writes servo commands from its own thread through a one-slot mailbox."""

    def __init__(self, sink, stats: LoopStats, read_every: float, on_read=None):
        self.sink = sink
        self.stats = stats
        self.read_every = read_every
        self.on_read = on_read
        self._cond = threading.Condition()
        self._slot = None
        self._actions: list = []
        self._stop = False
        self._last_read = -math.inf
        self._thread = threading.Thread(target=self._run, name="servo-writer", daemon=True)
        self._thread.start()

    def post(self, positions) -> None:
        with self._cond:
            if self._slot is not None:
                self.stats.servo_overwritten += 1
            self._slot = positions
            self._cond.notify()

    def call(self, fn) -> None:
        """Run ``fn(sink)`` in the worker thread before the next command (e.g. torque off)."""
        with self._cond:
            self._actions.append(fn)
            self._cond.notify()

    def _run(self) -> None:
        while True:
            with self._cond:
                while self._slot is None and not self._actions and not self._stop:
                    # Holding: wake anyway to read the servos back (a heartbeat on the bus).
                    if not self._cond.wait(self.read_every if self.read_every > 0 else None):
                        break
                if self._stop and self._slot is None and not self._actions:
                    return
                positions, self._slot = self._slot, None
                actions, self._actions = self._actions, []
            for fn in actions:
                _act(self.sink, fn, self.stats)
            if positions is not None:
                _write(self.sink, positions, self.stats)
            if self.read_every > 0:
                now = time.monotonic()
                if now - self._last_read >= self.read_every:
                    self._last_read = now
                    _read_back(self.sink, self.stats, self.on_read, now)

    def stop(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify()
        self._thread.join(timeout=2.0)


def _write(sink, positions, stats: LoopStats) -> None:
    try:
        sink.write(positions)
    except SINK_ERRORS as exc:  # bus/servo errors are counted, the loop keeps going
        stats.servo_errors += 1
        stats.consecutive_servo_errors += 1
        stats.last_servo_error = f"{type(exc).__name__}: {exc}"
    else:
        stats.commands += 1
        stats.consecutive_servo_errors = 0


def _act(sink, fn, stats: LoopStats) -> None:
    try:
        fn(sink)
    except SINK_ERRORS as exc:
        stats.servo_errors += 1
        stats.last_servo_error = f"{type(exc).__name__}: {exc}"


def _read_back(sink, stats: LoopStats, on_read, t) -> None:
    """Read the joints back; count failures, including those the sink rode through
    (its ``last_read_failures``), and note a hardware alert for the loop to act on."""
    try:
        pos = sink.read()
    except SINK_ERRORS as exc:
        stats.servo_errors += 1
        stats.read_errors += 1
        stats.consecutive_read_errors += 1
        stats.last_servo_error = f"{type(exc).__name__}: {exc}"
        if is_hardware_alert(exc):
            stats.hardware_alerts += 1
        return
    absorbed = getattr(sink, "last_read_failures", None)
    if absorbed:
        # Ridden through by the sink (the last good reading reused): not a servo error
        # of the run, but a failed read-back all the same.
        stats.read_errors += 1
        stats.consecutive_read_errors += 1
        first = next(iter(absorbed.values()))
        stats.last_servo_error = f"{type(first).__name__}: {first}"
    else:
        stats.consecutive_read_errors = 0
    if on_read is not None:
        on_read(t, pos)


class ControlLoop:
    """Run source → filter → controller → sink → recorder at a fixed rate.

    Parameters
    ----------
    source : gimbalkit.devices.source.Source
        Opened sample source.
    filt : gimbalkit.filters.OrientationFilter
    controller : gimbalkit.control.modes.PointingController
    sink : gimbalkit.devices.sink.JointSink
        Opened servo sink (commanded in servo radians).
    clock : MonotonicClock or SimulatedClock
    settings : LoopSettings
    recorder : object with record_sample / record_orientation / record_joints, optional
    status : callable(str), optional
        Receives a status line every ``settings.status_every`` s.
    observers : list of callable(loop, t, output), optional
        Called at the end of each commanding cycle (``output`` is the
        :class:`~gimbalkit.control.modes.ControlOutput`, or None while holding); the demo
        uses this to measure pointing error against the simulator's truth.
    """

    def __init__(
        self,
        source,
        filt,
        controller,
        sink,
        clock,
        settings: LoopSettings | None = None,
        recorder=None,
        status=None,
        observers=None,
    ):
        self.source = source
        self.filter = filt
        self.controller = controller
        self.sink = sink
        self.clock = clock
        self.settings = settings or LoopSettings()
        self.recorder = recorder
        self.status = status
        self.observers = list(observers or [])
        self.stats = LoopStats()
        #: How the loop thread was scheduled ("normal", or "SCHED_FIFO 20"), and its CPU.
        self.scheduling = "normal"
        self.scheduling_cpu: int | None = None
        #: Extra fields observers may add to the status line (name -> text).
        self.status_fields: dict[str, str] = {}
        self.q = None
        #: The latest sample's gyro rate minus the filter's bias estimate, sensor frame, rad/s.
        self.rate: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.last_output = None
        self.holding = True
        self._stop = threading.Event()
        self._last_sample_t = None
        self._last_rx: float | None = None
        self._joint_names = tuple(getattr(sink, "names", ()) or ("pan", "tilt"))
        self._escalated: str | None = None  # the IMU-lost action in force, if any
        self._park_cmd: np.ndarray | None = None  # the park ramp's last command (servo rad)
        self._last_cmd: Any = None  # the last command sent (servo rad)
        self._failsafe_end: str | None = None
        # How to run an action on the sink (set by run: through the worker, or inline).
        self._call: Callable[[Callable[[Any], object]], None] = lambda fn: _act(self.sink, fn, self.stats)
        self._lost_recorded = False

    def stop(self) -> None:
        """Ask a running loop to finish after the current cycle (thread-safe)."""
        self._stop.set()

    # -- failsafes --------------------------------------------------------------------
    def failsafe(self, t: float, reason: str, action: str) -> None:
        """Record one failsafe event (report, log) — the loop calls this itself; a caller
        may add its own (e.g. a supervisor that stopped the run)."""
        st = self.stats
        st.failsafes_total += 1
        if len(st.failsafes) < MAX_FAILSAFE_EVENTS:
            st.failsafes.append(FailsafeEvent(t, reason, action))
        rec = self.recorder
        if rec is not None and hasattr(rec, "record_event"):
            rec.record_event(t, reason, action)

    def _imu_lost(self, now: float, post) -> None:
        """Holding without samples: escalate after the failsafe timeout."""
        pol = self.settings.policy
        since = self._last_rx if self._last_rx is not None else self.stats.t_start
        if self._escalated is None and now - since >= pol.failsafe_timeout and pol.imu_lost != "hold":
            self._escalated = pol.imu_lost
            what = {"park": "park", "torque-off": "torque off", "exit": "exit"}[pol.imu_lost]
            self.failsafe(now, f"imu lost for {now - since:.2f} s", what)
            if pol.imu_lost == "exit":
                self._failsafe_end = "imu lost"
            elif pol.imu_lost == "torque-off":
                self._call(lambda sink: (getattr(sink, "torque_off", None) or sink.safe_state)())
            else:
                start = self._last_cmd if self._last_cmd is not None else self._read_now()
                self._park_cmd = None if start is None else np.asarray(start, dtype=np.float64).copy()
        if self._escalated == "park" and self._park_cmd is not None:
            target = np.asarray(pol.park if pol.park is not None else np.zeros(len(self._park_cmd)))
            step = pol.park_rate / self.settings.rate_hz
            self._park_cmd = self._park_cmd + np.clip(target - self._park_cmd, -step, step)
            post(self._park_cmd.copy())
            self._last_cmd = self._park_cmd

    def _read_now(self):
        try:
            pos = np.asarray(self.sink.read(), dtype=np.float64)
        except SINK_ERRORS:
            return None
        return pos if np.all(np.isfinite(pos)) else None

    def _imu_back(self, now: float) -> None:
        if not self._lost_recorded:
            return  # the first samples of the run: nothing was lost
        self._lost_recorded = False
        action, self._escalated = self._escalated, None
        if action == "torque-off":
            resume = getattr(self.sink, "resume", None)
            if resume is not None:
                self._call(lambda sink: sink.resume())
        if action in ("park", "torque-off") and self._last_cmd is not None:
            # Start the trajectory where the joints were last sent, not where it left off.
            reset = getattr(self.controller, "reset", None)
            joints = getattr(self.controller, "rig", None)
            if reset is not None and joints is not None and len(self._last_cmd) == 2:
                rig = self.controller.rig
                reset(
                    (
                        rig.pan_servo.to_joint(float(self._last_cmd[0])),
                        rig.tilt_servo.to_joint(float(self._last_cmd[1])),
                    )
                )
        self._park_cmd = None
        self.failsafe(now, "imu back", "resume")

    def _servo_failsafe(self, now: float) -> bool:
        """True when the servos' state ends the run (recorded as a failsafe)."""
        st = self.stats
        limit = self.settings.servo_error_limit
        if st.hardware_alerts:
            self.failsafe(now, f"servo hardware alert: {st.last_servo_error}", "safe state, exit")
            return True
        if st.consecutive_read_errors >= limit:
            self.failsafe(
                now,
                f"servo read-back lost ({st.consecutive_read_errors} in a row): {st.last_servo_error}",
                "safe state, exit",
            )
            return True
        if st.consecutive_servo_errors >= limit:
            self.failsafe(
                now,
                f"servo writes failing ({st.consecutive_servo_errors} in a row): {st.last_servo_error}",
                "safe state, exit",
            )
            return True
        return False

    # -- one cycle --------------------------------------------------------------------
    def _ingest(self, now: float) -> None:
        try:
            batch = self.source.read(timeout=0)
        except EOFError:
            raise
        except SOURCE_ERRORS as exc:  # a flaky transport: count it, try again next cycle
            self.stats.source_errors += 1
            self.stats.last_source_error = f"{type(exc).__name__}: {exc}"
            return
        if not batch:
            return
        f = self.filter
        rec = self.recorder
        for s in batch:
            dt = None
            last = self._last_sample_t
            if last is not None:
                # The sample's real step: the filter applies the timing rules itself
                # (gimbalkit.filters.base, Time: a repeated stamp is a correction without
                # prediction, a gap or clock jump one nominal period). A stamp before the
                # previous one (a source clock stepping back) counts as a repeated one and
                # the time base stays at the latest stamp.
                dt = max(0.0, s.t - last)
            self._last_sample_t = s.t if last is None else max(last, s.t)
            self.q = f.update(s.gyr, s.acc, s.mag, dt)
            if rec is not None:
                rec.record_sample(s)
        last = batch[-1]
        bias = getattr(f, "gyro_bias", None)
        g = last.gyr
        if bias is not None:
            self.rate = (float(g[0] - bias[0]), float(g[1] - bias[1]), float(g[2] - bias[2]))
        else:
            self.rate = (float(g[0]), float(g[1]), float(g[2]))
        self.stats.samples += len(batch)
        self._last_rx = now

    def _command(self, now: float, dt: float, post) -> None:
        stale = self._last_rx is None or now - self._last_rx > self.settings.stale_timeout
        if stale:
            if not self.holding:
                self.stats.stale_events += 1
                self.failsafe(now, "imu lost", "hold")
                self._lost_recorded = True
            self.holding = True
            self.stats.stale_cycles += 1
            self.last_output = None
            self._imu_lost(now, post)
            return
        if self.holding:
            self._imu_back(now)
        self.holding = False
        feed = getattr(self.controller, "set_rate", None)
        if feed is not None:  # rate feed-forward / latency compensation (control.compensation)
            feed(self.rate)
        out = self.controller.step(now, dt, self.q)
        if out.ik.clamped:
            self.stats.clamped += 1
        self.last_output = out
        post(out.servo)
        self._last_cmd = out.servo
        if self.recorder is not None:
            f = self.filter
            self.recorder.record_orientation(
                now, self.q, f.covariance if getattr(f, "has_covariance", False) else None
            )
            self.recorder.record_joints(now, self._joint_names, out.servo)

    def _status_line(self, now: float) -> str:
        st = self.stats
        span = now - st.t_start
        rate = st.cycles / span if span > 0 else 0.0
        parts = [f"t={span:6.1f}s", f"rate={rate:6.1f}Hz", f"miss={st.deadline_misses}"]
        f = self.filter
        rest = getattr(f, "at_rest", None)
        bias = getattr(f, "gyro_bias", None)
        if rest is not None:
            parts.append(rest_word(rest))
        if bias is not None:
            parts.append(f"bias={math.degrees(float(np.linalg.norm(bias))):.2f}°/s")
        if getattr(f, "mag_disturbed", False):
            parts.append("mag-disturbed")
        parts += [f"{k}={v}" for k, v in self.status_fields.items()]
        c = self.source.counters
        parts += [f"servo_err={st.servo_errors}", f"imu_drop={c.dropped}", f"crc={c.crc_errors}"]
        if self.holding:
            parts.append("HOLD(stale imu)")
        return " ".join(parts)

    # -- the run ----------------------------------------------------------------------
    def run(self, duration: float | None = None) -> LoopStats:
        """Run until ``duration`` s have passed, the source ends, :meth:`stop`, or Ctrl-C.

        Returns
        -------
        LoopStats
            With ``end_reason`` and ``safe_state_ok`` set. The sink is in its safe state.
        """
        s = self.settings
        st = self.stats
        period = 1.0 / s.rate_hz
        clock = self.clock
        worker = None
        on_read = None
        if self.recorder is not None:
            rec = self.recorder
            names = self._joint_names

            def on_read(t, pos):
                rec.record_joints(t, names, pos, measured=True)

        if s.threaded_sink:
            worker = _SinkWorker(self.sink, st, s.read_every, on_read)
            post = worker.post
            self._call = worker.call
        else:
            self._call = lambda fn: _act(self.sink, fn, st)
            last_read = [-math.inf]

            def post(pos):
                _write(self.sink, pos, st)
                if s.read_every > 0 and clock.now() - last_read[0] >= s.read_every:
                    last_read[0] = clock.now()
                    _read_back(self.sink, st, on_read, clock.now())

        affinity = None
        if s.cpu is not None and hasattr(os, "sched_setaffinity"):
            try:
                affinity = os.sched_getaffinity(0)
                os.sched_setaffinity(0, {int(s.cpu)})
                self.scheduling_cpu = int(s.cpu)
            except OSError:
                affinity = None
        if s.realtime:
            self.scheduling = request_realtime()
        if s.freeze_gc:
            # A full (generation 2) collection walks every live object — tens of ms with
            # numpy, pyserial and the SDK loaded — and would land inside some cycle. Freeze
            # what exists now so the collector only ever scans what the run allocates.
            gc.collect()
            gc.freeze()
        t0 = clock.now()
        st.t_start = t0
        k = 0
        next_status = t0 + s.status_every
        t_prev = t0
        try:
            while True:
                now = clock.now()
                if duration is not None and now - t0 >= duration - 1e-9:
                    st.end_reason = END_DURATION
                    break
                if self._stop.is_set():
                    st.end_reason = END_STOP
                    break
                try:
                    self._ingest(now)
                except EOFError:
                    st.end_reason = END_SOURCE
                    break
                self._command(now, now - t_prev, post)
                t_prev = now
                for fn in self.observers:
                    fn(self, now, self.last_output)
                if self._servo_failsafe(now):
                    st.end_reason = END_SERVO
                    break
                if self._failsafe_end is not None:
                    st.end_reason = f"{END_FAILSAFE}: {self._failsafe_end}"
                    break
                st.cycles += 1
                end = clock.now()
                st.compute.add(end - now)
                if self.status is not None and end >= next_status:
                    next_status = end + s.status_every
                    self.status(self._status_line(end))
                k += 1
                deadline = t0 + k * period
                if end > deadline:
                    st.deadline_misses += 1
                    # Skip the slots already missed; never burst to catch up.
                    k = int(math.floor((end - t0) / period)) + 1
                    deadline = t0 + k * period
                clock.sleep_until(deadline)
        except KeyboardInterrupt:
            st.end_reason = END_INTERRUPT
        finally:
            st.t_end = clock.now()
            if s.freeze_gc:
                gc.unfreeze()
            if self.scheduling.startswith("SCHED_FIFO"):
                release_realtime()
            if affinity is not None:
                os.sched_setaffinity(0, affinity)
            if worker is not None:
                worker.stop()
            self._safe_state_bounded()
        return st

    def _safe_state_bounded(self) -> None:
        """Put the sink in its safe state within ``safety.safe_state_timeout`` s.

        The attempt runs in its own (daemon) thread: a bus that never answers (a stuck
        write, a held lock) cannot keep the run from ending. Past the deadline
        ``safe_state_ok`` is False and a failsafe event says the safe state could not be
        confirmed."""
        st = self.stats
        timeout = self.settings.policy.safe_state_timeout
        outcome: list = []

        def attempt():
            try:
                self.sink.safe_state()
                outcome.append(None)
            except SINK_ERRORS as exc:
                outcome.append(exc)
            except BaseException as exc:  # noqa: BLE001 - reported below, never lost in a thread
                outcome.append(exc)

        if self.settings.threaded_sink:
            t = threading.Thread(target=attempt, name="safe-state", daemon=True)
            t.start()
            t.join(timeout)
        else:
            attempt()
        if not outcome:
            st.safe_state_ok = False
            st.last_servo_error = f"safe state not confirmed: no answer within {timeout:g} s"
            self.failsafe(self.clock.now(), "safe state not confirmed", f"gave up after {timeout:g} s")
        elif outcome[0] is None:
            st.safe_state_ok = True
        else:
            exc = outcome[0]
            st.safe_state_ok = False
            st.last_servo_error = f"safe state failed: {type(exc).__name__}: {exc}"
            self.failsafe(self.clock.now(), "safe state not confirmed", f"{type(exc).__name__}: {exc}")
            if not isinstance(exc, SINK_ERRORS):
                raise exc

    def report(self) -> dict:
        """The run's figures as a JSON-ready dict."""
        st = self.stats
        c = self.source.counters
        out = {
            "cycles": st.cycles,
            "rate_hz": round(st.rate_hz(), 3),
            "loop_rate_setting_hz": self.settings.rate_hz,
            "duration_s": round(st.t_end - st.t_start, 3),
            "deadline_misses": st.deadline_misses,
            "samples": st.samples,
            "servo_commands": st.commands,
            "servo_errors": st.servo_errors,
            "servo_overwritten": st.servo_overwritten,
            "last_servo_error": st.last_servo_error,
            "imu_frames": c.frames,
            "imu_dropped": c.dropped,
            "imu_crc_errors": c.crc_errors,
            "imu_bus_errors": c.bus_errors,
            "imu_reconnects": c.reconnects,
            "source_errors": st.source_errors,
            "last_source_error": st.last_source_error,
            "stale_cycles": st.stale_cycles,
            "stale_events": st.stale_events,
            "servo_read_errors": st.read_errors,
            "servo_hardware_alerts": st.hardware_alerts,
            "failsafes": [e.as_dict() for e in st.failsafes],
            "failsafes_total": st.failsafes_total,
            "ik_clamped_cycles": st.clamped,
            "end_reason": st.end_reason,
            "safe_state_ok": st.safe_state_ok,
            "scheduling": self.scheduling,
            "loop_cpu": self.scheduling_cpu,
        }
        out.update({k: (None if v is None else round(v, 1)) for k, v in st.compute_summary().items()})
        dropped = getattr(self.recorder, "dropped", None)
        if dropped is not None:
            out["recorder_dropped"] = int(dropped)  # messages the recorder could not keep
        return out


__all__ = [
    "release_realtime",
    "request_realtime",
    "ControlLoop",
    "END_DURATION",
    "END_INTERRUPT",
    "END_SERVO",
    "END_SOURCE",
    "END_STOP",
    "END_FAILSAFE",
    "MAX_FAILSAFE_EVENTS",
    "is_hardware_alert",
    "LoopSettings",
    "LoopStats",
    "MonotonicClock",
    "SimulatedClock",
]
