"""The one interface every sample source implements.

A source yields :class:`~gimbalkit.devices.sample.Sample` objects in SI units in the sensor
frame. Serial, I2C and log sources all look the same to the control loop and the CLI;
:func:`gimbalkit.devices.open_source` builds one from its URI.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass, field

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
    def open(self) -> Source:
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

    def __enter__(self) -> Source:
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


class SourceWrapper(Source):
    """Base class of a source that wraps another (calibration, taps).

    ``info``, ``counters`` and every attribute the wrapper does not define are the wrapped
    source's (``Source.__init__`` is not called), so a wrapper is transparent to code that
    reaches for a driver's own attributes (``driver``, ``set_servos``, ...). Subclasses
    implement :meth:`read`; :meth:`open` and :meth:`close` pass through.

    Parameters
    ----------
    inner : Source
        The wrapped source (opened or not).
    """

    def __init__(self, inner: Source) -> None:
        self.inner = inner

    @property
    def info(self) -> SourceInfo:  # type: ignore[override]
        return self.inner.info

    @property
    def counters(self) -> SourceCounters:  # type: ignore[override]
        return self.inner.counters

    def __getattr__(self, name):
        if name == "inner":  # not yet set (a half-built or unpickled wrapper): do not recurse
            raise AttributeError(name)
        return getattr(self.inner, name)

    def open(self) -> SourceWrapper:
        """Open the wrapped source; returns ``self``."""
        self.inner.open()
        return self

    def close(self) -> None:
        """Close the wrapped source."""
        self.inner.close()


__all__ = ["Source", "SourceCounters", "SourceInfo", "SourceWrapper"]
