"""A rig from its config: source, filter, servo sink and recorder, opened and closed as one.

>>> from gimbalkit.config import load_config
>>> from gimbalkit.control.rig import Rig
>>> with Rig.from_config(load_config("rig.toml")) as rig:   # doctest: +SKIP
...     report = rig.run(duration=10.0)

:class:`Rig` opens, in order, the IMU source, the filter (at the source's rate), the servo
sink and the recorder, and closes them in reverse order. With ``[source] calibration`` the
source is wrapped in a :class:`~gimbalkit.devices.calibrated.CalibratedSource` (the one
place samples are calibrated) and the log's metadata carries the calibration file.
On every exit (the end of a run, an exception, Ctrl-C) the servos are left in their
configured safe state: closing a sink puts it there before its bus is released, and a sink
that fails to close is recorded in :attr:`Rig.close_errors` and logged rather than
raised, so the source is still released. Closing a device is bounded in time
(``close_timeout``): a device whose bus never answers is reported as "safe state not
confirmed" and left behind, so the process still ends. The loop gets the config's
``[safety]`` policy, its park angles mapped to servo angles.

:func:`build_sink` builds the config's servo sink with servo-side limits derived from the
rig's joint limits (the rig model applies directions and zero offsets, so the drivers get
identity mappings).
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from typing import TYPE_CHECKING

from gimbalkit.config import RigConfig
from gimbalkit.control.loop import ControlLoop, LoopSettings, MonotonicClock
from gimbalkit.control.modes import PointingController
from gimbalkit.devices import JointLimits, build
from gimbalkit.errors import ConfigError, GimbalkitError

if TYPE_CHECKING:
    from gimbalkit.devices import JointSink, Source
    from gimbalkit.filters import OrientationFilter
    from gimbalkit.logs.mcap_log import McapRecorder

log = logging.getLogger(__name__)

#: What a device raises when it fails to open or close: the library's own errors, and the
#: OSError of a transport (pyserial's SerialException is one).
DEVICE_FAILURES = (GimbalkitError, OSError)


def servo_limits(rig) -> tuple[tuple[float, float], tuple[float, float]]:
    """Servo-side (lower, upper) limits, rad, of the rig's pan and tilt joint ranges."""
    return (rig.pan_servo.servo_range(rig.pan_range), rig.tilt_servo.servo_range(rig.tilt_range))


def build_sink(cfg: RigConfig, source=None, bus=None):
    """The (unopened) servo sink the config names, limited to the rig's joint ranges.

    Parameters
    ----------
    cfg : RigConfig
    source : Source, optional
        The opened IMU source; the ``bridge:`` sink sends its pulse commands over the same
        serial link.
    bus : SMBus-like, optional
        The I2C bus for a ``pca9685:`` sink (default: ``/dev/i2c-BUS`` opened by the driver);
        tests inject a fake one.

    Raises
    ------
    ConfigError
        The driver rejects the values (its message is kept, after ``servos.uri``).
    """
    limits = tuple(JointLimits(lo, hi) for lo, hi in servo_limits(cfg.rig_model()))
    try:
        return build(
            cfg.sink,
            "sink",
            source=source,
            bus=bus,
            limits=limits,
            names=cfg.joint_names,
            safe=cfg.safe_state,
        )
    except ConfigError as exc:
        raise ConfigError(f"servos.uri: {exc}") from None


class Rig:
    """A rig's devices as one context manager: source, filter, sink, recorder.

    Parameters
    ----------
    cfg : RigConfig
    bus : SMBus-like, optional
        An I2C bus for ``i2c:`` sources and ``pca9685:`` sinks (tests inject a fake one).
    log_path : str, optional
        Record the run to this MCAP file (default ``cfg.log_path``).
    metadata : dict, optional
        Extra recorder metadata (over the source, filter and rate the rig fills in).
    sink_open_attempts : int
        Attempts to open the servo sink (a bus can miss its first ping after power-up),
        50, 100, 200 ms ... apart.
    close_timeout : float or None
        s each device's close may take (default: the safety policy's safe-state timeout
        plus 3 s); past it the device is reported in :attr:`close_errors` and abandoned.
    sleep : callable
        ``sleep(seconds)`` between those attempts (default :func:`time.sleep`).

    Attributes
    ----------
    source, filter, sink, recorder
        The opened devices (None until :meth:`open`, and a recorder only with a log).
    close_errors : list of str
        Devices that failed to close, with why (the servos' safe state not confirmed).
    """

    def __init__(
        self,
        cfg: RigConfig,
        *,
        bus=None,
        log_path: str | None = None,
        metadata: dict | None = None,
        sink_open_attempts: int = 1,
        close_timeout: float | None = None,
        sleep=time.sleep,
    ) -> None:
        self.cfg = cfg
        self._sleep = sleep
        self.close_timeout = (
            float(close_timeout) if close_timeout is not None else cfg.safety.safe_state_timeout + 3.0
        )
        self.bus = bus
        self.log_path = log_path if log_path is not None else cfg.log_path
        self.metadata = dict(metadata or {})
        self.sink_open_attempts = max(1, int(sink_open_attempts))
        self.source: Source | None = None
        self.filter: OrientationFilter | None = None
        self.sink: JointSink | None = None
        self.recorder: McapRecorder | None = None
        self.close_errors: list[str] = []

    @classmethod
    def from_config(cls, cfg: RigConfig, **kwargs) -> Rig:
        """A rig for ``cfg``; keywords as for :class:`Rig` (e.g. ``bus=`` a fake SMBus)."""
        return cls(cfg, **kwargs)

    # ------------------------------------------------------------------ lifecycle

    def open(self) -> Rig:
        """Open source, filter, sink and recorder in that order; returns ``self``.

        On a failure what was opened is closed again (the servos left safe) before the
        error propagates.
        """
        try:
            source = build(self.cfg.source, "source", bus=self.bus)
            calibration_meta: dict = {}
            if self.cfg.calibration:  # [source] calibration: samples calibrated before the filter
                from gimbalkit.devices.calibrated import CalibratedSource

                source = CalibratedSource(source, self.cfg.calibration)
                calibration_meta = source.metadata()
            self.source = source
            source.open()
            rate_hz = source.info.rate_hz
            self.filter = self._make_filter()
            self.sink = self._open_sink(build_sink(self.cfg, self.source, self.bus))
            if self.log_path:
                from gimbalkit.logs.mcap_log import McapRecorder

                self.recorder = McapRecorder(
                    self.log_path,
                    metadata={
                        "source": self.cfg.source_uri,
                        "filter": self.cfg.filter_name,
                        "rate_hz": rate_hz,
                        **calibration_meta,
                        **self.metadata,
                    },
                )
        except BaseException:
            self.close()
            raise
        return self

    def _make_filter(self):
        from gimbalkit import filters

        rate = self.source.info.rate_hz or self.cfg.rate_hz
        try:
            return filters.create(self.cfg.filter_name, rate, **self.cfg.filter_params)
        except TypeError as exc:
            raise ConfigError(f"filter.params: {exc}") from None

    def _open_sink(self, sink):
        for attempt in range(self.sink_open_attempts):
            try:
                return sink.open()
            except DEVICE_FAILURES as exc:
                if attempt == self.sink_open_attempts - 1:
                    raise
                # Back off 50, 100, 200, 400 ms: back-to-back pings (~34 ms each) spanned
                # only 0.15 s, less than a busy host can keep a bus twin's process off the
                # CPU, and less than a servo takes to boot after power-up.
                pause = 0.05 * 2**attempt
                log.warning("opening the servo sink failed (%s); retrying in %.2f s", exc, pause)
                self._sleep(pause)
        return sink

    def close(self) -> None:
        """Close recorder, sink (safe state first) and source, in that order.

        Safe to call twice. A sink or source that fails to close is logged and listed in
        :attr:`close_errors`; the rest is still closed.
        """
        recorder, sink, source = self.recorder, self.sink, self.source
        self.recorder = self.sink = self.source = None
        try:
            if recorder is not None:
                recorder.close()
        finally:
            try:
                if sink is not None:
                    self._close_quietly(sink, "servo sink")
            finally:
                if source is not None:
                    self._close_quietly(source, "source")

    def _close_quietly(self, device, what: str) -> None:
        outcome: list = []

        def attempt():
            try:
                device.close()
                outcome.append(None)
            except BaseException as exc:  # noqa: BLE001 - handed to the caller's thread below
                outcome.append(exc)

        worker = threading.Thread(target=attempt, name=f"close {what}", daemon=True)
        worker.start()
        worker.join(self.close_timeout)
        if not outcome:
            problem = f"no answer within {self.close_timeout:g} s; safe state not confirmed"
            self.close_errors.append(f"{what}: {problem}")
            log.error("closing the %s: %s", what, problem)
            return
        exc = outcome[0]
        if exc is None:
            return
        if not isinstance(exc, DEVICE_FAILURES):
            raise exc
        self.close_errors.append(f"{what}: {exc}")
        log.error("closing the %s failed: %s", what, exc)

    def __enter__(self) -> Rig:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ running

    def loop(
        self,
        *,
        controller=None,
        clock=None,
        status=None,
        observers=None,
        settings: LoopSettings | None = None,
    ) -> ControlLoop:
        """A :class:`ControlLoop` over the opened devices.

        Parameters
        ----------
        controller : optional
            Default a :class:`PointingController` from the config.
        clock : optional
            Default :class:`MonotonicClock`.
        status : callable, optional
            Receives the status lines.
        observers : list of callable, optional
            Called every cycle (see :class:`ControlLoop`).
        settings : LoopSettings, optional
            Default from the config's rate, stale timeout and status interval; without
            a ``safety`` policy of their own they get the config's ``[safety]``.
        """
        if self.source is None:
            raise RuntimeError("Rig.loop() before open()")
        cfg = self.cfg
        if controller is None:
            controller = PointingController(cfg.rig_model(), cfg.build_mode(), cfg.build_trajectory())
        settings = settings or LoopSettings(
            rate_hz=cfg.rate_hz, stale_timeout=cfg.stale_timeout, status_every=cfg.status_every
        )
        if settings.safety is None:  # the config's [safety], unless the caller chose one
            settings = dataclasses.replace(settings, safety=self.safety_policy())
        return ControlLoop(
            self.source,
            self.filter,
            controller,
            self.sink,
            clock or MonotonicClock(),
            settings,
            recorder=self.recorder,
            status=status,
            observers=observers,
        )

    def safety_policy(self):
        """The config's :class:`~gimbalkit.control.safety.SafetyPolicy`, park angles in
        servo radians (the sink's)."""
        model = self.cfg.rig_model()
        park = (model.pan_servo.to_servo(self.cfg.park[0]), model.tilt_servo.to_servo(self.cfg.park[1]))
        return dataclasses.replace(self.cfg.safety, park=park)

    def run(self, duration: float | None = None, **loop_kwargs) -> dict:
        """Run the control loop (until ``duration`` s, the source's end or Ctrl-C).

        Keywords are those of :meth:`loop`. Returns the loop's report.
        """
        loop = self.loop(**loop_kwargs)
        loop.run(duration=duration)
        return loop.report()


__all__ = ["DEVICE_FAILURES", "Rig", "build_sink", "servo_limits"]
