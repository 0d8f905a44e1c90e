"""Dynamixel joints: a :class:`~gimbalkit.devices.sink.JointSink` over a DynamixelBus.

:class:`DynamixelJoints` has joint names, one servo ID per joint, zero offset, direction,
limits enforced before anything is sent, rad <-> ticks, a configurable safe state, and
tolerance of single bus errors (counted, the last good reading reused) so the control loop
keeps running.

>>> from gimbalkit.devices.dynamixel import from_uri
>>> with from_uri("dynamixel:/dev/ttyUSB0?ids=1,2&baud=1000000") as joints:  # doctest: +SKIP
...     joints.write([0.1, -0.2])          # pan, tilt in rad
...     print(joints.read(), joints.errors)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence
from urllib.parse import parse_qsl

import numpy as np

from gimbalkit.devices.dynamixel.bus import DynamixelBus, ServoErrors
from gimbalkit.devices.dynamixel.control_table import MODELS, ServoModel, profile_units
from gimbalkit.devices.dynamixel.errors import DynamixelError, DynamixelHardwareError
from gimbalkit.devices.sink import JointLimits, JointSink


@dataclass(frozen=True)
class JointSpec:
    """One joint on one servo.

    Attributes
    ----------
    name : str
        Joint name, e.g. ``"pan"``.
    servo_id : int
    direction : int
        +1 when the joint angle grows with the raw position, -1 when it shrinks.
    zero_offset_ticks : float
        Raw units from the model's centre (2048 / 512) to the joint's zero.
    limits : JointLimits or None
        Joint limits, rad; None: the servo's whole position range.
    """

    name: str
    servo_id: int
    direction: int = 1
    zero_offset_ticks: float = 0.0
    limits: JointLimits | None = None

    def __post_init__(self):
        if self.direction not in (1, -1):
            raise ValueError(f"joint {self.name!r}: direction must be +1 or -1, got {self.direction}")
        if not 0 <= self.servo_id <= 252:
            raise ValueError(f"joint {self.name!r}: servo id {self.servo_id} is outside 0..252")
        if not math.isfinite(self.zero_offset_ticks):
            raise ValueError(f"joint {self.name!r}: zero offset must be finite")

    @classmethod
    def with_offset_rad(cls, name: str, servo_id: int, model: ServoModel, *, direction: int = 1,
                        zero_offset_rad: float = 0.0, limits: JointLimits | None = None):
        """A spec whose zero offset is given in rad of horn rotation from the centre."""
        return cls(name, servo_id, direction, zero_offset_rad / model.rad_per_tick, limits)

    def ticks_exact(self, rad: float, model: ServoModel) -> float:
        """Raw position (unrounded) of joint angle ``rad``."""
        return model.centre + self.zero_offset_ticks + self.direction * rad / model.rad_per_tick

    def to_rad(self, ticks: float, model: ServoModel) -> float:
        """Joint angle, rad, of raw position ``ticks``."""
        return self.direction * (ticks - model.centre - self.zero_offset_ticks) * model.rad_per_tick

    def tick_window(self, model: ServoModel) -> tuple[int, int]:
        """Integer raw positions whose joint angles lie inside the limits (and the
        servo's range): every command is clamped into this window after rounding, so
        quantisation can never carry a joint past its limit."""
        lo_t, hi_t = model.position_range
        if self.limits is None:
            return lo_t, hi_t
        a = self.ticks_exact(self.limits.lower, model)
        b = self.ticks_exact(self.limits.upper, model)
        lo, hi = min(a, b), max(a, b)
        eps = 1e-9
        win = (math.ceil(lo - eps), math.floor(hi + eps))
        if win[0] < lo_t or win[1] > hi_t:
            raise ValueError(
                f"joint {self.name!r}: limits [{self.limits.lower:.4f}, {self.limits.upper:.4f}] "
                f"rad map to raw {lo:.1f}..{hi:.1f}, outside {model.name}'s position range "
                f"{lo_t}..{hi_t}")
        if win[0] > win[1]:
            raise ValueError(f"joint {self.name!r}: limits are narrower than one position unit")
        return win

    def to_ticks(self, rad: float, model: ServoModel) -> int:
        """Raw goal position for joint angle ``rad``: rounded, then clamped to
        :meth:`tick_window`."""
        lo, hi = self.tick_window(model)
        return max(lo, min(hi, round(self.ticks_exact(rad, model))))

    def default_limits(self, model: ServoModel) -> JointLimits:
        """The joint limits that span the servo's whole position range."""
        a = self.to_rad(model.position_range[0], model)
        b = self.to_rad(model.position_range[1], model)
        return JointLimits(min(a, b), max(a, b))


class DynamixelJoints(JointSink):
    """Joints on Dynamixel servos: a :class:`JointSink` over a :class:`DynamixelBus`.

    Parameters
    ----------
    bus : DynamixelBus
        Unopened or open; :meth:`open` opens it if needed.
    joints : sequence of JointSpec
        In command order.
    model : str or None
        Expected model key for every servo (checked at open); None accepts any
        supported model of the bus's protocol (the X models share 4096 ticks/rev).
    safe : {"torque_off", "hold"}
        Safe state: release the horns, or keep torque on and hold the present position.
    profile_velocity : float or None
        Joint speed limit set in the servos, rad/s (None leaves the servo's setting).
    profile_acceleration : float or None
        Joint acceleration limit, rad/s^2 (X series only).
    write_servo_limits : bool
        Also store the joint limits in the servos' own position limits (X: Min/Max
        Position Limit; AX: CW/CCW Angle Limit), so the servo refuses a bad goal even
        if some other program sends it.
    max_consecutive_errors : int
        Failed reads of one servo in a row that :meth:`read` absorbs (reusing the last
        good position) before it raises.
    own_bus : bool
        Close the bus in :meth:`close`.

    Attributes
    ----------
    errors : dict
        ``{joint name: ServoErrors}``, live counters of each joint's servo.
    """

    def __init__(self, bus: DynamixelBus, joints: Sequence[JointSpec], *, model: str | None = None,
                 safe: str = "torque_off", profile_velocity: float | None = None,
                 profile_acceleration: float | None = None, write_servo_limits: bool = True,
                 max_consecutive_errors: int = 5, own_bus: bool = True) -> None:
        joints = list(joints)
        if not joints:
            raise ValueError("DynamixelJoints needs at least one joint")
        names = [j.name for j in joints]
        ids = [j.servo_id for j in joints]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate joint names in {names}")
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate servo ids in {ids}")
        if safe not in ("torque_off", "hold"):
            raise ValueError(f"safe state must be 'torque_off' or 'hold', got {safe!r}")
        if model is not None:
            if model not in MODELS:
                raise ValueError(f"unknown Dynamixel model {model!r}; known: {sorted(MODELS)}")
            if MODELS[model].protocol != bus.protocol:
                raise ValueError(f"model {model} speaks Protocol {MODELS[model].protocol}, "
                                 f"the bus Protocol {bus.protocol}")
        self.bus = bus
        self.joints = tuple(joints)
        self.expected_model = model
        # Conversions need the model before open(); X models share them.
        self.model = MODELS[model] if model else next(
            m for m in MODELS.values() if m.protocol == bus.protocol)
        self.names = tuple(names)
        self.limits = tuple(j.limits or j.default_limits(self.model) for j in joints)
        self.joints = tuple(JointSpec(j.name, j.servo_id, j.direction, j.zero_offset_ticks, lim)
                            for j, lim in zip(joints, self.limits))
        self._windows = tuple(j.tick_window(self.model) for j in self.joints)  # validates
        self.safe = safe
        self.profile_velocity = profile_velocity
        self.profile_acceleration = profile_acceleration
        self.write_servo_limits = write_servo_limits
        self.max_consecutive_errors = int(max_consecutive_errors)
        self.own_bus = own_bus
        self._last = np.full(len(joints), np.nan)
        self._opened = False

    @property
    def ids(self) -> tuple[int, ...]:
        """Servo IDs in joint order."""
        return tuple(j.servo_id for j in self.joints)

    @property
    def errors(self) -> dict[str, ServoErrors]:
        """``{joint name: ServoErrors}`` (live objects from the bus)."""
        return {j.name: self.bus._counts(j.servo_id) for j in self.joints}

    # -- JointSink --------------------------------------------------------------------

    def open(self) -> "DynamixelJoints":
        """Open the bus, check every servo's model, configure and enable torque.

        Order matters: torque off first (Operating Mode and the position limits are
        EEPROM, writable only with torque off, hardware.md), then mode, limits and
        profile, then the first read, then torque on (the servo holds where it is).
        On any failure the bus is closed again (when owned) and the error raised.
        """
        self.bus.open()
        try:
            self._configure()
        except BaseException:
            if self.own_bus:
                self.bus.close()
            raise
        self._opened = True
        return self

    def _configure(self) -> None:
        for j in self.joints:
            self.bus.check_model(j.servo_id, self.expected_model)
        self.bus.set_torque(self.ids, False)
        for j, (lo, hi) in zip(self.joints, self._windows):
            if self.bus.protocol == 2.0:
                self.bus.set_operating_mode(j.servo_id, "position")
                if self.write_servo_limits:
                    self.bus.write(j.servo_id, "max_position_limit", hi)
                    self.bus.write(j.servo_id, "min_position_limit", lo)
            elif self.write_servo_limits:
                self.bus.write(j.servo_id, "cw_angle_limit", lo)
                self.bus.write(j.servo_id, "ccw_angle_limit", hi)
            vel, acc = profile_units(self.model, self.profile_velocity, self.profile_acceleration)
            if vel is not None or acc is not None:
                self.bus.set_profile(j.servo_id, vel, acc)
        positions, failures = self.bus.read_positions(self.ids)
        if failures:
            raise next(iter(failures.values()))
        self._last = np.array([j.to_rad(positions[j.servo_id], self.model) for j in self.joints])
        self.bus.set_torque(self.ids, True)

    def write(self, positions_rad) -> None:
        """Command every joint, rad: limits checked first (JointLimitError, nothing sent),
        then one sync write of goal positions."""
        pos = self.check_limits(positions_rad)
        goals = {}
        for j, (lo, hi), p in zip(self.joints, self._windows, pos):
            # Round, then clamp into the window: quantisation never passes a limit.
            goals[j.servo_id] = max(lo, min(hi, round(j.ticks_exact(float(p), self.model))))
        self.bus.write_positions(goals)

    def read(self) -> np.ndarray:
        """Present joint positions, rad, shape (n_joints,).

        A servo that fails to answer is counted in :attr:`errors` and its last good
        position is returned, up to ``max_consecutive_errors`` in a row; then the
        error is raised. A hardware alert raises :class:`DynamixelHardwareError` at once
        (the servo has shut its torque off: the loop must stop and report).
        """
        positions, failures = self.bus.read_positions(self.ids)
        out = self._last.copy()
        for k, j in enumerate(self.joints):
            if j.servo_id in positions:
                out[k] = j.to_rad(positions[j.servo_id], self.model)
        self._last = out
        for sid, exc in failures.items():
            if isinstance(exc, DynamixelHardwareError):
                raise exc
            if self.bus._counts(sid).consecutive > self.max_consecutive_errors:
                raise exc
            if not np.all(np.isfinite(out)):
                raise exc  # no good reading yet to fall back on
        return out.copy()

    def safe_state(self) -> None:
        """Torque off every servo, or hold the present positions (``safe="hold"``).

        Every servo is tried even if one fails; the first failure is raised afterwards.
        """
        first: Exception | None = None
        if self.safe == "hold":
            try:
                positions, failures = self.bus.read_positions(self.ids)
                if positions:
                    self.bus.write_positions(positions)
                if failures:
                    first = next(iter(failures.values()))
            except DynamixelError as exc:
                first = exc
        else:
            for sid in self.ids:
                try:
                    self.bus.write(sid, "torque_enable", 0)
                except DynamixelHardwareError:
                    pass  # the write took effect; the alert is counted in errors already
                except DynamixelError as exc:
                    first = first or exc
        if first is not None:
            raise first

    def close(self) -> None:
        """Safe state, then release the bus (when owned). Safe to call twice."""
        if not self._opened:
            if self.own_bus:
                self.bus.close()
            return
        self._opened = False
        try:
            self.safe_state()
        finally:
            if self.own_bus:
                self.bus.close()


# ------------------------------------------------------------------------- URI ---

_URI_KEYS = ("ids", "baud", "protocol", "model", "names", "directions", "offsets",
             "offsets_deg", "limits_deg", "safe", "profile_velocity_dps",
             "profile_acceleration_dps2", "read", "max_errors", "latency_ms")


def _split(params: dict, key: str, n: int, conv, uri: str) -> list | None:
    if key not in params:
        return None
    parts = [p.strip() for p in params[key].split(",")]
    if len(parts) != n:
        raise ValueError(f"{uri!r}: key {key!r} needs {n} comma-separated values (one per id), "
                         f"got {len(parts)}")
    try:
        return [conv(p) for p in parts]
    except ValueError as exc:
        raise ValueError(f"{uri!r}: key {key!r}: {exc}") from None


def _limits_deg(text: str) -> JointLimits:
    lo, sep, hi = text.partition(":")
    if not sep:
        raise ValueError(f"limits look like LOW:HIGH in degrees, got {text!r}")
    return JointLimits(math.radians(float(lo)), math.radians(float(hi)))


def from_uri(uri: str) -> DynamixelJoints:
    """Build (unopened) :class:`DynamixelJoints` from a rig-config URI.

    ``dynamixel:PORT?ids=1,2&baud=1000000&protocol=2.0`` plus optional keys, one value
    per id where a list is given:

    ========================== ==========================================================
    ``ids``                    servo IDs, in joint order (required)
    ``baud``                   bps, default 1000000
    ``protocol``               ``2.0`` (default) or ``1.0``
    ``model``                  expected model: ``xl430``, ``xm430``, ``ax12``
    ``names``                  joint names; default ``pan,tilt`` for two ids, else
                               ``servo<ID>``
    ``directions``             ``1`` / ``-1`` per joint
    ``offsets``                zero offsets in raw units from the centre
    ``offsets_deg``            zero offsets in degrees of horn rotation
    ``limits_deg``             ``LOW:HIGH`` per joint, degrees
    ``safe``                   ``torque_off`` (default) or ``hold``
    ``profile_velocity_dps``   joint speed limit, deg/s
    ``profile_acceleration_dps2`` joint acceleration limit, deg/s^2
    ``read``                   ``sync``, ``bulk`` or ``each``
    ``max_errors``             consecutive read failures absorbed per servo (default 5)
    ``latency_ms``             USB adapter latency for the status timeout (SDK: 16)
    ========================== ==========================================================

    Degrees appear only here, at the config edge; everything inside is rad.
    Raises ValueError naming the URI and the offending key.
    """
    scheme, sep, rest = uri.partition(":")
    if not sep or scheme.lower() != "dynamixel":
        raise ValueError(f"{uri!r}: expected dynamixel:PORT?ids=1,2[&baud=...&protocol=...]")
    port, _, query = rest.partition("?")
    if not port:
        raise ValueError(f"{uri!r}: no serial port before '?'")
    params = dict(parse_qsl(query, keep_blank_values=True))
    unknown = sorted(set(params) - set(_URI_KEYS))
    if unknown:
        raise ValueError(f"{uri!r}: unknown key(s) {', '.join(unknown)}; known: {', '.join(_URI_KEYS)}")
    if not params.get("ids"):
        raise ValueError(f"{uri!r}: key 'ids' is required, e.g. ids=1,2")
    try:
        ids = [int(x, 0) for x in params["ids"].split(",")]
    except ValueError:
        raise ValueError(f"{uri!r}: key 'ids' must be comma-separated integers") from None
    n = len(ids)

    def scalar(key, conv, default):
        if key not in params:
            return default
        try:
            return conv(params[key])
        except ValueError:
            raise ValueError(f"{uri!r}: key {key!r}: bad value {params[key]!r}") from None

    protocol = scalar("protocol", float, 2.0)
    baud = scalar("baud", int, 1_000_000)
    model = params.get("model") or None
    if model is not None and model not in MODELS:
        raise ValueError(f"{uri!r}: key 'model': unknown {model!r}; known: {sorted(MODELS)}")
    if model is not None and "protocol" not in params:
        protocol = MODELS[model].protocol
    names = _split(params, "names", n, str, uri) or (
        ["pan", "tilt"] if n == 2 else [f"servo{i}" for i in ids])
    directions = _split(params, "directions", n, int, uri) or [1] * n
    offsets = _split(params, "offsets", n, float, uri)
    offsets_deg = _split(params, "offsets_deg", n, float, uri)
    if offsets is not None and offsets_deg is not None:
        raise ValueError(f"{uri!r}: give 'offsets' (raw) or 'offsets_deg', not both")
    limits = _split(params, "limits_deg", n, _limits_deg, uri) or [None] * n
    try:
        bus = DynamixelBus(port, baud=baud, protocol=protocol, read_method=params.get("read"),
                           latency_ms=scalar("latency_ms", float, None))
    except ValueError as exc:
        raise ValueError(f"{uri!r}: {exc}") from None
    conv_model = MODELS[model] if model else next(
        m for m in MODELS.values() if m.protocol == bus.protocol)
    if offsets_deg is not None:
        offsets = [math.radians(d) / conv_model.rad_per_tick for d in offsets_deg]
    offsets = offsets or [0.0] * n
    try:
        specs = [JointSpec(nm, i, d, o, lim)
                 for nm, i, d, o, lim in zip(names, ids, directions, offsets, limits)]
        vel = scalar("profile_velocity_dps", float, None)
        acc = scalar("profile_acceleration_dps2", float, None)
        return DynamixelJoints(
            bus, specs, model=model, safe=params.get("safe", "torque_off"),
            profile_velocity=math.radians(vel) if vel is not None else None,
            profile_acceleration=math.radians(acc) if acc is not None else None,
            max_consecutive_errors=scalar("max_errors", int, 5))
    except ValueError as exc:
        raise ValueError(f"{uri!r}: {exc}") from None


#: Alias: the rig config calls openers ``open_uri``.
open_uri = from_uri
