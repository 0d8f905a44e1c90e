"""How the ``gimbalkit`` command reports a failure: one or two lines and an exit code.

The library says what went wrong with a :class:`~gimbalkit.errors.GimbalkitError` whose
message names the key, port, bus or file; a transport that fails below it raises the
platform's :class:`OSError` (no ``/dev/i2c-1``, a serial port without permission). Both
are turned here into ``gimbalkit COMMAND: what failed`` and, when one is known, a
``  fix: ...`` line. Anything else is a bug in gimbalkit and keeps its traceback.

Exit codes: :data:`EXIT_USAGE` (2) for a bad argument or config, :data:`EXIT_RUNTIME` (1)
for a device, protocol or log failure at run time, :data:`EXIT_INTERRUPTED` (130) for
Ctrl-C (128 + SIGINT, what a shell reports).
"""

from __future__ import annotations

import errno
import re
from dataclasses import dataclass

from gimbalkit.errors import ConfigError, GimbalkitError

EXIT_OK = 0
EXIT_RUNTIME = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class UsageError(ConfigError):
    """A command-line argument is invalid; the message names the option and the value."""


@dataclass(frozen=True)
class Failure:
    """A failure as the command prints it.

    Attributes
    ----------
    message : str
        What failed and where (the library's message).
    fix : str
        The likely fix, or ``""`` when none is known.
    code : int
        The process exit code.
    """

    message: str
    fix: str
    code: int

    def lines(self, command: str) -> list[str]:
        """The one or two lines printed on stderr for ``gimbalkit COMMAND``."""
        out = [f"{command}: {self.message}"]
        if self.fix:
            out.append(f"  fix: {self.fix}")
        return out


def _device_fix(text: str, exc: BaseException) -> str:
    """The likely fix of a device failure, from the path it names."""
    i2c = re.search(r"/dev/i2c-(\d+)", text)
    permission = isinstance(exc, PermissionError) or getattr(exc, "errno", None) == errno.EACCES
    permission = permission or "Permission denied" in text
    if i2c:
        if permission:
            return "add yourself to the i2c group (sudo usermod -aG i2c $USER, then log in again)"
        return (
            f"no I2C bus {i2c.group(1)} here: load the driver (sudo modprobe i2c-dev), enable I2C "
            "(raspi-config on a Raspberry Pi) and check the bus number with ls /dev/i2c-*"
        )
    if "no INFO frame" in text:
        return (
            "the device sends no bridge frames: a WitMotion IMU needs wit:PORT, a bridge board "
            "the right baud (gimbalkit record --source serial:PORT --duration 1 names the protocol it sees)"
        )
    serial = re.search(r"(/dev/tty[A-Za-z]*\d*|/dev/serial/\S+|/dev/pts/\d+)", text)
    if serial or "serial port" in text:
        if permission:
            return "add yourself to the dialout group (sudo usermod -aG dialout $USER, then log in again)"
        if "busy" in text.lower() or getattr(exc, "errno", None) == errno.EBUSY:
            return "another program holds the port; close it (fuser -v PORT shows which)"
        return "check the cable and the port name (ls /dev/ttyUSB* /dev/ttyACM* /dev/serial/by-id/)"
    return ""


def describe(exc: BaseException) -> Failure | None:
    """The :class:`Failure` a known error becomes, or None for a bug (keep its traceback).

    Parameters
    ----------
    exc : BaseException
        What the command raised.

    Returns
    -------
    Failure or None
        ConfigError (and :class:`UsageError`) -> exit 2; other GimbalkitError and
        OSError (a device or file the system refused) -> exit 1.
    """
    if isinstance(exc, ConfigError):
        text = str(exc)
        fix = getattr(exc, "fix", "")
        if not fix and ".toml" in text:
            fix = "correct the key named above; gimbalkit config check FILE lists every problem at once"
        return Failure(text, fix, EXIT_USAGE)
    if isinstance(exc, GimbalkitError):
        text = str(exc)
        return Failure(text, getattr(exc, "fix", "") or _device_fix(text, exc), EXIT_RUNTIME)
    if isinstance(exc, OSError):
        where = exc.filename if getattr(exc, "filename", None) else ""
        reason = exc.strerror or str(exc)
        text = f"cannot open {where}: {reason}" if where else str(exc)
        fix = _device_fix(f"{text} {exc}", exc)
        if not fix and isinstance(exc, FileNotFoundError) and where:
            fix = "check the path (the folder must exist)"
        elif not fix and isinstance(exc, PermissionError) and where:
            fix = "check the file's permissions"
        return Failure(text, fix, EXIT_RUNTIME)
    return None


__all__ = [
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_RUNTIME",
    "EXIT_USAGE",
    "Failure",
    "UsageError",
    "describe",
]
