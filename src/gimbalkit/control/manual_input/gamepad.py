"""A gamepad as a manual input, through the Linux evdev interface (the ``evdev`` package).

Install the extra: ``pip install 'gimbalkit[gamepad]'``. The kernel reports a gamepad as
``/dev/input/eventN``; each stick axis as ``EV_ABS`` events between the axis' ``min`` and
``max``, each button as ``EV_KEY`` events (1 pressed, 0 released), and a frame of changes
ends with ``EV_SYN``/``SYN_REPORT``; after ``SYN_DROPPED`` (the kernel's buffer overran)
the events up to the next ``SYN_REPORT`` are to be discarded and the state re-read
(Linux kernel documentation, ``input/event-codes.rst``, "EV_SYN").

:class:`GamepadMapper` is the event path, with no I/O: evdev ``InputEvent`` values in,
:class:`~gimbalkit.control.manual_input.actions.Command` values out (one ``rate`` per
``SYN_REPORT`` that changed the stick, ``alive`` otherwise, an action per mapped button
press). :class:`GamepadReader` opens the device (:func:`open_gamepad`), reads it in its own
thread through the mapper and posts the commands to the pilot.
"""

from __future__ import annotations

import errno
import glob
import os
import select
import threading
from typing import Any

from gimbalkit.config import ManualSpec
from gimbalkit.control.manual_input.actions import Command
from gimbalkit.control.manual_input.mapping import StickShape, normalise_axis
from gimbalkit.errors import DeviceError

#: s the reader thread waits in select() before it checks whether to stop.
_POLL = 0.05
_INSTALL = "pip install 'gimbalkit[gamepad]' (the evdev package)"
_PERMISSION_FIX = (
    "add your user to the 'input' group (sudo usermod -aG input $USER, then log in again), "
    'or give the device a udev rule with MODE="0660", GROUP="input"'
)


def _evdev():
    try:
        import evdev
    except ImportError:
        raise DeviceError(f"--manual gamepad needs the evdev package: {_INSTALL}") from None
    return evdev


def _code(ecodes, name: str, what: str) -> int:
    code = ecodes.ecodes.get(name)
    if code is None:
        raise DeviceError(f"[manual] {what} = {name!r}: not an evdev code name (see evdev.ecodes)")
    return int(code)


class GamepadMapper:
    """evdev events to manual commands: stick axes to ``(right, up)`` rates, buttons to actions.

    Parameters
    ----------
    spec : ManualSpec
        Axis and button names, deadzone, expo, full-stick rate, tilt inversion.
    absinfo : dict
        evdev ``AbsInfo`` per absolute-axis code (what ``capabilities(absinfo=True)``
        reports for ``EV_ABS``); the two stick axes must be there.

    Raises
    ------
    DeviceError
        The evdev package is missing, a name is not an evdev code, or the device has no
        such axis.
    """

    def __init__(self, spec: ManualSpec, absinfo: dict):
        evdev = _evdev()
        e = evdev.ecodes
        self._e = e
        self.spec = spec
        self.shape = StickShape(spec.max_rate, spec.deadzone, spec.expo)
        self.pan_code = _code(e, spec.pan_axis, "pan_axis")
        self.tilt_code = _code(e, spec.tilt_axis, "tilt_axis")
        self.ranges: dict[int, tuple[float, float]] = {}
        for code, name in ((self.pan_code, spec.pan_axis), (self.tilt_code, spec.tilt_axis)):
            info = absinfo.get(code)
            if info is None:
                raise DeviceError(f"the gamepad has no {name} axis (set [manual] pan_axis / tilt_axis)")
            self.ranges[code] = (float(info.min), float(info.max))
        self.buttons = {
            _code(e, name, f"buttons.{name}"): (action, name) for name, action in spec.buttons.items()
        }
        self.axes = {code: normalise_axis(absinfo[code].value, *self.ranges[code]) for code in self.ranges}
        self._sent: tuple[float, float] | None = None
        self._dropped = False
        self.events = 0

    def rates(self) -> tuple[float, float]:
        """The present ``(right, up)`` rate command, rad/s, from the stick's position."""
        right = self.shape.rate(self.axes[self.pan_code])
        # evdev's Y axes grow downwards (stick pulled back), so forward is up unless inverted.
        up = self.shape.rate(self.axes[self.tilt_code])
        return right, (up if self.spec.invert_tilt else -up)

    def resync(self, absinfo: dict) -> None:
        """Take the axes' state afresh (after ``SYN_DROPPED``) from ``AbsInfo`` values."""
        for code in self.ranges:
            if code in absinfo:
                self.axes[code] = normalise_axis(absinfo[code].value, *self.ranges[code])

    @property
    def dropped(self) -> bool:
        """True between a ``SYN_DROPPED`` and the next ``SYN_REPORT``."""
        return self._dropped

    def ends_drop(self, event) -> bool:
        """Whether ``event`` is the ``SYN_REPORT`` that ends a drop (see :attr:`dropped`)."""
        return self._dropped and event.type == self._e.EV_SYN and event.code == self._e.SYN_REPORT

    def handle(self, event) -> list[Command]:
        """The commands one evdev ``InputEvent`` completes (often none).

        Parameters
        ----------
        event : evdev.InputEvent
            Anything with evdev's ``type``, ``code`` and ``value`` attributes.
        """
        e = self._e
        self.events += 1
        if event.type == e.EV_SYN:
            if event.code == e.SYN_DROPPED:
                self._dropped = True
                return []
            if event.code != e.SYN_REPORT:
                return []
            if self._dropped:
                self._dropped = False
                self._sent = None  # the caller re-read the axes: send the rate afresh
            rates = self.rates()
            if rates == self._sent:
                return [Command("alive")]
            self._sent = rates
            return [Command("rate", right=rates[0], up=rates[1], detail="stick")]
        if self._dropped:
            return []
        if event.type == e.EV_ABS and event.code in self.ranges:
            self.axes[event.code] = normalise_axis(event.value, *self.ranges[event.code])
        elif event.type == e.EV_KEY and event.value == 1 and event.code in self.buttons:
            action, name = self.buttons[event.code]
            return [Command(action, detail=name)]
        return []


def _is_gamepad(caps: dict, ecodes, axes: tuple[int, int]) -> bool:
    abs_codes = {c if isinstance(c, int) else c[0] for c in caps.get(ecodes.EV_ABS, [])}
    keys = set(caps.get(ecodes.EV_KEY, []))
    pad_buttons = set(range(ecodes.BTN_GAMEPAD, ecodes.BTN_THUMBR + 1)) | set(
        range(ecodes.BTN_JOYSTICK, ecodes.BTN_DEAD + 1)
    )
    return set(axes) <= abs_codes and bool(keys & pad_buttons)


def open_error(path: str, exc: OSError) -> DeviceError:
    """The error for an event device that failed to open, naming the path and the fix.

    Parameters
    ----------
    path : str
        The device, e.g. ``/dev/input/event3``.
    exc : OSError
        What opening it raised.
    """
    if exc.errno in (errno.EACCES, errno.EPERM):
        return DeviceError(f"{path}: permission denied; {_PERMISSION_FIX}")
    if exc.errno in (errno.ENOENT, errno.ENODEV, errno.ENXIO):
        return DeviceError(
            f"{path}: no such input device; plug the gamepad in, and list the devices with "
            "`python -m evdev.evtest` or `ls -l /dev/input/by-id/`"
        )
    return DeviceError(f"{path}: cannot open the input device: {exc.strerror or exc}")


def open_gamepad(path: str | None, spec: ManualSpec, input_dir: str = "/dev/input"):
    """Open a gamepad's evdev device: ``path``, or the first gamepad under ``input_dir``.

    Parameters
    ----------
    path : str or None
        ``/dev/input/eventN``; None finds the first device with the stick's two axes and
        gamepad or joystick buttons.
    spec : ManualSpec
        The stick's axis names.
    input_dir : str
        Where event devices live.

    Returns
    -------
    evdev.InputDevice

    Raises
    ------
    DeviceError
        evdev is missing, no gamepad is found, or the device cannot be opened (naming
        the path and the fix: install the extra, plug it in, the ``input`` group).
    """
    evdev = _evdev()
    e = evdev.ecodes
    axes = (_code(e, spec.pan_axis, "pan_axis"), _code(e, spec.tilt_axis, "tilt_axis"))
    if path is not None:
        try:
            return evdev.InputDevice(path)
        except OSError as exc:
            raise open_error(path, exc) from None
    present = sorted(glob.glob(os.path.join(input_dir, "event*")))
    if not present:
        raise DeviceError(
            f"--manual gamepad: no input devices in {input_dir}; plug the gamepad in "
            "(or name it: --manual gamepad:/dev/input/eventN)"
        )
    unreadable = [p for p in present if not os.access(p, os.R_OK)]
    seen = []
    for p in present:
        if p in unreadable:
            continue
        try:
            dev = evdev.InputDevice(p)
        except OSError:
            continue
        if _is_gamepad(dev.capabilities(), e, axes):
            return dev
        seen.append(f"{p} ({dev.name})")
        dev.close()
    if unreadable:
        raise DeviceError(
            f"--manual gamepad: no readable gamepad in {input_dir}; {len(unreadable)} event "
            f"device(s) are not readable ({', '.join(unreadable[:4])}): permission denied; {_PERMISSION_FIX}"
        )
    raise DeviceError(
        f"--manual gamepad: none of the input devices in {input_dir} is a gamepad with "
        f"{spec.pan_axis} and {spec.tilt_axis} ({'; '.join(seen[:6])}); "
        "name one: --manual gamepad:/dev/input/eventN"
    )


class GamepadReader:
    """Reads a gamepad in its own thread and posts its commands.

    Parameters
    ----------
    post : callable(Command)
        Where commands go (:meth:`ManualPilot.post`).
    spec : ManualSpec
    path : str or None
        ``/dev/input/eventN``, or None for the first gamepad found.
    device : evdev.InputDevice, optional
        An opened device to read instead of opening ``path``.
    """

    def __init__(self, post, spec: ManualSpec | None = None, path: str | None = None, device: Any = None):
        self.post = post
        self.spec = spec or ManualSpec()
        self.path = path
        self.device = device
        self.mapper: GamepadMapper | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def name(self) -> str:
        """``gamepad:PATH`` once opened (``gamepad`` before)."""
        dev = self.device
        return f"gamepad:{dev.path}" if dev is not None else "gamepad"

    def open(self) -> GamepadReader:
        """Open the device (unless given), build the mapper, start reading; returns ``self``."""
        if self.device is None:
            self.device = open_gamepad(self.path, self.spec)
        try:
            caps = self.device.capabilities(absinfo=True)
            self.attach(dict(caps.get(_evdev().ecodes.EV_ABS, [])))
        except BaseException:
            self.close()
            raise
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="manual-gamepad", daemon=True)
        self._thread.start()
        return self

    def attach(self, absinfo: dict) -> GamepadMapper:
        """Build the event path for axes with these evdev ``AbsInfo`` values (per code);
        :meth:`open` does it from the device's capabilities."""
        self.mapper = GamepadMapper(self.spec, absinfo)
        return self.mapper

    def feed(self, event) -> None:
        """One evdev ``InputEvent`` through the mapper; its commands posted (the read path)."""
        assert self.mapper is not None, "GamepadReader.feed() before open()"
        m = self.mapper
        if m.dropped and self.device is not None and m.ends_drop(event):
            # The kernel dropped events: re-read the axes' state before the report that
            # ends the drop (Linux input/event-codes.rst, SYN_DROPPED).
            try:
                m.resync({c: self.device.absinfo(c) for c in m.ranges})
            except OSError:
                pass
        for cmd in m.handle(event):
            self.post(cmd)

    def _run(self) -> None:
        dev = self.device
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([dev.fd], [], [], _POLL)
                if not ready:
                    continue
                for event in dev.read():
                    self.feed(event)
            except BlockingIOError:
                continue
            except OSError as exc:
                self.post(Command("lost", detail=f"{dev.path}: {exc.strerror or exc}"))
                return

    def close(self) -> None:
        """Stop reading and close the device (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
            self._thread = None
        dev, self.device = self.device, None
        if dev is not None:
            try:
                dev.close()
            except OSError:
                pass

    def __enter__(self) -> GamepadReader:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["GamepadMapper", "GamepadReader", "open_error", "open_gamepad"]
