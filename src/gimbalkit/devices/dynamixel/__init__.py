"""Dynamixel smart servos over the real ``dynamixel-sdk``: one package, four concerns.

- :mod:`~gimbalkit.devices.dynamixel.errors`: the SDK's result codes, status error bits
  and the :class:`DynamixelError` family;
- :mod:`~gimbalkit.devices.dynamixel.control_table`: supported models, registers, units;
- :mod:`~gimbalkit.devices.dynamixel.bus`: :class:`DynamixelBus`, one port and protocol
  (ping, torque, sync write / sync read per cycle, error counts);
- :mod:`~gimbalkit.devices.dynamixel.joints`: :class:`DynamixelJoints`, the joint sink.
"""

from gimbalkit.devices.dynamixel.bus import SDK_BAUDS, DynamixelBus, ServoErrors
from gimbalkit.devices.dynamixel.control_table import (
    MODELS,
    OPERATING_MODES,
    Register,
    ServoModel,
    describe_model,
    model_by_number,
    profile_units,
    to_signed,
    to_unsigned,
)
from gimbalkit.devices.dynamixel.errors import (
    COMM_NOT_AVAILABLE,
    COMM_PORT_BUSY,
    COMM_RX_CORRUPT,
    COMM_RX_FAIL,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    COMM_TX_ERROR,
    COMM_TX_FAIL,
    DynamixelCommError,
    DynamixelError,
    DynamixelHardwareError,
    DynamixelModelError,
    DynamixelStatusError,
    hardware_fault_names,
)
from gimbalkit.devices.dynamixel.joints import DynamixelJoints, JointSpec, dynamixel_joints

__all__ = [
    "COMM_NOT_AVAILABLE",
    "COMM_PORT_BUSY",
    "COMM_RX_CORRUPT",
    "COMM_RX_FAIL",
    "COMM_RX_TIMEOUT",
    "COMM_SUCCESS",
    "COMM_TX_ERROR",
    "COMM_TX_FAIL",
    "MODELS",
    "OPERATING_MODES",
    "SDK_BAUDS",
    "DynamixelBus",
    "DynamixelCommError",
    "DynamixelError",
    "DynamixelHardwareError",
    "DynamixelJoints",
    "DynamixelModelError",
    "DynamixelStatusError",
    "JointSpec",
    "Register",
    "ServoErrors",
    "ServoModel",
    "describe_model",
    "dynamixel_joints",
    "hardware_fault_names",
    "model_by_number",
    "profile_units",
    "to_signed",
    "to_unsigned",
]
