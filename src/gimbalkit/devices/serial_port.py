"""A sample source reading a byte stream from a serial port (pyserial), with reconnect.

:class:`SerialStreamSource` holds what every serial IMU source does the same way,
whatever its wire format:

* **read**: :meth:`~SerialStreamSource.read` returns the samples decoded so far, waiting
  up to ``timeout`` for at least one (0 polls the port once without blocking, None waits
  indefinitely, also through a vanished port);
* **pump**: wait on the port's file descriptor (``select``), read every byte waiting, and
  hand them with their host arrival time to the subclass's decoder;
* **faults**: a serial exception (pyserial's ``SerialException`` is an ``OSError``, as is
  the ``EIO`` a vanished USB adapter or a closed pty gives) counts in
  ``counters.bus_errors`` and drops the port; it is raised when ``reconnect`` is off;
* **reconnect**: a dropped port is reopened at most every ``reconnect_interval`` s
  (``counters.reconnects`` + 1 each time it comes back).

A subclass decodes (``_on_bytes``), brings its device up (``_connect``, ``_on_open``,
``_on_reconnect``) and names its errors (``ERROR``, ``DEVICE``).
"""

from __future__ import annotations

import select
import time
from abc import abstractmethod
from collections.abc import Callable

from gimbalkit.devices.sample import Sample
from gimbalkit.devices.source import Source


def open_serial_port(port: str, baud: int, write_timeout: float | None = None):
    """Open ``port`` with pyserial for non-blocking reads.

    Parameters
    ----------
    port : str
        Serial device path.
    baud : int
        UART baud rate.
    write_timeout : float or None
        Seconds a write may block before pyserial raises; None blocks.

    Returns
    -------
    serial.Serial
        Open, with ``timeout=0`` (``read`` returns what is there at once).
    """
    import serial  # pyserial; imported here so the codecs work without it

    return serial.Serial(port, baud, timeout=0, write_timeout=write_timeout)


def port_target(scheme: str, example: str) -> Callable[[str], dict]:
    """The TARGET reader of a ``SCHEME:PORT`` URI: ``{"port": PORT}``.

    Parameters
    ----------
    scheme : str
        Scheme named in the error message, e.g. ``"serial"``.
    example : str
        Query of the example URI shown when the port is missing, e.g. ``"baud=115200"``.
    """

    def read_port(target: str) -> dict:
        if not target:
            raise ValueError(f"URI needs a port, e.g. {scheme}:/dev/ttyUSB0?{example}")
        return {"port": target}

    return read_port


class SerialStreamSource(Source):
    """Base of the sources that decode a stream of bytes from a serial port.

    Parameters
    ----------
    port : str
        Serial device path (``/dev/ttyUSB0``, ``/dev/serial/by-id/...``, a pty).
    baud : int
        UART baud rate.
    reconnect : bool
        Retry a vanished port (True) or raise ``ERROR`` (False).
    reconnect_interval : float
        Seconds between attempts to reopen a vanished port.
    serial_factory : callable or None
        ``factory(port, baud)`` returning an open pyserial-like object with ``timeout=0``
        (``read``, ``write``, ``in_waiting``, ``reset_input_buffer``, ``fileno``,
        ``close``); default :func:`open_serial_port`.
    clock : callable
        Host clock in seconds; sample arrival times and the timeouts use it.
    """

    #: Exception type raised for a port that cannot be opened, is lost, or is not open.
    ERROR: type[Exception] = OSError
    #: Device name put before "serial port" / "source" in error messages ("" for none).
    DEVICE = ""
    #: ``write_timeout`` of the default port, s (None: writes may block).
    WRITE_TIMEOUT_S: float | None = None
    #: After a lost port, retry it at the next pump (True), or only once
    #: ``reconnect_interval`` has passed since the last reconnect attempt (False).
    RECONNECT_AT_ONCE = True

    def __init__(
        self,
        port: str,
        baud: int,
        *,
        reconnect: bool,
        reconnect_interval: float,
        serial_factory: Callable | None,
        clock: Callable[[], float],
    ) -> None:
        super().__init__()
        self.port = port
        self.baud = int(baud)
        self.reconnect = reconnect
        self.reconnect_interval = reconnect_interval
        self._factory = serial_factory or self._default_serial_factory
        self._clock = clock
        self._ser = None
        self._opened = False
        self._pending: list[Sample] = []
        self._next_reconnect = 0.0

    def _default_serial_factory(self, port: str, baud: int):
        return open_serial_port(port, baud, write_timeout=self.WRITE_TIMEOUT_S)

    def _named(self, noun: str) -> str:
        return f"{self.DEVICE} {noun}" if self.DEVICE else noun

    # ------------------------------------------------------------------ hooks

    @abstractmethod
    def _connect(self) -> None:
        """Open the port through ``self._factory``, set ``self._ser`` and reset decoding."""

    @abstractmethod
    def _on_bytes(self, data: bytes, host_t: float) -> None:
        """Decode ``data`` (read at host time ``host_t``, s) into ``self._pending``."""

    def _on_open(self) -> None:
        """Bring the device up after the port opened (the source closes if this raises)."""

    def _on_reconnect(self) -> None:
        """Called after a vanished port was reopened (and counted)."""

    # ------------------------------------------------------------------ lifecycle

    def open(self) -> SerialStreamSource:
        """Open the port and bring the device up; returns ``self``.

        Raises
        ------
        ERROR
            The port cannot be opened (the message names the port and baud rate); what
            the subclass's device start-up raises passes through, after closing.
        """
        if self._opened:
            return self
        try:
            self._connect()
        except Exception as exc:
            raise self.ERROR(
                f"cannot open {self._named('serial port')} {self.port!r} at {self.baud} baud: {exc}"
            ) from exc
        self._opened = True
        try:
            self._on_open()
        except BaseException:
            self.close()
            raise
        return self

    def close(self) -> None:
        """Close the port. Safe to call twice."""
        self._opened = False
        self._drop_port()

    def _drop_port(self) -> None:
        ser, self._ser = self._ser, None
        if ser is not None:
            try:
                ser.close()
            except Exception:
                pass

    # ------------------------------------------------------------------ reading

    def read(self, timeout: float | None = None) -> list[Sample]:
        """Samples received so far, oldest first (see :meth:`Source.read`).

        Parameters
        ----------
        timeout : float or None
            Seconds to wait for at least one sample; 0 polls; None waits indefinitely
            (also through a vanished port, until it comes back).

        Returns
        -------
        list of Sample
            Possibly empty on timeout.
        """
        if not self._opened:
            raise self.ERROR(f"{self.port}: read() on a {self._named('source')} that is not open")
        deadline = None if timeout is None else self._clock() + timeout
        while True:
            if self._pending:
                out, self._pending = self._pending, []
                return out
            now = self._clock()
            if deadline is not None and now >= deadline:
                if timeout == 0:
                    self._pump(0.0)
                    out, self._pending = self._pending, []
                    return out
                return []
            self._pump(1.0 if deadline is None else deadline - now)

    def _pump(self, wait: float) -> None:
        """Wait up to ``wait`` s for bytes, then decode everything available."""
        wait = max(0.0, wait)
        if self._ser is None:
            self._try_reconnect(wait)
            return
        ser = self._ser
        try:
            if not ser.in_waiting and wait > 0:
                select.select([ser.fileno()], [], [], wait)
            n = ser.in_waiting
            data = ser.read(n if n else 1)
        except Exception as exc:  # pyserial raises SerialException (an OSError) or OSError
            self._lost_port(exc)
            return
        if data:
            self._on_bytes(data, self._clock())

    def _lost_port(self, exc: Exception) -> None:
        self.counters.bus_errors += 1
        self._drop_port()
        if not self.reconnect:
            raise self.ERROR(f"{self.port}: {self._named('serial port')} lost: {exc}") from exc
        if self.RECONNECT_AT_ONCE:
            self._next_reconnect = self._clock()

    def _try_reconnect(self, wait: float) -> None:
        now = self._clock()
        if now < self._next_reconnect:
            time.sleep(min(wait, self._next_reconnect - now))
            return
        self._next_reconnect = now + self.reconnect_interval
        try:
            self._connect()
        except Exception:
            time.sleep(min(wait, self.reconnect_interval))
            return
        self.counters.reconnects += 1
        self._on_reconnect()
