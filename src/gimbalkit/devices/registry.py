"""One registry of device schemes, for sample sources and servo sinks alike.

Each scheme (``serial``, ``wit``, ``i2c``, ``log``; ``dynamixel``, ``pca9685``, ``bridge``)
is registered by the module that implements it with a :class:`Scheme`: its role, a
factory taking *typed* keyword arguments, how its TARGET reads, and the query parameters
it declares. A URI becomes a :class:`DeviceSpec` (scheme + typed keywords) with
:func:`resolve`; :func:`open_source` / :func:`open_sink` build the (unopened) device.
The config keeps specs, never URI text, and the factories can be called with values:

>>> from gimbalkit.devices import open_sink, resolve
>>> spec = resolve("dynamixel:/dev/ttyUSB0?ids=1,2&baud=57600", "sink")
>>> spec.scheme, spec.kwargs["ids"], spec.kwargs["baud"]
('dynamixel', (1, 2), 57600)
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from gimbalkit.devices.uri import DeviceURI, Param, typed_kwargs
from gimbalkit.errors import ConfigError

#: Built-in schemes in listing order: name -> (role, module that registers it).
_BUILTIN: dict[str, tuple[str, str]] = {
    "serial": ("source", "gimbalkit.devices.bridge.source"),
    "wit": ("source", "gimbalkit.devices.witmotion"),
    "i2c": ("source", "gimbalkit.devices.i2c.source"),
    "log": ("source", "gimbalkit.logs.log_source"),
    "ros2": ("source", "gimbalkit.ros2.source"),
    "dynamixel": ("sink", "gimbalkit.devices.dynamixel.joints"),
    "pca9685": ("sink", "gimbalkit.devices.i2c.pca9685"),
    "bridge": ("sink", "gimbalkit.devices.bridge.servos"),
}
ROLES = ("source", "sink")


@dataclass(frozen=True)
class Scheme:
    """How one URI scheme becomes a device.

    Attributes
    ----------
    name : str
        The scheme, e.g. ``"pca9685"``.
    role : str
        ``"source"`` (yields :class:`~gimbalkit.devices.sample.Sample`) or ``"sink"``
        (a :class:`~gimbalkit.devices.sink.JointSink`).
    factory : callable
        Builds the unopened device from typed keyword arguments.
    target : callable
        ``target(text) -> dict`` of keywords read from the URI's TARGET; raises
        ValueError (or ConfigError) saying what a target looks like.
    params : mapping or callable
        Query key -> :class:`~gimbalkit.devices.uri.Param`; or a callable taking the
        target's keywords and returning them (parameters that depend on the target, such
        as an I2C chip's).
    inject : tuple of str
        Keywords of run-time dependencies the factory also takes (an SMBus, a clock, the
        open bridge source), passed by :func:`build` only to schemes that name them.
    """

    name: str
    role: str
    factory: Callable[..., Any]
    target: Callable[[str], dict]
    params: Mapping[str, Param] | Callable[[dict], Mapping[str, Param]] = field(default_factory=dict)
    inject: tuple[str, ...] = ()

    def params_for(self, target_kwargs: dict) -> Mapping[str, Param]:
        """The query parameters this scheme accepts for a target."""
        return self.params(target_kwargs) if callable(self.params) else self.params


@dataclass(frozen=True)
class DeviceSpec:
    """A device as configured: its scheme and the factory's typed keyword arguments.

    Attributes
    ----------
    scheme : str
    kwargs : dict
        Keyword arguments of the scheme's factory (SI units: radians, seconds, Hz).
    uri : str
        The URI it was read from (for messages; ``""`` when built from values).
    """

    scheme: str
    kwargs: dict = field(default_factory=dict)
    uri: str = ""

    def describe(self) -> str:
        """The URI; for a spec built from values, ``scheme:`` and its keywords."""
        if self.uri:
            return self.uri
        return f"{self.scheme}:" + "&".join(f"{k}={v}" for k, v in self.kwargs.items())


_SCHEMES: dict[str, Scheme] = {}


def register_scheme(scheme: Scheme) -> None:
    """Register (or replace) the opener of ``scheme.name:`` URIs."""
    if scheme.role not in ROLES:
        raise ValueError(f"scheme {scheme.name!r}: role must be one of {ROLES}")
    _SCHEMES[scheme.name.lower()] = scheme


def schemes(role: str | None = None) -> list[str]:
    """Known scheme names (built-in ones first, in their order), optionally of one role."""
    names = list(_BUILTIN) + [n for n in _SCHEMES if n not in _BUILTIN]
    return [n for n in names if role is None or _role_of(n) == role]


def _role_of(name: str) -> str:
    return _BUILTIN[name][0] if name in _BUILTIN else _SCHEMES[name].role


def scheme(name: str, role: str | None = None) -> Scheme:
    """The registered :class:`Scheme` called ``name`` (importing its module on first use).

    Raises
    ------
    ConfigError
        Unknown scheme (listing the known ones of ``role``), or one of the other role.
    """
    name = name.lower()
    if name not in _SCHEMES and name in _BUILTIN:
        importlib.import_module(_BUILTIN[name][1])
    found = _SCHEMES.get(name)
    noun = {"source": "source", "sink": "servo sink", None: "device"}[role]
    if found is None:
        raise ConfigError(f"unknown {noun} scheme {name!r}; allowed: {', '.join(schemes(role))}")
    if role is not None and found.role != role:
        other = "a sample source" if found.role == "source" else "a servo sink"
        raise ConfigError(f"{name!r} names {other}, not a {noun}; allowed: {', '.join(schemes(role))}")
    return found


def resolve(uri: str, role: str | None = None) -> DeviceSpec:
    """Parse ``uri`` once into a :class:`DeviceSpec` with typed keyword arguments.

    Parameters
    ----------
    uri : str
        ``SCHEME:TARGET[?key=value&...]``.
    role : str, optional
        ``"source"`` or ``"sink"``: reject schemes of the other role.

    Raises
    ------
    ConfigError
        Naming the URI and what is wrong: scheme, target, an unknown key or a bad value.
    """
    parsed = DeviceURI.parse(uri)
    try:
        found = scheme(parsed.scheme, role)
    except ConfigError as exc:
        raise ConfigError(f"{uri!r}: {exc}") from None
    try:
        kwargs = dict(found.target(parsed.target))
    except ValueError as exc:
        raise ConfigError(f"{found.name} URI {uri!r}: {exc}") from None
    kwargs.update(typed_kwargs(parsed, found.params_for(kwargs)))
    return DeviceSpec(found.name, kwargs, uri)


def build(spec: DeviceSpec, role: str | None = None, **deps) -> Any:
    """Build the (unopened) device of ``spec``.

    Parameters
    ----------
    spec : DeviceSpec
    role : str, optional
        Expected role of the scheme.
    **deps
        Run-time dependencies and defaults (``bus``, ``source``, ``clock``, ``limits``,
        ``names``, ...). Each is passed only when the scheme names it in
        :attr:`Scheme.inject`, is not None and the spec does not set it already (the spec
        wins); the others are ignored, so one call serves every scheme.

    Raises
    ------
    ConfigError
        The factory rejected the values (its message, after the URI).
    """
    found = scheme(spec.scheme, role)
    return _call(
        found,
        spec,
        {k: v for k, v in deps.items() if k in found.inject and v is not None and k not in spec.kwargs},
    )


def _call(found: Scheme, spec: DeviceSpec, extra: dict) -> Any:
    clash = sorted(set(extra) & set(spec.kwargs))
    if clash:
        raise ConfigError(f"{spec.describe()!r}: {', '.join(clash)} given both in the URI and as an argument")
    try:
        return found.factory(**spec.kwargs, **extra)
    except ValueError as exc:
        raise ConfigError(f"{found.name} URI {spec.describe()!r}: {exc}") from None


def _open(uri: str, role: str, extra: dict) -> Any:
    spec = resolve(uri, role)
    return _call(scheme(spec.scheme, role), spec, extra)


def open_source(uri: str, **extra) -> Any:
    """Build the (unopened) sample source a URI names; use it as a context manager.

    Parameters
    ----------
    uri : str
        e.g. ``serial:/dev/ttyUSB0?baud=1000000``, ``i2c:1/mpu6050@0x68``,
        ``wit:/dev/ttyUSB0``, ``log:run.mcap``.
    **extra
        Further factory keywords, e.g. ``bus=FakeSMBus()``, ``clock=...`` for ``i2c:``.

    Raises
    ------
    ConfigError
        Naming the URI and what is wrong.
    """
    return _open(uri, "source", extra)


def open_sink(uri: str, **extra) -> Any:
    """Build the (unopened) servo :class:`~gimbalkit.devices.sink.JointSink` a URI names.

    Parameters
    ----------
    uri : str
        e.g. ``dynamixel:/dev/ttyUSB0?ids=1,2``, ``pca9685:1@0x40?channels=0,1``,
        ``bridge:`` (the bridge board's PWM outputs; pass ``source=`` its open source).
    **extra
        Further factory keywords: ``limits=``, ``names=``, ``bus=``, ``source=``.

    Raises
    ------
    ConfigError
        Naming the URI and what is wrong.
    """
    return _open(uri, "sink", extra)


__all__ = [
    "DeviceSpec",
    "ROLES",
    "Scheme",
    "build",
    "open_sink",
    "open_source",
    "register_scheme",
    "resolve",
    "scheme",
    "schemes",
]
