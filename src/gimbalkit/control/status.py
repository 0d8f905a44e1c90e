"""The loop's live status line on a terminal (or one line per status on a pipe).

:data:`LEGEND` says what each field of the line means; ``gimbalkit run --help``,
``gimbalkit demo --help`` and the docs print it.
"""

from __future__ import annotations

import sys

#: What each field of the status line means (one field per line).
# --8<-- [start:legend]
LEGEND = """\
status line fields:
  t=S          seconds since the loop started
  rate=HZ      mean loop rate so far (the target is the configured loop rate)
  miss=N       cycles that started after their deadline
  rest         the filter has confirmed the sensor still (for its rest_min_time, 1.5 s for
               robust) and is learning the gyro bias
  no-rest      not confirmed still: moving, or still for less than rest_min_time
  bias=X°/s    magnitude of the estimated gyro bias
  mag-disturbed  the magnetometer disagrees with the model; heading holds on the gyro
  err=X°       (demo) true pointing error of the camera, from the simulator
  servo_err=N  servo commands that failed
  imu_drop=N   IMU samples known lost (sequence gaps)
  crc=N        IMU frames rejected by their checksum
  HOLD(stale imu)  no IMU sample within the stale timeout: motion stopped, servos held
  manual=STATE (--manual) the manual input's state: manual (moving at a rate), hold
               (still, the world pointing held; hold(dead-man) after no input for the
               dead-man timeout), stabilise (the rig's own mode), park, lost (device gone)
  man_rate=R/U°/s  (--manual, while moving) rate to the right / nose up"""
# --8<-- [end:legend]


def rest_word(at_rest: bool) -> str:
    """The status line's word for a filter's rest detection: ``rest`` or ``no-rest``.

    A filter reports rest only after the sensor has been still for its minimum time, so
    the opposite is "not confirmed still", not "moving".
    """
    return "rest" if at_rest else "no-rest"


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


__all__ = ["LEGEND", "StatusPrinter", "rest_word"]
