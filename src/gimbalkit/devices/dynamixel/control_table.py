"""Dynamixel control tables: the supported models, their registers and units.

Supported models: XL430-W250 (1060) and XM430-W350 (1020) on Protocol 2.0, AX-12A (12) on
Protocol 1.0 (ROBOTIS e-manual control tables of each model).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Register:
    """Address and size in bytes of one control-table item; ``signed`` per the manual."""

    address: int
    size: int
    signed: bool = False


@dataclass(frozen=True)
class ServoModel:
    """What the driver needs to know about one servo model.

    Attributes
    ----------
    key, name : str
        ``"xl430"`` and ``"XL430-W250"``.
    number : int
        Model Number read at address 0 / returned by PING (ROBOTIS e-manual).
    protocol : float
        1.0 or 2.0.
    ticks_per_rev : float
        Position units per revolution: 4096 on X; 1024 per 300 deg on AX (ROBOTIS e-manual).
    centre : int
        Raw position of the horn's centre: 2048 on X, 512 on AX.
    position_range : (int, int)
        Raw goal positions accepted in position (joint) mode: 0-4095 / 0-1023.
    speed_unit_rpm : float
        rpm per Profile Velocity (X) or Moving Speed (AX) unit: 0.229 / 0.111.
    registers : dict
        Item name -> :class:`Register`.
    """

    key: str
    name: str
    number: int
    protocol: float
    ticks_per_rev: float
    centre: int
    position_range: tuple[int, int]
    speed_unit_rpm: float
    registers: Mapping[str, Register]

    @property
    def rad_per_tick(self) -> float:
        """Radians per position unit."""
        return 2.0 * math.pi / self.ticks_per_rev

    def register(self, name: str) -> Register:
        """The register called ``name``; KeyError names the model."""
        try:
            return self.registers[name]
        except KeyError:
            raise KeyError(
                f"{self.name} has no control-table item {name!r}; known: {', '.join(sorted(self.registers))}"
            ) from None


# X series control table, Protocol 2.0 (ROBOTIS e-manual, XL430-W250 / XM430-W350).
_X_REGISTERS = {
    "model_number": Register(0, 2),
    "id": Register(7, 1),
    "baud_rate": Register(8, 1),
    "return_delay_time": Register(9, 1),
    "drive_mode": Register(10, 1),
    "operating_mode": Register(11, 1),
    "max_position_limit": Register(48, 4),
    "min_position_limit": Register(52, 4),
    "torque_enable": Register(64, 1),
    "led": Register(65, 1),
    "hardware_error_status": Register(70, 1),
    "position_d_gain": Register(80, 2),  # KPD = D / 16 (e-manual, Position PID Gain)
    "position_i_gain": Register(82, 2),  # KPI = I / 65536
    "position_p_gain": Register(84, 2),  # KPP = P / 128
    "feedforward_2nd_gain": Register(88, 2),  # KFF2nd = FF2 / 4
    "feedforward_1st_gain": Register(90, 2),  # KFF1st = FF1 / 4
    "bus_watchdog": Register(98, 1, signed=True),  # x 20 ms, 0 off, -1 tripped (e-manual)
    "profile_acceleration": Register(108, 4),
    "profile_velocity": Register(112, 4),
    "goal_position": Register(116, 4, signed=True),
    "moving": Register(122, 1),
    "present_velocity": Register(128, 4, signed=True),
    "present_position": Register(132, 4, signed=True),
}
# AX-12A control table, Protocol 1.0 (ROBOTIS e-manual, AX-12A).
_AX_REGISTERS = {
    "model_number": Register(0, 2),
    "id": Register(3, 1),
    "baud_rate": Register(4, 1),
    "return_delay_time": Register(5, 1),
    "cw_angle_limit": Register(6, 2),
    "ccw_angle_limit": Register(8, 2),
    "torque_enable": Register(24, 1),
    "led": Register(25, 1),
    "goal_position": Register(30, 2),
    "moving_speed": Register(32, 2),
    "present_position": Register(36, 2),
    "present_speed": Register(38, 2),
    "moving": Register(46, 1),
}

#: Supported servo models by key.
MODELS: dict[str, ServoModel] = {
    "xl430": ServoModel("xl430", "XL430-W250", 1060, 2.0, 4096.0, 2048, (0, 4095), 0.229, _X_REGISTERS),
    "xm430": ServoModel("xm430", "XM430-W350", 1020, 2.0, 4096.0, 2048, (0, 4095), 0.229, _X_REGISTERS),
    "ax12": ServoModel(
        "ax12", "AX-12A", 12, 1.0, 1024.0 * 360.0 / 300.0, 512, (0, 1023), 0.111, _AX_REGISTERS
    ),
}
_BY_NUMBER = {m.number: m for m in MODELS.values()}

#: X-series Operating Mode values (ROBOTIS e-manual, address 11): velocity, position, extended position, PWM.
OPERATING_MODES = {"velocity": 1, "position": 3, "extended_position": 4, "pwm": 16}


def model_by_number(number: int) -> ServoModel | None:
    """The supported model with Model Number ``number``, or None."""
    return _BY_NUMBER.get(number)


def describe_model(number: int) -> str:
    """``"1060 (XL430-W250)"``: a Model Number and the supported model it names, if any."""
    m = _BY_NUMBER.get(number)
    return f"{number} ({m.name})" if m else f"{number} (unsupported)"


def to_signed(value: int, size: int) -> int:
    """Two's-complement reading of an unsigned ``size``-byte value (the SDK returns
    every register unsigned: ``read4ByteTxRx`` and the group reads)."""
    bits = 8 * size
    value &= (1 << bits) - 1
    return value - (1 << bits) if value >= 1 << (bits - 1) else value


def to_unsigned(value: int, size: int) -> int:
    """The ``size``-byte two's-complement pattern of ``value``; ValueError if it does not fit."""
    bits = 8 * size
    if not -(1 << (bits - 1)) <= value < (1 << bits):
        raise ValueError(f"{value} does not fit in {size} byte(s)")
    return value & ((1 << bits) - 1)


def profile_units(
    model: ServoModel, velocity_rad_s: float | None, acceleration_rad_s2: float | None = None
) -> tuple[int | None, int | None]:
    """Profile Velocity / Acceleration register values for SI limits.

    Parameters
    ----------
    model : ServoModel
    velocity_rad_s : float or None
        Maximum joint speed, rad/s (None or 0: unlimited, register 0).
    acceleration_rad_s2 : float or None
        Maximum joint acceleration, rad/s^2 (X series only; None or 0: unlimited).

    Returns
    -------
    (int or None, int or None)
        Register values: X Profile Velocity in 0.229 rpm and Profile Acceleration in
        214.577 rev/min^2 (ROBOTIS e-manual); AX Moving Speed in 0.111 rpm (acceleration
        None: the AX-12A has no acceleration profile). Nonzero requests round up to at
        least 1 unit so that "slow" never becomes "unlimited".
    """
    vel = None
    if velocity_rad_s is not None:
        if not (np.isfinite(velocity_rad_s) and velocity_rad_s >= 0):
            raise ValueError(f"profile velocity must be finite and >= 0 rad/s, got {velocity_rad_s}")
        rpm = velocity_rad_s * 60.0 / (2.0 * math.pi)
        vel = 0 if velocity_rad_s == 0 else max(1, round(rpm / model.speed_unit_rpm))
        vel = min(vel, 32767 if model.protocol == 2.0 else 1023)
    acc = None
    if acceleration_rad_s2 is not None and model.protocol == 2.0:
        if not (np.isfinite(acceleration_rad_s2) and acceleration_rad_s2 >= 0):
            raise ValueError(
                f"profile acceleration must be finite and >= 0 rad/s^2, got {acceleration_rad_s2}"
            )
        rev_min2 = acceleration_rad_s2 / (2.0 * math.pi) * 3600.0
        acc = 0 if acceleration_rad_s2 == 0 else min(32767, max(1, round(rev_min2 / 214.577)))
    return vel, acc


__all__ = [
    "MODELS",
    "OPERATING_MODES",
    "Register",
    "ServoModel",
    "describe_model",
    "model_by_number",
    "profile_units",
    "to_signed",
    "to_unsigned",
]
