"""Assemble a rig from its config and run it: what ``gimbalkit run`` and ``demo`` share.

:func:`build_sink` opens nothing; it turns the config's servo URI into the right
:class:`~gimbalkit.devices.sink.JointSink` with servo-side limits derived from the rig's joint
limits (the rig model applies directions and zero offsets, so the drivers get identity
mappings). :func:`run_rig` wires source, filter, controller, sink, recorder and status line
into a :class:`~gimbalkit.control.loop.ControlLoop` and returns its report.
"""

from __future__ import annotations

import math
import sys

from gimbalkit.config import ConfigError, RigConfig
from gimbalkit.control.loop import ControlLoop, LoopSettings, MonotonicClock
from gimbalkit.control.modes import PointingController

#: Servo URI keys that would map joints a second time (the rig config does it).
_MAPPING_KEYS = ("directions", "offsets", "offsets_deg", "limits_deg")


def servo_limits(rig) -> tuple[tuple[float, float], tuple[float, float]]:
    """Servo-side (lower, upper) limits, rad, of the rig's pan and tilt joint ranges."""
    return (rig.pan_servo.servo_range(rig.pan_range), rig.tilt_servo.servo_range(rig.tilt_range))


def build_sink(cfg: RigConfig, source=None, bus=None):
    """The (unopened) servo sink the config names.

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
        The URI carries joint mappings that belong in ``[kinematics]``, or the driver
        rejects it (its message is kept).
    """
    from gimbalkit.devices.sink import JointLimits

    uri = cfg.sink
    rig = cfg.rig_model()
    (plo, phi), (tlo, thi) = servo_limits(rig)
    limits = (JointLimits(plo, phi), JointLimits(tlo, thi))
    clash = [k for k in _MAPPING_KEYS if k in uri.params]
    if clash:
        raise ConfigError(f"servos.uri: {', '.join(clash)} must not be set in the URI; give "
                          "directions, zero offsets and limits in [kinematics.pan] and "
                          "[kinematics.tilt] (the rig model applies them)")
    query = "&".join(f"{k}={v}" for k, v in uri.params.items())
    if uri.scheme == "dynamixel":
        from gimbalkit.devices.dynamixel import from_uri

        extra = (f"limits_deg={math.degrees(plo)}:{math.degrees(phi)},"
                 f"{math.degrees(tlo)}:{math.degrees(thi)}")
        names = "" if "names" in uri.params else f"&names={','.join(cfg.joint_names)}"
        safe = "" if "safe" in uri.params else (
            f"&safe={'hold' if cfg.safe_state == 'hold' else 'torque_off'}")
        full = f"dynamixel:{uri.target}?{query + '&' if query else ''}{extra}{names}{safe}"
        try:
            return from_uri(full)
        except ValueError as exc:
            raise ConfigError(f"servos.uri: {exc}") from None
    if uri.scheme == "pca9685":
        from gimbalkit.devices.i2c.pca9685 import open_uri

        names = "" if "names" in uri.params else f"&names={','.join(cfg.joint_names)}"
        try:
            sink = open_uri(f"pca9685:{uri.target}?{query}{names}", bus=bus)
        except ValueError as exc:
            raise ConfigError(f"servos.uri: {exc}") from None
        for name, (lo, hi), s in zip(cfg.joint_names, ((plo, phi), (tlo, thi)), sink.servos):
            alo, ahi = s.angle_range
            if lo < alo - 1e-9 or hi > ahi + 1e-9:
                raise ConfigError(
                    f"kinematics: joint {name!r} needs servo travel {math.degrees(lo):.1f}.."
                    f"{math.degrees(hi):.1f}°, but its PCA9685 servo spans only "
                    f"{math.degrees(alo):.1f}..{math.degrees(ahi):.1f}° (range_deg)")
        sink.limits = limits
        return sink
    # bridge: the firmware's PWM outputs, over the IMU's serial link.
    try:
        from gimbalkit.devices.bridge import servos as bridge_servos
    except ImportError:
        raise ConfigError("servos.uri = 'bridge:': this installation has no bridge servo "
                          "sink (gimbalkit.devices.bridge.servos)") from None
    if not uri.target and (source is None or not hasattr(source, "set_servos")):
        raise ConfigError("servos.uri = 'bridge:' needs source.uri to be the bridge board "
                          "(serial:PORT), whose link carries the servo commands; or name the "
                          "board's port, bridge:PORT")
    try:
        return bridge_servos.from_uri(f"bridge:{uri.target}?{query}",
                                      source=None if uri.target else source, limits=limits,
                                      names=cfg.joint_names)
    except ValueError as exc:
        raise ConfigError(f"servos.uri: {exc}") from None


class StatusPrinter:
    """Prints the loop's status line: in place on a terminal (``live``), else every line."""

    def __init__(self, stream=None, live: bool = True):
        self.stream = stream or sys.stderr
        self.live = live and getattr(self.stream, "isatty", lambda: False)()
        self.lines = 0

    def __call__(self, line: str) -> None:
        self.lines += 1
        if self.live:
            self.stream.write("\r\x1b[2K" + line)
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def finish(self) -> None:
        """End the in-place line."""
        if self.live and self.lines:
            self.stream.write("\n")
            self.stream.flush()


def make_loop(cfg: RigConfig, source, sink, filt=None, clock=None, recorder=None, status=None,
              observers=None, controller=None, settings: LoopSettings | None = None) -> ControlLoop:
    """Wire a :class:`ControlLoop` from a config and opened devices.

    Parameters
    ----------
    cfg : RigConfig
    source, sink : opened Source and JointSink
    filt : OrientationFilter, optional
        Default: ``cfg.filter_name`` with ``cfg.filter_params`` at the source's rate
        (the loop rate when the source does not say).
    clock : optional, default :class:`MonotonicClock`
    controller : optional, default a :class:`PointingController` from the config
    """
    from gimbalkit import filters

    if filt is None:
        rate = source.info.rate_hz or cfg.rate_hz
        try:
            filt = filters.create(cfg.filter_name, rate, **cfg.filter_params)
        except TypeError as exc:
            raise ConfigError(f"filter.params: {exc}") from None
    if controller is None:
        controller = PointingController(cfg.rig_model(), cfg.build_mode(), cfg.build_trajectory())
    settings = settings or LoopSettings(rate_hz=cfg.rate_hz, stale_timeout=cfg.stale_timeout,
                                        status_every=cfg.status_every)
    return ControlLoop(source, filt, controller, sink, clock or MonotonicClock(), settings,
                       recorder=recorder, status=status, observers=observers)


__all__ = ["StatusPrinter", "build_sink", "make_loop", "servo_limits"]
