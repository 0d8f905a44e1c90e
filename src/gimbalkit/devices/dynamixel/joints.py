"""Dynamixel joints: a :class:`~gimbalkit.devices.sink.JointSink` over a DynamixelBus.

:class:`DynamixelJoints` has joint names, one servo ID per joint, zero offset, direction,
limits enforced before anything is sent, rad <-> ticks, a configurable safe state, and
tolerance of single bus errors (counted, the last good reading reused) so the control loop
keeps running.

>>> from gimbalkit.devices import open_sink
>>> with open_sink("dynamixel:/dev/ttyUSB0?ids=1,2&baud=1000000") as joints:  # doctest: +SKIP
...     joints.write([0.1, -0.2])          # pan, tilt in rad
...     print(joints.read(), joints.errors)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from gimbalkit.devices.dynamixel.bus import DynamixelBus, ServoErrors
from gimbalkit.devices.dynamixel.control_table import MODELS, ServoModel, profile_units
from gimbalkit.devices.dynamixel.errors import (
    COMM_RX_CORRUPT,
    COMM_RX_TIMEOUT,
    DynamixelCommError,
    DynamixelError,
    DynamixelHardwareError,
)
from gimbalkit.devices.registry import Scheme, register_scheme
from gimbalkit.devices.sink import JointLimits, JointSink, SafeState
from gimbalkit.devices.uri import Param, degree_range, degrees, integer, listed, number, word
from gimbalkit.errors import ConfigError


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
    def with_offset_rad(
        cls,
        name: str,
        servo_id: int,
        model: ServoModel,
        *,
        direction: int = 1,
        zero_offset_rad: float = 0.0,
        limits: JointLimits | None = None,
    ):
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
                f"{lo_t}..{hi_t}"
            )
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


_T = TypeVar("_T")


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
    gains : sequence of dict, optional
        Per joint, control-table gains to write at open (X series: ``position_p_gain``,
        ``position_i_gain``, ``position_d_gain``, ``feedforward_1st_gain``,
        ``feedforward_2nd_gain``; raw units, 0-16383); None leaves the servos' own.
    watchdog : float
        Bus Watchdog of every servo, s (X series only; 0 off): a servo stops by itself
        when no instruction reaches it for this long, e.g. the host hung or the cable
        came off. A write after a silence of half this time or more checks each servo,
        counts a trip in :attr:`watchdog_trips`, and re-arms it (a tripped servo refuses
        goals until then); so does every :meth:`read`, for a trip the host did not cause
        (see there).

    Attributes
    ----------
    errors : dict
        ``{joint name: ServoErrors}``, live counters of each joint's servo.
    watchdog_trips : int
        Bus Watchdog trips found (servos that stopped because the host fell silent).
    """

    def __init__(
        self,
        bus: DynamixelBus,
        joints: Sequence[JointSpec],
        *,
        model: str | None = None,
        safe: str = "torque_off",
        profile_velocity: float | None = None,
        profile_acceleration: float | None = None,
        write_servo_limits: bool = True,
        max_consecutive_errors: int = 5,
        own_bus: bool = True,
        watchdog: float = 0.0,
        gains: Sequence[dict] | None = None,
    ) -> None:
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
                raise ValueError(
                    f"model {model} speaks Protocol {MODELS[model].protocol}, the bus Protocol {bus.protocol}"
                )
        self.bus = bus
        self.joints = tuple(joints)
        self.expected_model = model
        # Conversions need the model before open(); X models share them.
        self.model = (
            MODELS[model] if model else next(m for m in MODELS.values() if m.protocol == bus.protocol)
        )
        self.names = tuple(names)
        self.limits = tuple(j.limits or j.default_limits(self.model) for j in joints)
        self.joints = tuple(
            JointSpec(j.name, j.servo_id, j.direction, j.zero_offset_ticks, lim)
            for j, lim in zip(joints, self.limits)
        )
        self._windows = tuple(j.tick_window(self.model) for j in self.joints)  # validates
        self.safe = safe
        self.profile_velocity = profile_velocity
        self.profile_acceleration = profile_acceleration
        self.write_servo_limits = write_servo_limits
        self.max_consecutive_errors = int(max_consecutive_errors)
        self.own_bus = own_bus
        if not (math.isfinite(watchdog) and 0 <= watchdog <= 2.54):
            raise ValueError(f"watchdog must be 0 (off) to 2.54 s, got {watchdog}")
        if watchdog and bus.protocol != 2.0:
            raise ValueError("the Bus Watchdog is an X series (Protocol 2.0) feature; use watchdog=0")
        self.watchdog = float(watchdog)
        self.gains = _check_gains(gains, len(joints), bus.protocol)
        self.watchdog_trips = 0
        #: ``{joint name: DynamixelError}`` of the last :meth:`read`, also the failures it
        #: rode through (the loop counts them towards its servo failsafe).
        self.last_read_failures: dict[str, DynamixelError] = {}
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

    def open(self) -> DynamixelJoints:
        """Open the bus, check every servo's model, configure and enable torque.

        Order matters: torque off first (Operating Mode and the position limits are
        EEPROM, writable only with torque off, ROBOTIS e-manual), then mode, limits and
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

    #: Tries of each exchange at open and of the safe state's torque off. A status packet
    #: lost on the line, or late (the SDK waits 2 x LATENCY_TIMER + 2 ms for it, 34 ms by
    #: default, on the host's clock), is asked for again: each of these exchanges is a
    #: read or an idempotent write, and a servo that does not answer fails every try
    #: (counted in :attr:`errors` each time).
    STATUS_TRIES = 3

    def _until_answered(self, exchange: Callable[..., _T], *args: Any) -> _T:
        """``exchange(*args)``, tried again on a lost or corrupt status packet."""
        for _ in range(self.STATUS_TRIES - 1):
            try:
                return exchange(*args)
            except DynamixelCommError as exc:
                if exc.result not in (COMM_RX_TIMEOUT, COMM_RX_CORRUPT):
                    raise
        return exchange(*args)

    def _read_all(self) -> dict[int, int]:
        positions, failures = self.bus.read_positions(self.ids)
        if failures:
            raise next(iter(failures.values()))
        return positions

    def _configure(self) -> None:
        bus, answered = self.bus, self._until_answered
        for j in self.joints:
            answered(bus.check_model, j.servo_id, self.expected_model)
        answered(bus.set_torque, self.ids, False)
        for j, (lo, hi) in zip(self.joints, self._windows):
            if bus.protocol == 2.0:
                answered(bus.set_operating_mode, j.servo_id, "position")
                if self.write_servo_limits:
                    answered(bus.write, j.servo_id, "max_position_limit", hi)
                    answered(bus.write, j.servo_id, "min_position_limit", lo)
            elif self.write_servo_limits:
                answered(bus.write, j.servo_id, "cw_angle_limit", lo)
                answered(bus.write, j.servo_id, "ccw_angle_limit", hi)
            vel, acc = profile_units(self.model, self.profile_velocity, self.profile_acceleration)
            if vel is not None or acc is not None:
                answered(bus.set_profile, j.servo_id, vel, acc)
        for j, g in zip(self.joints, self.gains or ()):
            for item, value in g.items():
                answered(bus.write, j.servo_id, item, value)
        positions = answered(self._read_all)
        self._last = np.array([j.to_rad(positions[j.servo_id], self.model) for j in self.joints])
        answered(bus.set_torque, self.ids, True)
        if bus.protocol == 2.0:
            answered(bus.set_watchdog, self.ids, self.watchdog)  # 0 also clears a trip left by a last run

    def _rearm_watchdog(self) -> None:
        """After a silence of half the watchdog or more: count trips and re-arm."""
        if not self.watchdog or time.monotonic() - self.bus.last_tx < 0.5 * self.watchdog:
            return
        for sid in self.ids:
            if self.bus.watchdog_tripped(sid):
                self.watchdog_trips += 1
        self.bus.set_watchdog(self.ids, self.watchdog)

    def write(self, positions_rad) -> None:
        """Command every joint, rad: limits checked first (JointLimitError, nothing sent),
        then one sync write of goal positions."""
        pos = self.check_limits(positions_rad)
        goals = {}
        for j, (lo, hi), p in zip(self.joints, self._windows, pos):
            # Round, then clamp into the window: quantisation never passes a limit.
            goals[j.servo_id] = max(lo, min(hi, round(j.ticks_exact(float(p), self.model))))
        self._rearm_watchdog()
        self.bus.write_positions(goals)

    def read(self) -> np.ndarray:
        """Present joint positions, rad, shape (n_joints,).

        A servo that fails to answer is counted in :attr:`errors` and its last good
        position is returned, up to ``max_consecutive_errors`` in a row; then the
        error is raised. A hardware alert raises :class:`DynamixelHardwareError` at once
        (the servo has shut its torque off: the loop must stop and report).

        With the Bus Watchdog armed, each read also asks every servo whether its
        watchdog fired and re-arms one that did (counted in :attr:`watchdog_trips`): a
        servo can see a silence the host never made (an adapter or a driver holding the
        bytes back longer than the watchdog), and a sync write of goals gets no status,
        so without this check the servo would refuse every goal for the rest of the run
        while the host kept sending them.
        """
        if self.watchdog and self.bus.protocol == 2.0:
            try:
                tripped = [sid for sid in self.ids if self.bus.watchdog_tripped(sid)]
                if tripped:
                    self.watchdog_trips += len(tripped)
                    self.bus.set_watchdog(tripped, self.watchdog)
            except DynamixelError:
                pass  # a servo that does not answer is counted by the position read below
        positions, failures = self.bus.read_positions(self.ids)
        by_id = {j.servo_id: j.name for j in self.joints}
        self.last_read_failures = {by_id[sid]: exc for sid, exc in failures.items()}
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
                # Clamped into each joint's window: a horn pushed past a limit (or a
                # servo that overshot) is never commanded to stay outside it.
                windows = dict(zip(self.ids, self._windows))
                goals = {sid: max(windows[sid][0], min(windows[sid][1], p)) for sid, p in positions.items()}
                if goals:
                    self.bus.write_positions(goals)
                if failures:
                    first = next(iter(failures.values()))
            except DynamixelError as exc:
                first = exc
        else:
            try:
                self.torque_off()
            except DynamixelError as exc:
                first = exc
        if first is not None:
            raise first

    def torque_off(self) -> None:
        """Torque off every servo (the horns go limp), whatever the configured safe state.

        Every servo is tried; the first failure is raised afterwards."""
        first: Exception | None = None
        for sid in self.ids:
            try:
                self._until_answered(self.bus.write, sid, "torque_enable", 0)
            except DynamixelHardwareError:
                pass  # the write took effect; the alert is counted
            except DynamixelError as exc:
                first = first or exc
        if first is not None:
            raise first

    def resume(self) -> None:
        """Torque back on after :meth:`torque_off` (each servo holds where it is)."""
        self.bus.set_torque(self.ids, True)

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


# -------------------------------------------------------------- building joints ---


def _per_joint(values, n: int, key: str) -> list | None:
    if values is None:
        return None
    values = list(values)
    if len(values) != n:
        raise ConfigError(f"{key!r} needs {n} values (one per id), got {len(values)}")
    return values


def dynamixel_joints(
    port: str,
    *,
    ids: Sequence[int] | None = None,
    baud: int = 1_000_000,
    protocol: float | None = None,
    model: str | None = None,
    names: Sequence[str] | None = None,
    directions: Sequence[int] | None = None,
    zero_offsets: Sequence[float] | None = None,
    zero_offsets_ticks: Sequence[float] | None = None,
    limits: Sequence[JointLimits | tuple[float, float]] | None = None,
    safe: SafeState | str = SafeState.TORQUE_OFF,
    profile_velocity: float | None = None,
    profile_acceleration: float | None = None,
    read_method: str | None = None,
    max_consecutive_errors: int = 5,
    latency_ms: float | None = None,
    watchdog: float | None = None,
    gains: Sequence[dict] | None = None,
) -> DynamixelJoints:
    """Build (unopened) :class:`DynamixelJoints`, one servo per joint, from values.

    Parameters
    ----------
    port : str
        Serial device of the bus.
    ids : sequence of int
        Servo IDs in joint order (required).
    baud : int
        Bits per second (one of :data:`~gimbalkit.devices.dynamixel.bus.SDK_BAUDS`).
    protocol : float or None
        2.0 or 1.0; default the model's, else 2.0.
    model : str or None
        Expected model key (``xl430``, ``xm430``, ``ax12``); None accepts any supported.
    names : sequence of str, optional
        Joint names; default ``pan, tilt`` for two ids, else ``servo<ID>``.
    directions : sequence of int, optional
        +1 / -1 per joint.
    zero_offsets : sequence of float, optional
        Zero offsets, rad of horn rotation from the centre (or ``zero_offsets_ticks`` in
        raw units; not both).
    limits : sequence of JointLimits or (lower, upper), optional
        Joint limits, rad (default each servo's whole range).
    safe : SafeState or str
        Safe state at close: torque off (default) or hold.
    profile_velocity, profile_acceleration : float or None
        Joint speed (rad/s) and acceleration (rad/s²) limits.
    read_method : str or None
        ``sync``, ``bulk`` or ``each``.
    max_consecutive_errors : int
        Consecutive read failures absorbed per servo.
    latency_ms : float or None
        USB adapter latency the status timeout allows for (SDK: 16).
    watchdog : float or None
        Bus Watchdog, s (0 off); default 0.5 s on Protocol 2.0 (the bridge firmware's
        own silence limit), off on 1.0 (the AX-12A has none).
    gains : sequence of dict, optional
        Per-joint control-table gains written at open (see :class:`DynamixelJoints`).

    Raises
    ------
    ConfigError
        A missing id list, or a per-joint list of another length than ``ids``.
    ValueError
        Values the bus or the joints reject (baud, model, safe state, limits).
    """
    if not ids:
        raise ConfigError("'ids' is required, e.g. ids=1,2")
    ids = [int(i) for i in ids]
    n = len(ids)
    if model is not None and model not in MODELS:
        raise ConfigError(f"'model': unknown {model!r}; known: {sorted(MODELS)}")
    if protocol is None:
        protocol = MODELS[model].protocol if model is not None else 2.0
    names = _per_joint(names, n, "names") or (["pan", "tilt"] if n == 2 else [f"servo{i}" for i in ids])
    directions = _per_joint(directions, n, "directions") or [1] * n
    rad_offsets = _per_joint(zero_offsets, n, "zero_offsets")
    ticks = _per_joint(zero_offsets_ticks, n, "zero_offsets_ticks")
    if rad_offsets is not None and ticks is not None:
        raise ConfigError("give zero offsets in rad or in raw units ('offsets'), not both")
    lims = [
        lim if lim is None or isinstance(lim, JointLimits) else JointLimits(*lim)
        for lim in (_per_joint(limits, n, "limits") or [None] * n)
    ]
    bus = DynamixelBus(port, baud=baud, protocol=protocol, read_method=read_method, latency_ms=latency_ms)
    conv_model = MODELS[model] if model else next(m for m in MODELS.values() if m.protocol == bus.protocol)
    if rad_offsets is not None:
        ticks = [r / conv_model.rad_per_tick for r in rad_offsets]
    specs = [
        JointSpec(nm, i, d, o, lim)
        for nm, i, d, o, lim in zip(names, ids, directions, ticks or [0.0] * n, lims)
    ]
    safe = SafeState.parse(safe)
    if watchdog is None:
        watchdog = 0.5 if bus.protocol == 2.0 else 0.0
    return DynamixelJoints(
        bus,
        specs,
        model=model,
        safe="hold" if safe is SafeState.HOLD else "torque_off",
        profile_velocity=profile_velocity,
        profile_acceleration=profile_acceleration,
        max_consecutive_errors=max_consecutive_errors,
        watchdog=watchdog,
        gains=gains,
    )


#: Gain items a tuning may write (X series, ROBOTIS e-manual: 0-16383 each).
GAIN_ITEMS = (
    "position_p_gain",
    "position_i_gain",
    "position_d_gain",
    "feedforward_1st_gain",
    "feedforward_2nd_gain",
)


def _check_gains(gains, n: int, protocol: float) -> tuple[dict, ...] | None:
    """Validate per-joint gain dicts; ValueError names the bad item."""
    if gains is None:
        return None
    gains = list(gains)
    if len(gains) != n:
        raise ValueError(f"gains: {len(gains)} entries for {n} joints")
    if protocol != 2.0 and any(gains):
        raise ValueError("gains: position PID gains are an X series (Protocol 2.0) feature")
    out = []
    for g in gains:
        for item, value in dict(g).items():
            if item not in GAIN_ITEMS:
                raise ValueError(f"gains: unknown item {item!r}; known: {', '.join(GAIN_ITEMS)}")
            if not (isinstance(value, int) and 0 <= value <= 16383):
                raise ValueError(f"gains: {item} = {value!r}: expected an integer 0-16383")
        out.append(dict(g))
    return tuple(out)


def _port(target: str) -> dict:
    if not target:
        raise ValueError("no serial port, e.g. dynamixel:/dev/ttyUSB0?ids=1,2")
    return {"port": target}


def _milliseconds(text: str) -> float:
    """A number of milliseconds, returned in seconds."""
    return number(text) / 1000.0


def _safe(text: str) -> SafeState:
    try:
        return SafeState.parse(text)
    except ValueError:
        raise ValueError("expected a safe state: torque_off (torque-off) or hold") from None


register_scheme(
    Scheme(
        "dynamixel",
        "sink",
        dynamixel_joints,
        _port,
        {
            "ids": Param(listed(integer)),
            "baud": Param(integer),
            "protocol": Param(number),
            "model": Param(word),
            "names": Param(listed(word)),
            "directions": Param(listed(integer)),
            "offsets": Param(listed(number), "zero_offsets_ticks"),
            "offsets_deg": Param(listed(degrees), "zero_offsets"),
            "limits_deg": Param(listed(degree_range), "limits"),
            "safe": Param(_safe),
            "profile_velocity_dps": Param(degrees, "profile_velocity"),
            "profile_acceleration_dps2": Param(degrees, "profile_acceleration"),
            "read": Param(word, "read_method"),
            "max_errors": Param(integer, "max_consecutive_errors"),
            "latency_ms": Param(number),
            "watchdog_ms": Param(_milliseconds, "watchdog"),
        },
        inject=("limits", "names", "safe"),
    )
)

__all__ = ["DynamixelJoints", "GAIN_ITEMS", "JointSpec", "dynamixel_joints"]
