"""The terminal as a manual input: arrow keys and letters read from a tty in cbreak mode.

:class:`KeyboardReader` puts the terminal in cbreak mode (no line buffering, no echo;
signals stay on, so Ctrl-C still interrupts the run), reads keys in its own thread and
posts their commands to a :class:`~gimbalkit.control.manual_input.pilot.ManualPilot`.
Closing it (also at interpreter exit, after Ctrl-C, and on SIGTERM, which then goes on to
end the process as it would have) puts the terminal's settings back as they were. The
decoding and the bindings are in :mod:`~gimbalkit.control.manual_input.keys`.
"""

from __future__ import annotations

import atexit
import os
import select
import signal
import sys
import termios
import threading
from typing import Any

from gimbalkit.config import ManualSpec
from gimbalkit.control.manual_input.actions import Command
from gimbalkit.control.manual_input.keys import KEY_HELP, KeyboardMap, KeyDecoder
from gimbalkit.errors import DeviceError

#: s the reader thread waits in select() before it checks whether to stop.
_POLL = 0.05


class KeyboardReader:
    """Reads keys from a terminal and posts their commands.

    Parameters
    ----------
    post : callable(Command)
        Where commands go (:meth:`ManualPilot.post`).
    spec : ManualSpec
        The key rate and the most it may be raised to.
    fd : int, optional
        The terminal's file descriptor (default: standard input's).
    help_stream : file-like, optional
        Where the one-line key help is printed on :meth:`open` (default ``sys.stderr``;
        None prints nothing).

    Raises
    ------
    DeviceError
        On :meth:`open`, when ``fd`` is not a terminal.
    """

    name = "keyboard"

    def __init__(self, post, spec: ManualSpec | None = None, fd: int | None = None, help_stream=sys.stderr):
        spec = spec or ManualSpec()
        self.post = post
        self.fd = sys.stdin.fileno() if fd is None else int(fd)
        self.keys = KeyboardMap(spec.key_rate, spec.max_rate)
        self.decoder = KeyDecoder()
        self.help_stream = help_stream
        self.ignored = 0
        self._saved: list | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._old_sigterm: Any = None

    def open(self) -> KeyboardReader:
        """Put the terminal in cbreak mode and start reading; returns ``self``."""
        if not os.isatty(self.fd):
            raise DeviceError(
                "--manual keyboard: standard input is not a terminal; run it in a terminal "
                "(or use --manual gamepad)"
            )
        self._saved = termios.tcgetattr(self.fd)
        mode = termios.tcgetattr(self.fd)
        # cbreak as tty.setcbreak makes it, and no echo: keys arrive one by one, unseen;
        # ISIG stays set so Ctrl-C is still SIGINT (POSIX termios, "Local Modes").
        mode[3] &= ~(termios.ICANON | termios.ECHO)
        mode[6][termios.VMIN] = 1
        mode[6][termios.VTIME] = 0
        termios.tcsetattr(self.fd, termios.TCSANOW, mode)
        atexit.register(self.restore)
        if threading.current_thread() is threading.main_thread() and (
            signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
        ):
            # SIGTERM would end the process without atexit: restore the terminal first.
            self._old_sigterm = signal.signal(signal.SIGTERM, self._on_sigterm)
        if self.help_stream is not None:
            self.help_stream.write(KEY_HELP + "\n")
            self.help_stream.flush()
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="manual-keyboard", daemon=True)
        self._thread.start()
        return self

    def feed(self, data: bytes) -> None:
        """Decode bytes read from the terminal and post their commands (the read path)."""
        for key in self.decoder.feed(data):
            cmd = self.keys.command(key)
            if cmd is None:
                self.ignored += 1
            else:
                self.post(cmd)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self.fd], [], [], _POLL)
                if not ready:
                    continue
                data = os.read(self.fd, 64)
            except OSError as exc:
                self.post(Command("lost", detail=f"terminal read failed: {exc.strerror or exc}"))
                return
            if not data:
                self.post(Command("lost", detail="terminal closed"))
                return
            self.feed(data)

    def _on_sigterm(self, signum, frame) -> None:
        self.restore()
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)  # and end as SIGTERM ends a process

    def restore(self) -> None:
        """Put the terminal's settings back as :meth:`open` found them (idempotent)."""
        saved, self._saved = self._saved, None
        if saved is not None:
            try:
                termios.tcsetattr(self.fd, termios.TCSADRAIN, saved)
            except termios.error:
                pass  # the terminal is gone: nothing to restore
            atexit.unregister(self.restore)

    def close(self) -> None:
        """Stop reading and restore the terminal (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None
        self.restore()
        old, self._old_sigterm = self._old_sigterm, None
        if old is not None and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGTERM, old)

    def __enter__(self) -> KeyboardReader:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["KeyboardReader"]
