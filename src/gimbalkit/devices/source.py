"""The one interface every sample source implements, and sources named by URI.

A source yields :class:`~gimbalkit.devices.sample.Sample` objects in SI units in the sensor
frame. Serial, I2C and log sources all look the same to the control loop and the CLI:

>>> from gimbalkit.devices.source import open_source
>>> with open_source("serial:/dev/ttyUSB0?baud=1000000") as src:   # doctest: +SKIP
...     for sample in src:
...         print(sample.t, sample.gyr)

URIs are ``SCHEME:TARGET[?key=value&...]``; each scheme is registered with
:func:`register_scheme` by the module that implements it.
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Iterator
from urllib.parse import parse_qsl

from gimbalkit.devices.sample import Sample


@dataclass
class SourceInfo:
    """What a source knows about its device.

    Attributes
    ----------
    chip : str
        Sensor name, e.g. ``"MPU-6050"``; ``"unknown"`` until the device reports it.
    rate_hz : float
        Nominal sample rate, Hz (0 when unknown).
    ranges : dict
        Full-scale ranges in SI units, e.g. ``{"gyr": 34.9, "acc": 78.5, "mag": 4900.0}``
        (rad/s, m/s², µT).
    extra : dict
        Anything else the device reports (firmware version, serial number, ...).
    """

    chip: str = "unknown"
    rate_hz: float = 0.0
    ranges: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)


@dataclass
class SourceCounters:
    """Running counts a source keeps; never reset while the source is open.

    Attributes
    ----------
    frames : int
        Good frames / samples received.
    dropped : int
        Samples known lost (sequence gaps, FIFO overflow).
    crc_errors : int
        Frames rejected by a checksum or framing check.
    bus_errors : int
        Transport errors (I2C OSError, serial read errors).
    reconnects : int
        Times the transport was reopened after it vanished.
    """

    frames: int = 0
    dropped: int = 0
    crc_errors: int = 0
    bus_errors: int = 0
    reconnects: int = 0


class Source(ABC):
    """Base class of every sample source.

    Subclasses implement :meth:`open`, :meth:`close` and :meth:`read`. Iterating a source
    blocks for each next sample and stops when the source is exhausted (end of a log) or
    closed.
    """

    def __init__(self) -> None:
        self.info = SourceInfo()
        self.counters = SourceCounters()

    @abstractmethod
    def open(self) -> "Source":
        """Open the transport and bring the device up; returns ``self``."""

    @abstractmethod
    def close(self) -> None:
        """Release the transport. Safe to call twice."""

    @abstractmethod
    def read(self, timeout: float | None = None) -> list[Sample]:
        """Return the samples that have arrived, oldest first.

        Parameters
        ----------
        timeout : float or None
            Seconds to wait for at least one sample; 0 polls without blocking, None
            waits indefinitely.

        Returns
        -------
        list of Sample
            Possibly empty on timeout. Raises :class:`EOFError` once a finite source
            (a log) is exhausted.
        """

    def __enter__(self) -> "Source":
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def __iter__(self) -> Iterator[Sample]:
        while True:
            try:
                batch = self.read(timeout=None)
            except EOFError:
                return
            yield from batch


@dataclass(frozen=True)
class SourceURI:
    """A parsed source URI: ``scheme:target?key=value&...``."""

    scheme: str
    target: str
    params: dict

    @classmethod
    def parse(cls, uri: str) -> "SourceURI":
        """Split ``uri``; ValueError names the URI and what is missing."""
        if not isinstance(uri, str) or ":" not in uri:
            raise ValueError(f"source URI {uri!r} must look like SCHEME:TARGET[?key=value], "
                             f"with SCHEME one of {', '.join(schemes())}")
        scheme, rest = uri.split(":", 1)
        target, _, query = rest.partition("?")
        params = dict(parse_qsl(query, keep_blank_values=True, strict_parsing=False))
        return cls(scheme.lower(), target, params)


#: scheme -> "module:callable"; the callable takes a SourceURI and returns an unopened Source.
_SCHEMES: dict[str, str] = {}


def register_scheme(scheme: str, factory: str) -> None:
    """Register ``factory`` (``"module:callable"``) as the opener of ``scheme:`` URIs."""
    _SCHEMES[scheme.lower()] = factory


def schemes() -> list[str]:
    """The URI schemes that :func:`open_source` knows, sorted."""
    return sorted(_SCHEMES)


def open_source(uri: str) -> Source:
    """Build the (unopened) source a URI names; use it as a context manager.

    Parameters
    ----------
    uri : str
        e.g. ``serial:/dev/ttyUSB0?baud=1000000``, ``i2c:1/mpu6050@0x68``,
        ``wit:/dev/ttyUSB0``, ``log:run.mcap``.
    """
    parsed = SourceURI.parse(uri)
    try:
        target = _SCHEMES[parsed.scheme]
    except KeyError:
        raise ValueError(f"source URI {uri!r}: unknown scheme {parsed.scheme!r}; "
                         f"known: {', '.join(schemes())}") from None
    module, func = target.split(":")
    return getattr(importlib.import_module(module), func)(parsed)


# Built-in schemes; each module implements its opener. (Filled in by the modules' authors.)
register_scheme("log", "gimbalkit.logs.log_source:open_log")
register_scheme("serial", "gimbalkit.devices.bridge.source:open_uri")
register_scheme("wit", "gimbalkit.devices.witmotion:open_uri")
register_scheme("i2c", "gimbalkit.devices.i2c.source:open_uri")
