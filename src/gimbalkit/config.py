"""The rig config (``rig.toml``): read, validate, and turn into the objects the loop needs.

The device URIs are parsed once, by the device registry the CLI uses
(:func:`gimbalkit.devices.resolve`), into typed specs (:class:`SourceSpec`,
:class:`SinkSpec`: scheme + factory keywords); nothing is turned back into URI text.

Degrees appear here and only here (and on the command line): every angle in the file is in
degrees (keys end in ``_deg``, ``_dps``, ``_dps2``), every angle in :class:`RigConfig` is
in radians. A validation error names the dotted key, the bad value and what is allowed::

    rig.toml: kinematics.pan.max_deg = 'wide': expected a number (degrees)

The file's layout, with every key and its default, is documented in ``examples/rig.toml``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from gimbalkit.control.safety import IMU_LOST_ACTIONS, SafetyPolicy
from gimbalkit.devices.registry import DeviceSpec, resolve
from gimbalkit.devices.sink import SafeState
from gimbalkit.errors import ConfigError

MODES = ("stabilise", "look-at", "manual")
HEADINGS = ("lock", "follow")
MANUAL_FRAMES = ("camera", "world")
SAFE_STATES = tuple(state.value for state in SafeState)

#: Every table and key the file may contain (unknown keys are errors, so typos are caught).
_KNOWN = {
    "": {
        "source",
        "filter",
        "servos",
        "kinematics",
        "trajectory",
        "mode",
        "loop",
        "log",
        "ros2",
        "safety",
        "manual",
    },
    "source": {"uri", "stale_timeout_s", "calibration"},
    "filter": {"name", "params"},
    "servos": {"uri", "safe_state", "names", "tuning"},
    "servos.tuning": {"part", "latency_ms", "pan", "tilt"},
    "servos.tuning.pan": {"lead_ms", *(f"{g}_gain" for g in ("p", "i", "d", "ff1", "ff2"))},
    "servos.tuning.tilt": {"lead_ms", *(f"{g}_gain" for g in ("p", "i", "d", "ff1", "ff2"))},
    "kinematics": {"mount", "camera_forward", "singular_deg", "pan", "tilt"},
    "kinematics.pan": {"min_deg", "max_deg", "zero_offset_deg", "direction"},
    "kinematics.tilt": {"min_deg", "max_deg", "zero_offset_deg", "direction"},
    "trajectory": {"max_rate_dps", "max_accel_dps2"},
    "mode": {
        "name",
        "elevation_deg",
        "azimuth_deg",
        "heading",
        "smoothing_s",
        "azimuth_offset_deg",
        "direction",
        "point",
        "position",
        "frame",
    },
    "loop": {"rate_hz", "status_every_s"},
    "manual": {
        "input",
        "deadman_s",
        "key_rate_dps",
        "max_rate_dps",
        "deadzone",
        "expo",
        "invert_tilt",
        "pan_axis",
        "tilt_axis",
        "buttons",
    },
    "log": {"path"},
    "safety": {
        "imu_lost",
        "failsafe_timeout_s",
        "park_deg",
        "park_rate_dps",
        "max_servo_errors",
        "safe_state_timeout_s",
    },
}


class SourceSpec(DeviceSpec):
    """The IMU source of a rig: scheme + typed factory keywords (``source.uri``, parsed)."""


class SinkSpec(DeviceSpec):
    """The servo sink of a rig: scheme + typed factory keywords (``servos.uri``, parsed)."""


#: Sink factory keywords that map joints, which belong to ``[kinematics]``; the URI key
#: each comes from.
_MAPPING_KWARGS = {
    "directions": "directions",
    "zero_offsets_ticks": "offsets",
    "zero_offsets": "offsets_deg",
    "limits": "limits_deg",
}
#: Sink factory keyword holding one entry per joint, per scheme (the rig has two joints).
_JOINT_LISTS = {"dynamixel": "ids", "pca9685": "channels"}


def source_spec(uri: str, where: str = "source.uri") -> SourceSpec:
    """Parse a source URI once, by the device registry; ConfigError names ``where``."""
    try:
        spec = resolve(uri, "source")
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    return SourceSpec(spec.scheme, spec.kwargs, spec.uri)


def sink_spec(uri: str, where: str = "servos.uri") -> SinkSpec:
    """Parse a rig's servo URI once, by the device registry, and check it fits the rig.

    Raises
    ------
    ConfigError
        Naming ``where``: what the registry rejects, joint mappings that belong in
        ``[kinematics]``, or a joint list that is not two long (pan, tilt).
    """
    try:
        spec = resolve(uri, "sink")
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    clash = [key for kw, key in _MAPPING_KWARGS.items() if kw in spec.kwargs]
    if clash:
        raise ConfigError(
            f"{where}: {', '.join(clash)} must not be set in the URI; give "
            "directions, zero offsets and limits in [kinematics.pan] and "
            "[kinematics.tilt] (the rig model applies them)"
        )
    key = _JOINT_LISTS.get(spec.scheme)
    if key is not None and key in spec.kwargs and len(spec.kwargs[key]) != 2:
        raise ConfigError(f"{where} ({key}) = {uri!r}: expected 2 comma-separated integers (pan, tilt)")
    return SinkSpec(spec.scheme, spec.kwargs, spec.uri)


@dataclass(frozen=True)
class AxisConfig:
    """One joint: limits (rad, rig joint angles), servo zero offset (rad) and direction."""

    lower: float
    upper: float
    zero_offset: float = 0.0
    direction: int = 1


#: The manual input devices (``[manual] input``, ``--manual``).
MANUAL_INPUTS = ("keyboard", "gamepad")
#: What each gamepad button does unless ``[manual.buttons]`` says otherwise (evdev names).
DEFAULT_BUTTONS = {"BTN_SOUTH": "manual", "BTN_EAST": "stabilise", "BTN_NORTH": "centre", "BTN_WEST": "park"}


def manual_input(text: str, where: str = "--manual") -> tuple[str, str | None]:
    """Parse a manual input name: ``keyboard``, ``gamepad`` or ``gamepad:/dev/input/eventN``.

    Returns
    -------
    (kind, path)
        ``kind`` in :data:`MANUAL_INPUTS`; ``path`` the gamepad's event device, or None
        (the keyboard, or the first gamepad found).

    Raises
    ------
    ConfigError
        Naming ``where`` and what is allowed.
    """
    kind, _, path = str(text).partition(":")
    if kind not in MANUAL_INPUTS or (kind == "keyboard" and path) or (kind == "gamepad" and _ and not path):
        raise ConfigError(f"{where} = {text!r}: expected keyboard, gamepad or gamepad:/dev/input/eventN")
    return kind, (path or None)


@dataclass(frozen=True)
class ManualSpec:
    """``[manual]``: the manual input devices' settings, in SI units (radians, seconds).

    Attributes
    ----------
    input : str or None
        ``keyboard``, ``gamepad`` or ``gamepad:/dev/input/eventN``; None: no manual input
        unless ``--manual`` asks for one.
    deadman : float
        s without input after which a moving camera stops and holds.
    key_rate : float
        rad/s an arrow key moves the camera at.
    max_rate : float
        rad/s at full stick deflection (and the most ``faster`` raises the key rate to).
    deadzone : float
        Stick deadzone, fraction of full deflection.
    expo : float
        Stick expo, 0 (linear) .. 1 (cubic).
    invert_tilt : bool
        Stick forward tilts down instead of up.
    pan_axis, tilt_axis : str
        evdev absolute-axis names of the stick (``ABS_X``, ``ABS_Y``, ``ABS_RX``...).
    buttons : dict
        evdev button name -> action (:data:`gimbalkit.control.manual_input.actions.ACTIONS`).
    """

    input: str | None = None
    deadman: float = 0.75
    key_rate: float = math.radians(20.0)
    max_rate: float = math.radians(60.0)
    deadzone: float = 0.1
    expo: float = 0.3
    invert_tilt: bool = False
    pan_axis: str = "ABS_X"
    tilt_axis: str = "ABS_Y"
    buttons: dict = field(default_factory=lambda: dict(DEFAULT_BUTTONS))


#: ``servos.tuning.<axis>.<key>_gain`` keys and the X-series control-table items they set.
GAIN_KEYS = {
    "p_gain": "position_p_gain",
    "i_gain": "position_i_gain",
    "d_gain": "position_d_gain",
    "ff1_gain": "feedforward_1st_gain",
    "ff2_gain": "feedforward_2nd_gain",
}


@dataclass(frozen=True)
class ServoTuning:
    """``[servos.tuning]``: per-servo tuning, in SI units.

    Attributes
    ----------
    part : str or None
        The servo part whose documented defaults fill what the file leaves out
        (:data:`gimbalkit.control.compensation.PART_DEFAULTS`: ``xl430``, ``xm430``,
        ``ax12``, ``sg90``, ``mg996r``, ``digital-hs``); None: no compensation by default.
    latency : float
        IMU→servo delay predicted over, s.
    lead : tuple of 2 floats
        Rate feed-forward lead (pan, tilt), s.
    gains : tuple of 2 dicts
        Control-table gains to write (pan, tilt): X-series item name -> raw value.
    """

    part: str | None = None
    latency: float = 0.0
    lead: tuple = (0.0, 0.0)
    gains: tuple = ({}, {})

    def compensation(self):
        """The :class:`~gimbalkit.control.compensation.Compensation` of this tuning."""
        from gimbalkit.control.compensation import Compensation

        return Compensation(latency=self.latency, lead=tuple(self.lead))


@dataclass(frozen=True)
class RigConfig:
    """A validated rig config, in SI units (radians).

    See ``examples/rig.toml`` for the meaning and default of every field.
    """

    source: SourceSpec
    stale_timeout: float = 0.1
    filter_name: str = "robust"
    filter_params: dict = field(default_factory=dict)
    sink: SinkSpec = field(default_factory=lambda: SinkSpec("bridge", {"port": None}))
    safe_state: SafeState = SafeState.HOLD
    joint_names: tuple = ("pan", "tilt")
    mount: tuple = (1.0, 0.0, 0.0, 0.0)
    camera_forward: tuple = (1.0, 0.0, 0.0)
    singular: float = math.radians(2.0)
    pan: AxisConfig = AxisConfig(math.radians(-170.0), math.radians(170.0))
    tilt: AxisConfig = AxisConfig(math.radians(-80.0), math.radians(80.0))
    max_rate: float = math.radians(180.0)
    max_accel: float = math.radians(720.0)
    mode: str = "stabilise"
    mode_params: dict = field(default_factory=dict)
    rate_hz: float = 200.0
    status_every: float = 0.5
    log_path: str | None = None
    #: ``[source] calibration``: the calibration file the source's samples go through
    #: (gimbalkit.devices.calibrated); relative paths are relative to the rig.toml.
    calibration: str | None = None
    #: The ``[ros2]`` table (:class:`gimbalkit.ros2.settings.Ros2Settings`; None = absent, off).
    ros2: Any = None
    safety: SafetyPolicy = field(default_factory=SafetyPolicy)
    park: tuple = (0.0, 0.0)  # park joint angles (pan, tilt), rad, for safety.imu_lost = "park"
    manual: ManualSpec = field(default_factory=ManualSpec)
    #: ``[servos.tuning]``: latency compensation, rate feed-forward and servo gains.
    tuning: ServoTuning = field(default_factory=ServoTuning)

    @property
    def source_uri(self) -> str:
        """The source as written (``scheme:{keywords}`` when built from values)."""
        return self.source.describe()

    def rig_model(self):
        """The :class:`~gimbalkit.control.kinematics.RigModel` this config describes."""
        from gimbalkit.control.kinematics import JointRange, RigModel, ServoMap

        return RigModel(
            mount=self.mount,
            pan_range=JointRange(self.pan.lower, self.pan.upper),
            tilt_range=JointRange(self.tilt.lower, self.tilt.upper),
            pan_servo=ServoMap(self.pan.direction, self.pan.zero_offset),
            tilt_servo=ServoMap(self.tilt.direction, self.tilt.zero_offset),
            camera_forward=self.camera_forward,
            singular=self.singular,
        )

    def build_mode(self):
        """The control :class:`~gimbalkit.control.modes.Mode` this config selects."""
        from gimbalkit.control import modes

        p = self.mode_params
        if self.mode == "stabilise":
            return modes.Stabilise(
                elevation=p.get("elevation", 0.0),
                azimuth=p.get("azimuth"),
                heading=p.get("heading", "lock"),
                smoothing=p.get("smoothing", 2.0),
                azimuth_offset=p.get("azimuth_offset", 0.0),
            )
        if self.mode == "look-at":
            return modes.LookAt(
                direction=p.get("direction"),
                point=p.get("point"),
                position=p.get("position", (0.0, 0.0, 0.0)),
            )
        return modes.Manual(frame=p.get("frame", "camera"))

    def build_trajectory(self):
        """The :class:`~gimbalkit.control.trajectory.SlerpTrajectory` of this config."""
        from gimbalkit.control.trajectory import SlerpTrajectory

        return SlerpTrajectory(self.max_rate, self.max_accel)


class ConfigProblems(ConfigError):
    """Every problem found in one config file (each a message naming its dotted key).

    Attributes
    ----------
    problems : list of str
        One message per problem, in file order.
    """

    def __init__(self, problems: list[str]):
        super().__init__("\n".join(problems))
        self.problems = list(problems)


class _Reader:
    """Walks the parsed TOML, converting and checking each key with its dotted name.

    Problems are collected (:attr:`problems`) rather than raised one at a time, so a file
    with several mistakes is reported whole; :func:`parse_config` raises them together.
    """

    def __init__(self, data: dict, where: str):
        self.data = data
        self.where = where
        self.problems: list[str] = []

    def attempt(self, read, default=None):
        """``read()``, or ``default`` after noting its ConfigError in :attr:`problems`."""
        try:
            return read()
        except ConfigProblems as exc:
            self.problems.extend(exc.problems)
        except ConfigError as exc:
            self.problems.append(str(exc))
        return default

    def err(self, key: str, value, why: str) -> ConfigError:
        return ConfigError(f"{self.where}: {key} = {value!r}: {why}")

    def table(self, dotted: str) -> dict:
        node = self.data
        for part in [p for p in dotted.split(".") if p]:
            node = node.get(part, {})
            if not isinstance(node, dict):
                raise self.err(dotted, node, "expected a table")
        allowed = _KNOWN[dotted]
        for key in node:
            if key not in allowed and not (dotted == "filter" and key == "params"):
                full = f"{dotted}.{key}" if dotted else key
                self.problems.append(
                    str(
                        ConfigError(
                            f"{self.where}: unknown key {full!r}; allowed in "
                            f"[{dotted or 'top level'}]: {', '.join(sorted(allowed))}"
                        )
                    )
                )
        return node

    def number(
        self, tbl: dict, dotted: str, default=None, lo=-math.inf, hi=math.inf, required=False, strict_lo=False
    ):
        key = dotted.rsplit(".", 1)[-1]
        if key not in tbl:
            if required:
                raise ConfigError(f"{self.where}: missing required key {dotted!r}")
            return default
        v = tbl[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.err(dotted, v, "expected a finite number")
        if v < lo or v > hi or (strict_lo and v <= lo):
            if strict_lo:
                rng = f"> {lo}" + ("" if hi == math.inf else f" and <= {hi}")
            else:
                rng = f">= {lo}" if hi == math.inf else f"{lo}..{hi}"
            raise self.err(dotted, v, f"allowed {rng}")
        return float(v)

    def choice(self, tbl: dict, dotted: str, allowed, default):
        key = dotted.rsplit(".", 1)[-1]
        v = tbl.get(key, default)
        if v not in allowed:
            raise self.err(dotted, v, f"allowed: {', '.join(map(str, allowed))}")
        return v

    def string(self, tbl: dict, dotted: str, default=None, required=False):
        key = dotted.rsplit(".", 1)[-1]
        if key not in tbl:
            if required:
                raise ConfigError(f"{self.where}: missing required key {dotted!r}")
            return default
        v = tbl[key]
        if not isinstance(v, str) or not v:
            raise self.err(dotted, v, "expected a non-empty string")
        return v

    def vector(self, tbl: dict, dotted: str, n: int, default=None, unit=False):
        key = dotted.rsplit(".", 1)[-1]
        if key not in tbl:
            return default
        v = tbl[key]
        if (
            not isinstance(v, list)
            or len(v) != n
            or any(isinstance(c, bool) or not isinstance(c, (int, float)) or not math.isfinite(c) for c in v)
        ):
            raise self.err(dotted, v, f"expected a list of {n} finite numbers")
        norm = math.sqrt(sum(c * c for c in v))
        if unit:
            if norm == 0:
                raise self.err(dotted, v, "must not be all zeros")
            if abs(norm - 1.0) > 1e-3:
                raise self.err(dotted, v, f"must have unit norm (got {norm:.6f})")
            return tuple(float(c) / norm for c in v)
        return tuple(float(c) for c in v)


def _tuning(r: _Reader, srv: dict) -> ServoTuning:
    """``[servos.tuning]``: the part's documented defaults, overridden key by key."""
    from gimbalkit.control.compensation import PART_DEFAULTS, PART_GAINS

    if "tuning" not in srv:
        return ServoTuning()
    tb = r.table("servos.tuning")
    part = r.attempt(lambda: r.choice(tb, "servos.tuning.part", (*PART_DEFAULTS, None), None))
    base = PART_DEFAULTS.get(part) if part is not None else None
    lat0 = 1000.0 * base.latency if base is not None else 0.0
    latency = r.attempt(lambda: r.number(tb, "servos.tuning.latency_ms", lat0, 0.0, 500.0), lat0)
    leads, gains = [], []
    for i, axis in enumerate(("pan", "tilt")):
        dotted = f"servos.tuning.{axis}"
        at = r.table(dotted)
        lead0 = 1000.0 * base.lead[i] if base is not None else 0.0
        lead_ms = r.attempt(
            lambda at=at, dotted=dotted, lead0=lead0: r.number(at, f"{dotted}.lead_ms", lead0, 0.0, 500.0),
            lead0,
        )
        leads.append(lead_ms / 1000.0)
        g = dict(PART_GAINS.get(part, {})) if part is not None else {}
        for key, item in GAIN_KEYS.items():
            if key not in at:
                continue
            v = at[key]
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 16383:
                r.problems.append(str(r.err(f"{dotted}.{key}", v, "expected an integer 0-16383 (raw units)")))
                continue
            g[item] = v
        gains.append(g)
    return ServoTuning(part, latency / 1000.0, tuple(leads), tuple(gains))


def _axis(r: _Reader, name: str, default_lo: float, default_hi: float) -> AxisConfig:
    dotted = f"kinematics.{name}"
    tbl = r.table(dotted)
    lo = r.attempt(lambda: r.number(tbl, f"{dotted}.min_deg", default_lo, -720.0, 720.0), default_lo)
    hi = r.attempt(lambda: r.number(tbl, f"{dotted}.max_deg", default_hi, -720.0, 720.0), default_hi)
    if not lo < hi:
        r.problems.append(f"{r.where}: {dotted}.min_deg = {lo} must be below {dotted}.max_deg = {hi}")
        lo, hi = default_lo, default_hi
    off = r.attempt(lambda: r.number(tbl, f"{dotted}.zero_offset_deg", 0.0, -360.0, 360.0), 0.0)
    direction = tbl.get("direction", 1)
    if direction not in (1, -1) or isinstance(direction, bool):
        r.problems.append(str(r.err(f"{dotted}.direction", direction, "allowed: 1, -1")))
        direction = 1
    return AxisConfig(math.radians(lo), math.radians(hi), math.radians(off), int(direction))


def _mode_params(r: _Reader, md: dict, mode: str) -> dict:
    """The control mode's parameters (radians), read from ``[mode]``."""
    where = r.where
    mp: dict = {}
    if mode == "stabilise":
        mp["elevation"] = math.radians(r.number(md, "mode.elevation_deg", 0.0, -90.0, 90.0))
        az = r.number(md, "mode.azimuth_deg", None, -360.0, 360.0)
        mp["azimuth"] = None if az is None else math.radians(az)
        mp["heading"] = r.choice(md, "mode.heading", HEADINGS, "lock")
        mp["smoothing"] = r.number(md, "mode.smoothing_s", 2.0, 0.0, 600.0, strict_lo=True)
        mp["azimuth_offset"] = math.radians(r.number(md, "mode.azimuth_offset_deg", 0.0, -360.0, 360.0))
    elif mode == "look-at":
        d = r.vector(md, "mode.direction", 3)
        p = r.vector(md, "mode.point", 3)
        if (d is None) == (p is None):
            raise ConfigError(
                f"{where}: mode.name = 'look-at' needs exactly one of mode.direction or mode.point"
            )
        if d is not None and not any(d):
            raise r.err("mode.direction", list(d), "must not be all zeros")
        mp["direction"], mp["point"] = d, p
        mp["position"] = r.vector(md, "mode.position", 3, (0.0, 0.0, 0.0))
    else:
        mp["frame"] = r.choice(md, "mode.frame", MANUAL_FRAMES, "camera")
    return mp


def parse_config(data: dict, where: str = "rig.toml") -> RigConfig:
    """Validate a parsed TOML document and build a :class:`RigConfig` (radians).

    Parameters
    ----------
    data : dict
        What :func:`tomllib.load` returned.
    where : str
        File name used in error messages.

    Raises
    ------
    ConfigProblems
        A :class:`~gimbalkit.errors.ConfigError` listing every problem of the file, each
        naming the dotted key, its value and what is allowed.
    """
    r = _Reader(data, where)
    a = r.attempt
    r.table("")
    src = r.table("source")
    source = a(lambda: source_spec(r.string(src, "source.uri", required=True), f"{where}: source.uri"))
    stale = a(lambda: r.number(src, "source.stale_timeout_s", 0.1, 0.0, 10.0, strict_lo=True), 0.1)
    calibration = a(lambda: r.string(src, "source.calibration", None))

    flt = r.table("filter")
    filter_name = a(lambda: r.string(flt, "filter.name", "robust"), "robust")
    try:
        from gimbalkit import filters

        known = filters.names()
    except Exception:  # pragma: no cover - the filters package is part of the library
        known = []
    if known and filter_name not in known:
        r.problems.append(str(r.err("filter.name", filter_name, f"allowed: {', '.join(known)}")))
    params = flt.get("params", {})
    if not isinstance(params, dict):
        r.problems.append(str(r.err("filter.params", params, "expected a table of the filter's parameters")))
        params = {}

    srv = r.table("servos")
    sink = a(lambda: sink_spec(r.string(srv, "servos.uri", required=True), f"{where}: servos.uri"))
    safe = SafeState(a(lambda: r.choice(srv, "servos.safe_state", SAFE_STATES, "hold"), "hold"))
    names = srv.get("names", ["pan", "tilt"])
    if not isinstance(names, list) or len(names) != 2 or not all(isinstance(n, str) and n for n in names):
        r.problems.append(str(r.err("servos.names", names, 'expected two joint names, e.g. ["pan", "tilt"]')))
        names = ["pan", "tilt"]
    tuning = a(lambda: _tuning(r, srv), ServoTuning())
    if sink is not None and any(tuning.gains):
        if sink.scheme != "dynamixel":
            r.problems.append(
                f"{where}: servos.tuning: gains (p_gain ...) are Dynamixel X control-table items; "
                f"servos.uri is a {sink.scheme!r} sink"
            )
        else:
            sink = SinkSpec(sink.scheme, {**sink.kwargs, "gains": tuning.gains}, sink.uri)

    kin = r.table("kinematics")
    mount = a(
        lambda: r.vector(kin, "kinematics.mount", 4, (1.0, 0.0, 0.0, 0.0), unit=True), (1.0, 0.0, 0.0, 0.0)
    )
    fwd = a(
        lambda: r.vector(kin, "kinematics.camera_forward", 3, (1.0, 0.0, 0.0), unit=True), (1.0, 0.0, 0.0)
    )
    if abs(fwd[1]) > 1e-6:
        r.problems.append(
            str(
                r.err(
                    "kinematics.camera_forward",
                    list(fwd),
                    "must lie in the tilt link's x-z plane (y component 0)",
                )
            )
        )
    singular = a(lambda: r.number(kin, "kinematics.singular_deg", 2.0, 0.0, 30.0, strict_lo=True), 2.0)
    # Defaults inside one turn of a position-mode servo (a one-turn Dynamixel cannot reach
    # both ±180°: that is 4096 ticks on a 0..4095 scale).
    pan = _axis(r, "pan", -170.0, 170.0)
    tilt = _axis(r, "tilt", -80.0, 80.0)

    trj = r.table("trajectory")
    max_rate = a(lambda: r.number(trj, "trajectory.max_rate_dps", 180.0, 0.0, 3600.0, strict_lo=True), 180.0)
    max_accel = a(lambda: r.number(trj, "trajectory.max_accel_dps2", 720.0, 0.0, 1e5, strict_lo=True), 720.0)

    md = r.table("mode")
    mode = a(lambda: r.choice(md, "mode.name", MODES, "stabilise"), "stabilise")
    mp: dict = a(lambda: _mode_params(r, md, mode), {})

    lp = r.table("loop")
    rate = a(lambda: r.number(lp, "loop.rate_hz", 200.0, 1.0, 2000.0), 200.0)
    status = a(lambda: r.number(lp, "loop.status_every_s", 0.5, 0.0, 3600.0, strict_lo=True), 0.5)

    lg = r.table("log")
    log_path = a(lambda: r.string(lg, "log.path", None))
    safety, park = a(lambda: _safety(r), (SafetyPolicy(), (0.0, 0.0)))
    manual = a(lambda: _manual(r), ManualSpec())

    from gimbalkit.ros2.settings import parse_ros2  # validated there; needs no Zenoh

    ros2 = a(lambda: parse_ros2(data["ros2"], where)) if "ros2" in data else None
    if r.problems:
        raise ConfigProblems(r.problems)

    return RigConfig(
        source=source,
        stale_timeout=stale,
        filter_name=filter_name,
        filter_params=dict(params),
        sink=sink,
        safe_state=safe,
        joint_names=tuple(names),
        mount=mount,
        camera_forward=fwd,
        singular=math.radians(singular),
        pan=pan,
        tilt=tilt,
        max_rate=math.radians(max_rate),
        max_accel=math.radians(max_accel),
        mode=mode,
        mode_params=mp,
        rate_hz=rate,
        status_every=status,
        log_path=log_path,
        calibration=calibration,
        ros2=ros2,
        safety=safety,
        park=park,
        manual=manual,
        tuning=tuning,
    )


def _safety(r: _Reader) -> tuple[SafetyPolicy, tuple]:
    """The ``[safety]`` table: failsafe policy and park joint angles (rad)."""
    sf = r.table("safety")
    d = SafetyPolicy()
    imu_lost = r.choice(sf, "safety.imu_lost", IMU_LOST_ACTIONS, d.imu_lost)
    timeout = r.number(sf, "safety.failsafe_timeout_s", d.failsafe_timeout, 0.0, 3600.0, strict_lo=True)
    park_deg = r.vector(sf, "safety.park_deg", 2, (0.0, 0.0))
    rate = r.number(sf, "safety.park_rate_dps", math.degrees(d.park_rate), 0.0, 3600.0, strict_lo=True)
    errors = r.number(sf, "safety.max_servo_errors", d.max_servo_errors, 1, 1_000_000)
    if errors != int(errors):
        raise r.err("safety.max_servo_errors", errors, "expected a whole number")
    safe_t = r.number(sf, "safety.safe_state_timeout_s", d.safe_state_timeout, 0.0, 60.0, strict_lo=True)
    policy = SafetyPolicy(
        imu_lost=imu_lost,
        failsafe_timeout=timeout,
        park_rate=math.radians(rate),
        max_servo_errors=int(errors),
        safe_state_timeout=safe_t,
    )
    return policy, tuple(math.radians(a) for a in park_deg)


def _manual(r: _Reader) -> ManualSpec:
    """The ``[manual]`` table: manual input device and its mapping (radians, seconds)."""
    from gimbalkit.control.manual_input.actions import ACTIONS

    mt = r.table("manual")
    d = ManualSpec()
    where = r.where
    text = r.string(mt, "manual.input", None)
    if text is not None:
        manual_input(text, f"{where}: manual.input")
    deadman = r.number(mt, "manual.deadman_s", d.deadman, 0.0, 60.0, strict_lo=True)
    key_rate = r.number(mt, "manual.key_rate_dps", math.degrees(d.key_rate), 0.0, 3600.0, strict_lo=True)
    max_rate = r.number(mt, "manual.max_rate_dps", math.degrees(d.max_rate), 0.0, 3600.0, strict_lo=True)
    if key_rate > max_rate:
        raise r.err("manual.key_rate_dps", key_rate, f"must not exceed manual.max_rate_dps = {max_rate:g}")
    dz = r.number(mt, "manual.deadzone", d.deadzone, 0.0, 0.9)
    ex = r.number(mt, "manual.expo", d.expo, 0.0, 1.0)
    invert = mt.get("invert_tilt", d.invert_tilt)
    if not isinstance(invert, bool):
        raise r.err("manual.invert_tilt", invert, "expected true or false")
    axes = []
    for key, default in (("pan_axis", d.pan_axis), ("tilt_axis", d.tilt_axis)):
        name = r.string(mt, f"manual.{key}", default)
        if not name.startswith("ABS_"):
            raise r.err(
                f"manual.{key}", name, "expected an evdev absolute-axis name (ABS_X, ABS_Y, ABS_RX, ...)"
            )
        axes.append(name)
    buttons = mt.get("buttons", d.buttons)
    if not isinstance(buttons, dict):
        raise r.err("manual.buttons", buttons, "expected a table of evdev button name = action")
    for name, action in buttons.items():
        if not (name.startswith("BTN_") or name.startswith("KEY_")):
            raise r.err(f"manual.buttons.{name}", action, "expected an evdev button name (BTN_SOUTH, ...)")
        if action not in ACTIONS:
            raise r.err(f"manual.buttons.{name}", action, f"allowed: {', '.join(ACTIONS)}")
    return ManualSpec(
        input=text,
        deadman=deadman,
        key_rate=math.radians(key_rate),
        max_rate=math.radians(max_rate),
        deadzone=dz,
        expo=ex,
        invert_tilt=invert,
        pan_axis=axes[0],
        tilt_axis=axes[1],
        buttons=dict(buttons),
    )


def _with_calibration(cfg: RigConfig, path: Path) -> RigConfig:
    """``cfg`` with ``source.calibration`` resolved against the rig.toml's folder and checked
    (the file read once here, so a bad file is reported at load time)."""
    if cfg.calibration is None:
        return cfg
    import dataclasses

    from gimbalkit.calibration import load as load_calibration

    cal_path = Path(cfg.calibration)
    if not cal_path.is_absolute():
        cal_path = path.parent / cal_path
    try:
        load_calibration(cal_path)
    except ConfigError as exc:
        raise ConfigError(f"{path}: source.calibration: {exc}") from None
    return dataclasses.replace(cfg, calibration=str(cal_path))


def load_config(path) -> RigConfig:
    """Read and validate ``rig.toml``.

    Raises
    ------
    ConfigError
        Missing file, TOML syntax error (with its line), or an invalid key.
    """
    path = Path(path)
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    return _with_calibration(parse_config(data, str(path)), path)


__all__ = [
    "AxisConfig",
    "ConfigError",
    "ConfigProblems",
    "DEFAULT_BUTTONS",
    "HEADINGS",
    "MANUAL_INPUTS",
    "MODES",
    "ManualSpec",
    "RigConfig",
    "SAFE_STATES",
    "SafeState",
    "SinkSpec",
    "SourceSpec",
    "load_config",
    "manual_input",
    "parse_config",
    "sink_spec",
    "source_spec",
]
