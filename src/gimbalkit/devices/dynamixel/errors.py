"""Dynamixel errors: SDK result codes, status-packet error bits, and the exceptions.

The result codes are the SDK's own (``dynamixel_sdk.robotis_def``); the error bits are the
status packet's (ROBOTIS e-manual, "Protocol 2.0 / 1.0: Status Packet").
"""

from __future__ import annotations

from dynamixel_sdk.robotis_def import (
    COMM_NOT_AVAILABLE,
    COMM_PORT_BUSY,
    COMM_RX_CORRUPT,
    COMM_RX_FAIL,
    COMM_RX_TIMEOUT,
    COMM_SUCCESS,
    COMM_TX_ERROR,
    COMM_TX_FAIL,
)

from gimbalkit.errors import DeviceError

#: SDK result code -> its name, for messages.
RESULT_NAMES = {
    COMM_SUCCESS: "COMM_SUCCESS",
    COMM_PORT_BUSY: "COMM_PORT_BUSY",
    COMM_TX_FAIL: "COMM_TX_FAIL",
    COMM_RX_FAIL: "COMM_RX_FAIL",
    COMM_TX_ERROR: "COMM_TX_ERROR",
    COMM_RX_TIMEOUT: "COMM_RX_TIMEOUT",
    COMM_RX_CORRUPT: "COMM_RX_CORRUPT",
    COMM_NOT_AVAILABLE: "COMM_NOT_AVAILABLE",
}

# Protocol 2.0: status error byte low 7 bits are a number, bit 7 the hardware alert.
ALERT_BIT = 0x80
X_HARDWARE_BITS = {
    0: "input voltage",
    2: "overheating",
    3: "motor encoder",
    4: "electrical shock",
    5: "overload",
}
# Protocol 1.0: status error bits; these three report the servo's own hardware state.
AX_HARDWARE_BITS = {0: "input voltage", 2: "overheating", 5: "overload"}
AX_HARDWARE_MASK = 0x01 | 0x04 | 0x20
AX_STATUS_BITS = {1: "angle limit", 3: "range", 4: "checksum", 6: "instruction"}


def hardware_fault_names(bits: int, protocol: float) -> tuple[str, ...]:
    """Names of the set hardware-error bits (Hardware Error Status on 2.0, status error
    bits on 1.0)."""
    table = X_HARDWARE_BITS if protocol == 2.0 else AX_HARDWARE_BITS
    return tuple(name for bit, name in sorted(table.items()) if bits & (1 << bit))


class DynamixelError(DeviceError, RuntimeError):
    """A Dynamixel operation failed.

    Attributes
    ----------
    servo_id : int or None
        The servo concerned (None for port-level and broadcast failures).
    operation : str
        What was attempted, e.g. ``"read present_position"``.
    result : int
        SDK result code (0 when the packet exchange itself succeeded).
    error : int
        Status packet error byte (0 when none was received or it was clean).
    """

    def __init__(
        self, servo_id: int | None, operation: str, text: str, *, result: int = COMM_SUCCESS, error: int = 0
    ) -> None:
        self.servo_id = servo_id
        self.operation = operation
        self.result = result
        self.error = error
        self.text = text
        who = f"servo {servo_id}" if servo_id is not None else "bus"
        super().__init__(f"dynamixel {who}: {operation}: {text}")


class DynamixelCommError(DynamixelError):
    """The packet exchange failed (SDK result code other than COMM_SUCCESS)."""

    @property
    def is_timeout(self) -> bool:
        """True for COMM_RX_TIMEOUT: the servo did not answer (missing, wrong ID or baud)."""
        return self.result == COMM_RX_TIMEOUT


class DynamixelStatusError(DynamixelError):
    """The servo answered with an error in its status packet (range, access, ...)."""


class DynamixelHardwareError(DynamixelError):
    """The servo reports a hardware fault (alert bit; Hardware Error Status).

    Attributes
    ----------
    hardware_status : int
        Hardware Error Status bits (Protocol 2.0) or the 1.0 error bits.
    faults : tuple of str
        Names of the set bits, e.g. ``("overheating",)``.
    hardware_alert : bool
        Always True: the control loop's failsafe stops the rig on such an error.
    """

    hardware_alert = True

    def __init__(self, servo_id, operation, text, *, hardware_status: int, faults, **kw):
        self.hardware_status = hardware_status
        self.faults = tuple(faults)
        super().__init__(servo_id, operation, text, **kw)


class DynamixelModelError(DynamixelError):
    """Ping answered with a model number other than the expected (or any supported) one."""


__all__ = [
    "ALERT_BIT",
    "AX_HARDWARE_BITS",
    "AX_HARDWARE_MASK",
    "AX_STATUS_BITS",
    "COMM_NOT_AVAILABLE",
    "COMM_PORT_BUSY",
    "COMM_RX_CORRUPT",
    "COMM_RX_FAIL",
    "COMM_RX_TIMEOUT",
    "COMM_SUCCESS",
    "COMM_TX_ERROR",
    "COMM_TX_FAIL",
    "DynamixelCommError",
    "DynamixelError",
    "DynamixelHardwareError",
    "DynamixelModelError",
    "DynamixelStatusError",
    "RESULT_NAMES",
    "X_HARDWARE_BITS",
    "hardware_fault_names",
]
