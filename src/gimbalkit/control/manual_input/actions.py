"""What a manual input device asks of the rig: one small vocabulary for keyboard and gamepad.

A reader turns key presses, stick motion and buttons into :class:`Command` values and posts
them to the :class:`~gimbalkit.control.manual_input.pilot.ManualPilot`, which applies them
in the control loop's own thread.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Actions a button or key can be bound to.
#: ``manual``: rate control, holding the present pointing until a rate comes;
#: ``hold``: stop (rate zero, the world pointing held); ``stabilise``: the rig's own mode
#: (``[mode]`` in rig.toml, the demo's scenario); ``centre``: the camera along the base's
#: forward axis, levelled, then rate control from there; ``park``: the joints' zero,
#: following the base; ``faster`` / ``slower``: double / halve the keyboard's rate;
#: ``quit``: end the run (the servos go to their safe state).
ACTIONS = ("manual", "hold", "stabilise", "centre", "park", "faster", "slower", "quit")

#: Command kinds besides the actions: ``rate`` (a rate command), ``alive`` (input activity
#: with nothing to change, e.g. a report of an unchanged stick), ``lost`` (the device is gone).
KINDS = ACTIONS + ("rate", "alive", "lost")


@dataclass(frozen=True)
class Command:
    """One request from a manual input device.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    right, up : float or None
        For ``rate``: turn right / nose up, rad/s; None leaves that component as it is
        (a key moves one axis, a stick both).
    detail : str
        Free text for the record (the key or button, why a device was lost).
    """

    kind: str
    right: float | None = None
    up: float | None = None
    detail: str = ""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"manual command must be one of {KINDS}, got {self.kind!r}")


__all__ = ["ACTIONS", "Command", "KINDS"]
