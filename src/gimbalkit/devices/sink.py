"""The one joint-command interface over every servo sink (Dynamixel, PCA9685, bridge PWM)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from gimbalkit.errors import GimbalkitError


class SafeState(StrEnum):
    """What servos do when a run ends or fails: keep holding their position, or go limp."""

    HOLD = "hold"
    TORQUE_OFF = "torque-off"

    @classmethod
    def parse(cls, text: str | SafeState) -> SafeState:
        """``hold``, ``torque-off`` (or ``torque_off``) -> SafeState; ValueError otherwise."""
        if isinstance(text, cls):
            return text
        try:
            return cls(str(text).replace("_", "-"))
        except ValueError:
            raise ValueError(f"safe state must be 'hold' or 'torque-off', got {text!r}") from None


class JointLimitError(GimbalkitError, ValueError):
    """A commanded joint position lies outside its configured limits."""


@dataclass(frozen=True)
class JointLimits:
    """Position limits of one joint, rad, in the joint's own (signed, zero-offset) frame."""

    lower: float
    upper: float

    def __post_init__(self):
        if not (np.isfinite(self.lower) and np.isfinite(self.upper) and self.lower < self.upper):
            raise ValueError(f"joint limits need finite lower < upper, got {self.lower}, {self.upper}")

    def check(self, name: str, value: float) -> None:
        """Raise JointLimitError naming the joint when ``value`` (rad) is out of range."""
        if not (self.lower <= value <= self.upper):
            raise JointLimitError(
                f"joint {name!r}: {value:.4f} rad is outside [{self.lower:.4f}, {self.upper:.4f}]"
            )


class JointSink(ABC):
    """A set of position-controlled joints, commanded and read back in radians.

    ``write`` enforces the limits before anything is sent: a command outside the limits
    raises :class:`JointLimitError` and nothing reaches the bus.
    """

    #: Joint names in command order, e.g. ("pan", "tilt").
    names: tuple[str, ...] = ()
    #: One JointLimits per joint.
    limits: tuple[JointLimits, ...] = ()

    def check_limits(self, positions) -> np.ndarray:
        """Validate a command: shape (n_joints,), finite, within limits. Returns float array."""
        pos = np.asarray(positions, dtype=np.float64)
        if pos.shape != (len(self.names),):
            raise ValueError(
                f"positions must have shape ({len(self.names)},) for joints {self.names}, got {pos.shape}"
            )
        for name, lim, value in zip(self.names, self.limits, pos):
            if not np.isfinite(value):
                raise ValueError(f"joint {name!r}: position {value} is not finite")
            lim.check(name, float(value))
        return pos

    @abstractmethod
    def open(self) -> JointSink:
        """Open the bus, check the devices, enable torque/outputs; returns ``self``."""

    @abstractmethod
    def write(self, positions_rad) -> None:
        """Command every joint, rad (after :meth:`check_limits`)."""

    @abstractmethod
    def read(self) -> np.ndarray:
        """Present positions, rad, shape (n_joints,) (the last command where the device
        cannot report its position, e.g. hobby servos)."""

    @abstractmethod
    def safe_state(self) -> None:
        """Put the joints in their configured safe state (torque off, or hold/park)."""

    @abstractmethod
    def close(self) -> None:
        """Leave the joints in their safe state and release the bus. Safe to call twice."""

    def __enter__(self) -> JointSink:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()
