"""Stick and key values to camera rates: axis normalisation, deadzone, expo, rate vectors.

Plain functions of numbers, no I/O: the gamepad and keyboard readers
(:mod:`~gimbalkit.control.manual_input.gamepad`, :mod:`~gimbalkit.control.manual_input.keyboard`)
call them, the tests check them property by property.

Conventions: a stick value is normalised to ``[-1, 1]``; a *rate command* is
``(right, up)`` in rad/s, positive to turn the camera to its right and to tilt its nose up.
:func:`camera_rate` turns it into the camera-frame angular velocity that
:meth:`gimbalkit.control.modes.Manual.set_rate` integrates (camera frame: x forward, y left,
z up).
"""

from __future__ import annotations

import math
from dataclasses import dataclass


def normalise_axis(value: float, lo: float, hi: float) -> float:
    """A raw absolute-axis reading mapped onto ``[-1, 1]`` about the middle of its range.

    Parameters
    ----------
    value : float
        The reading, device counts (evdev ``EV_ABS`` value).
    lo, hi : float
        The axis' minimum and maximum counts (evdev ``AbsInfo.min`` / ``.max``), ``lo < hi``.

    Returns
    -------
    float
        ``-1`` at ``lo``, ``+1`` at ``hi``, ``0`` at the middle; clipped outside the range.
    """
    if not hi > lo:
        raise ValueError(f"axis range must have min < max, got {lo!r}..{hi!r}")
    x = (2.0 * (float(value) - lo) / (hi - lo)) - 1.0
    return min(1.0, max(-1.0, x))


def deadzone(x: float, width: float) -> float:
    """Zero inside ``|x| <= width``, rescaled outside so the output still spans ``[-1, 1]``.

    A stick at rest reads a few counts off centre; the deadzone keeps that from moving the
    camera, and the rescaling keeps the output continuous at the deadzone's edge.

    Parameters
    ----------
    x : float
        Normalised stick value, ``[-1, 1]`` (clipped).
    width : float
        Deadzone half-width, fraction of full deflection, ``0 <= width < 1``.
    """
    if not 0.0 <= width < 1.0:
        raise ValueError(f"deadzone must be in [0, 1), got {width!r}")
    x = min(1.0, max(-1.0, float(x)))
    a = abs(x)
    if a <= width:
        return 0.0
    return math.copysign((a - width) / (1.0 - width), x)


def expo(x: float, amount: float) -> float:
    """The radio-control "expo" curve ``(1 - e) x + e x³``: fine control near centre.

    Odd, monotonic, ``expo(±1) = ±1`` for every ``amount`` in ``[0, 1]`` (0 is linear, 1
    is a pure cube).

    Parameters
    ----------
    x : float
        Value in ``[-1, 1]`` (clipped).
    amount : float
        Expo, ``0 <= amount <= 1``.
    """
    if not 0.0 <= amount <= 1.0:
        raise ValueError(f"expo must be in [0, 1], got {amount!r}")
    x = min(1.0, max(-1.0, float(x)))
    return (1.0 - amount) * x + amount * x * x * x


@dataclass(frozen=True)
class StickShape:
    """How a normalised stick value becomes a rate: deadzone, then expo, then scale.

    Attributes
    ----------
    max_rate : float
        Rate at full deflection, rad/s (> 0).
    deadzone : float
        Deadzone half-width, fraction of full deflection, ``[0, 1)``.
    expo : float
        Expo amount, ``[0, 1]``.
    """

    max_rate: float
    deadzone: float = 0.1
    expo: float = 0.3

    def __post_init__(self):
        if not (math.isfinite(self.max_rate) and self.max_rate > 0):
            raise ValueError(f"max_rate must be > 0 rad/s, got {self.max_rate!r}")
        deadzone(0.0, self.deadzone)  # range checks
        expo(0.0, self.expo)

    def rate(self, x: float) -> float:
        """Rate, rad/s, for the normalised stick value ``x`` (``[-1, 1]``)."""
        return self.max_rate * expo(deadzone(x, self.deadzone), self.expo)


def camera_rate(right: float, up: float) -> tuple[float, float, float]:
    """The camera-frame angular velocity, rad/s, of a ``(right, up)`` rate command.

    Turning right is a negative rotation about the camera's z (up) axis; nose up is a
    rotation about its -y (right) axis. No roll: a pan-tilt cannot roll the camera.

    Parameters
    ----------
    right, up : float
        Rates, rad/s: to the camera's right, and nose up.

    Returns
    -------
    tuple of 3 floats
        ``(wx, wy, wz)`` in the camera frame (x forward, y left, z up), rad/s.
    """
    return (0.0, -float(up), -float(right))


__all__ = ["StickShape", "camera_rate", "deadzone", "expo", "normalise_axis"]
