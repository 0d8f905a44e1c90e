"""The loop's live status line on a terminal (or one line per status on a pipe)."""

from __future__ import annotations

import sys


class StatusPrinter:
    """Prints the loop's status line: in place on a terminal (``live``), else every line.

    Parameters
    ----------
    stream : file-like, optional
        Where to write (default ``sys.stderr``).
    live : bool
        Rewrite one line in place when ``stream`` is a terminal.
    """

    def __init__(self, stream=None, live: bool = True):
        self.stream = stream or sys.stderr
        self.live = live and getattr(self.stream, "isatty", lambda: False)()
        self.lines = 0

    def __call__(self, line: str) -> None:
        self.lines += 1
        if self.live:
            self.stream.write("\r\x1b[2K" + line)
        else:
            self.stream.write(line + "\n")
        self.stream.flush()

    def finish(self) -> None:
        """End the in-place line."""
        if self.live and self.lines:
            self.stream.write("\n")
            self.stream.flush()
            self.lines = 0


__all__ = ["StatusPrinter"]
