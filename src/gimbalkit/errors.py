"""The library's one error base and its families.

Every exception the library raises on purpose is a :class:`GimbalkitError`, so a caller
(the CLI, a rig's loop, a user's program) can tell "gimbalkit said no, with a message"
from a bug. The families say where the problem lies; concrete classes keep the built-in
base that callers already rely on (``ValueError`` for bad input, ``OSError`` for a bus,
``TimeoutError`` for a device that does not answer) as a second base.

>>> from gimbalkit.errors import GimbalkitError, ConfigError
>>> issubclass(ConfigError, GimbalkitError) and issubclass(ConfigError, ValueError)
True
"""

from __future__ import annotations

__all__ = ["ConfigError", "DeviceError", "GimbalkitError", "LogError", "ProtocolError"]


class GimbalkitError(Exception):
    """Base of every exception the library raises on purpose; the message says what and where."""


class ConfigError(GimbalkitError, ValueError):
    """A rig config, URI or argument is invalid; the message names the key and the value."""


class DeviceError(GimbalkitError):
    """A device or its transport failed or misbehaved; the message names the port or bus."""


class ProtocolError(GimbalkitError, ValueError):
    """Bytes from a device that break its protocol (framing, checksum, layout)."""


class LogError(GimbalkitError, ValueError):
    """A log file cannot be read or written; the message names the file and what is wrong."""
