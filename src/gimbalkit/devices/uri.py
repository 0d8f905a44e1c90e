"""The one parser of device URIs, ``SCHEME:TARGET[?key=value&...]``, and its typed values.

A URI is split once (:meth:`DeviceURI.parse`); its query values are then converted, key
by key, by the :class:`Param` each scheme declares, into the typed keyword arguments of
the scheme's factory (see :mod:`gimbalkit.devices.registry`). Degrees stop here: a
parameter such as ``range_deg`` converts to radians and fills a radian keyword.

>>> from gimbalkit.devices.uri import DeviceURI, Param, integer, typed_kwargs
>>> uri = DeviceURI.parse("serial:/dev/ttyUSB0?baud=115200")
>>> uri.scheme, uri.target, typed_kwargs(uri, {"baud": Param(integer)})
('serial', '/dev/ttyUSB0', {'baud': 115200})
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import parse_qsl

from gimbalkit.errors import ConfigError


@dataclass(frozen=True)
class DeviceURI:
    """A device URI split into its parts (values still text).

    Attributes
    ----------
    scheme : str
        Lower-cased scheme, e.g. ``"dynamixel"``.
    target : str
        What follows the colon up to ``?``: a port, ``BUS/CHIP@ADDR``, a file.
    params : dict
        Query key -> value text, in the order given.
    text : str
        The URI as written (for messages).
    """

    scheme: str
    target: str
    params: dict = field(default_factory=dict)
    text: str = ""

    @classmethod
    def parse(cls, uri: str) -> DeviceURI:
        """Split ``uri``; ConfigError when it has no ``SCHEME:`` or repeats a key."""
        if not isinstance(uri, str) or ":" not in uri:
            raise ConfigError(f"device URI {uri!r} must look like SCHEME:TARGET[?key=value]")
        scheme, rest = uri.split(":", 1)
        target, _, query = rest.partition("?")
        params: dict[str, str] = {}
        for key, value in parse_qsl(query, keep_blank_values=True):
            if key in params:
                raise ConfigError(f"{uri!r}: parameter {key!r} is given twice")
            params[key] = value
        return cls(scheme.strip().lower(), target, params, uri)


@dataclass(frozen=True)
class Param:
    """One query key of a scheme: how its text converts, and which keyword it fills.

    Attributes
    ----------
    convert : callable
        ``convert(text) -> value``; raises ValueError whose message says what is expected.
    kwarg : str or None
        Factory keyword the value fills (default: the query key itself).
    """

    convert: Callable[[str], Any]
    kwarg: str | None = None


def typed_kwargs(uri: DeviceURI, params: Mapping[str, Param]) -> dict[str, Any]:
    """The query of ``uri`` as typed factory keywords, by the declared ``params``.

    Raises
    ------
    ConfigError
        An unknown key (the message names it, the URI and the known keys), or a value its
        parameter cannot convert (naming the key, the value and what is expected).
    """
    out: dict[str, Any] = {}
    for key, text in uri.params.items():
        try:
            param = params[key]
        except KeyError:
            raise ConfigError(
                f"{uri.scheme} URI {uri.text!r}: unknown parameter {key!r}; "
                f"known: {', '.join(sorted(params)) or 'none'}"
            ) from None
        try:
            value = param.convert(text)
        except ValueError as exc:
            raise ConfigError(
                f"{uri.scheme} URI {uri.text!r}: parameter {key}={text!r} is not valid: {exc}"
            ) from None
        out[param.kwarg or key] = value
    return out


# ------------------------------------------------------------------ converters ---


def integer(text: str) -> int:
    """An integer, decimal or with a ``0x`` / ``0o`` / ``0b`` prefix."""
    try:
        return int(text.strip(), 0)
    except ValueError:
        raise ValueError("expected an integer") from None


def number(text: str) -> float:
    """A finite real number."""
    try:
        value = float(text)
    except ValueError:
        raise ValueError("expected a number") from None
    if not math.isfinite(value):
        raise ValueError("expected a finite number")
    return value


def degrees(text: str) -> float:
    """A number of degrees, returned in radians."""
    return math.radians(number(text))


def flag(text: str) -> bool:
    """A yes/no value: 1/0, true/false, yes/no or on/off (any case)."""
    low = text.strip().lower()
    if low in ("1", "true", "yes", "on"):
        return True
    if low in ("0", "false", "no", "off"):
        return False
    raise ValueError("expected 1/0, true/false, yes/no or on/off")


def word(text: str) -> str:
    """A non-empty text value."""
    if not text:
        raise ValueError("expected a value")
    return text


def listed(convert: Callable[[str], Any]) -> Callable[[str], tuple]:
    """A converter of comma-separated values, each by ``convert``, to a tuple."""

    def convert_list(text: str) -> tuple:
        items = [item.strip() for item in text.split(",")]
        if not all(items):
            raise ValueError("expected comma-separated values")
        return tuple(convert(item) for item in items)

    return convert_list


def degree_range(text: str) -> tuple[float, float]:
    """``LOW:HIGH`` in degrees, returned as (lower, upper) radians."""
    lo, sep, hi = text.partition(":")
    if not sep:
        raise ValueError(f"limits look like LOW:HIGH in degrees, got {text!r}")
    return degrees(lo), degrees(hi)


def per_item(value, n: int, key: str) -> list:
    """``value`` (one value, or a sequence of 1 or ``n``) as a list of ``n`` values.

    Raises
    ------
    ConfigError
        A sequence of another length, naming ``key``.
    """
    if isinstance(value, (list, tuple)):
        items = list(value)
        if len(items) == 1:
            items = items * n
        if len(items) != n:
            raise ConfigError(f"{key} has {len(items)} values for {n} channels (give 1 or {n})")
        return items
    return [value] * n


__all__ = [
    "DeviceURI",
    "Param",
    "degree_range",
    "degrees",
    "flag",
    "integer",
    "listed",
    "number",
    "per_item",
    "typed_kwargs",
    "word",
]
