"""Open the manual input a run asks for (``--manual`` or ``[manual] input``) around the loop."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from gimbalkit.config import ManualSpec, manual_input
from gimbalkit.control.manual_input.pilot import ManualPilot


@contextlib.contextmanager
def open_manual_input(
    choice: str | None, spec: ManualSpec, where: str = "--manual"
) -> Iterator[ManualPilot | None]:
    """The :class:`ManualPilot` of ``choice`` with its reader running; None for no input.

    The reader (terminal or gamepad) is closed on exit: the terminal's settings are
    restored, the gamepad released, also after Ctrl-C or an error.

    Parameters
    ----------
    choice : str or None
        ``keyboard``, ``gamepad`` or ``gamepad:/dev/input/eventN``; None: no manual input.
    spec : ManualSpec
        ``[manual]`` settings.
    where : str
        Named in the error for a bad ``choice``.

    Yields
    ------
    ManualPilot or None
        Add it to the loop's observers; its :meth:`~ManualPilot.summary` goes in the report.

    Raises
    ------
    ConfigError
        ``choice`` is not a manual input.
    DeviceError
        The input cannot be opened (no terminal; evdev missing, no gamepad, permission).
    """
    if choice is None:
        yield None
        return
    kind, path = manual_input(choice, where)
    pilot = ManualPilot(spec)
    reader: contextlib.AbstractContextManager
    if kind == "keyboard":
        from gimbalkit.control.manual_input.keyboard import KeyboardReader

        reader = KeyboardReader(pilot.post, spec)
    else:
        from gimbalkit.control.manual_input.gamepad import GamepadReader

        reader = GamepadReader(pilot.post, spec, path)
    with reader as opened:
        pilot.input_name = opened.name
        yield pilot


__all__ = ["open_manual_input"]
