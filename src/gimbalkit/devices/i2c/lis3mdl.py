"""ST LIS3MDL 3-axis magnetometer (the companion of the LSM6DSOX on 9-DoF boards).

Facts used (LIS3MDL datasheet DocID024204):

- address 0x1C (SDO/SA1 low) or 0x1E; WHO_AM_I 0x0F = 0x3D;
- CTRL_REG1 0x20: OM (bits 6:5, X/Y performance), DO (bits 4:2, 0.625-80 Hz);
  CTRL_REG2 0x21: FS (bits 6:5: ±4/8/12/16 gauss), SOFT_RST bit 2; CTRL_REG3 0x22: MD
  (bits 1:0, 0 = continuous, power-down at power-on); CTRL_REG4 0x23: OMZ (bits 3:2);
  CTRL_REG5 0x24: BDU bit 6; STATUS_REG 0x27 (ZYXDA bit 3);
- data 0x28-0x2D, little-endian; 6842/3421/2281/1711 LSB/gauss for ±4/8/12/16 G,
  1 gauss = 100 µT;
- multi-byte transfers: the datasheet (§5.1.1) says the sub-address MSb requests
  auto-increment; whether this part needs it is not confirmed on hardware. Sending
  0x28 | 0x80 is right under either behaviour (the MSb is outside the 7-bit register
  space), so every multi-byte transfer here sets it.
"""

from __future__ import annotations

import numpy as np

from gimbalkit.devices.i2c.device import IDENTITY_AXES, AxisMap, WhoAmIError
from gimbalkit.devices.i2c.registers import RegisterAccessor, Struct, UInt8, code_for

WHO_AM_I = 0x3D
#: full scale (gauss) -> (FS code, LSB per gauss)
RANGES_GAUSS = {4: (0, 6842.0), 8: (1, 3421.0), 12: (2, 2281.0), 16: (3, 1711.0)}
#: output data rate (Hz) -> DO code
RATES_HZ = {0.625: 0, 1.25: 1, 2.5: 2, 5.0: 3, 10.0: 4, 20.0: 5, 40.0: 6, 80.0: 7}
UT_PER_GAUSS = 100.0


class LIS3MDL:
    """LIS3MDL magnetometer (not an IMU on its own: used by a combined driver).

    Parameters
    ----------
    bus : smbus2.SMBus-like
        The injected bus.
    address : int
        0x1C (default) or 0x1E.
    range_gauss : int
        ±4, 8, 12 or 16 gauss.
    rate_hz : float
        Nearest of 0.625 ... 80 Hz.
    axes : AxisMap
        LIS3MDL axes into the sensor frame of the IMU it is paired with (identity when
        the two parts are placed with parallel axes; check your board).
    """

    chip = "LIS3MDL"
    default_address = 0x1C

    who_am_i = UInt8(0x0F, readonly=True)
    ctrl_reg1 = UInt8(0x20)
    ctrl_reg2 = UInt8(0x21)
    ctrl_reg3 = UInt8(0x22)
    ctrl_reg4 = UInt8(0x23)
    ctrl_reg5 = UInt8(0x24)
    status_and_field = Struct(0x27, "<B3h", readonly=True)  # STATUS_REG, X, Y, Z

    OM_ULTRA_HIGH = 0b11
    RESET_WAIT_S = 0.010

    def __init__(
        self,
        bus,
        address: int | None = None,
        *,
        range_gauss: int = 4,
        rate_hz: float = 80.0,
        axes: AxisMap = IDENTITY_AXES,
    ) -> None:
        self.address = self.default_address if address is None else address
        self.regs = RegisterAccessor(bus, self.address, auto_increment_flag=0x80)
        self._fs_code, lsb = code_for(RANGES_GAUSS, range_gauss, "LIS3MDL range (gauss)")
        self.range_gauss = range_gauss
        self.rate_hz = min(RATES_HZ, key=lambda r: abs(r - rate_hz))
        self._scale = UT_PER_GAUSS / lsb
        self.axes = axes
        self._last: np.ndarray | None = None

    @property
    def range_ut(self) -> float:
        """Full scale, µT."""
        return self.range_gauss * UT_PER_GAUSS

    def identify(self, bus_label: str | None = None) -> None:
        """Raise :class:`WhoAmIError` unless WHO_AM_I reads 0x3D."""
        found = self.who_am_i
        if found != WHO_AM_I:
            raise WhoAmIError(self.chip, self.address, 0x0F, found, (WHO_AM_I,), bus_label)

    def configure(self, sleep) -> None:
        """Soft reset, then ultra-high-performance continuous mode with BDU."""
        self.ctrl_reg2 = 0x04  # SOFT_RST
        sleep(self.RESET_WAIT_S)
        self.ctrl_reg1 = (self.OM_ULTRA_HIGH << 5) | (RATES_HZ[self.rate_hz] << 2)
        self.ctrl_reg2 = self._fs_code << 5
        self.ctrl_reg4 = self.OM_ULTRA_HIGH << 2  # OMZ, Z axis to match
        self.ctrl_reg5 = 0x40  # BDU
        self.ctrl_reg3 = 0x00  # continuous conversion
        self._last = None

    def read_field(self) -> np.ndarray | None:
        """Newest field, µT, in the paired IMU's sensor frame (previous one if none new)."""
        status, x, y, z = self.status_and_field
        if status & 0x08:  # ZYXDA: new X, Y, Z
            s = self._scale
            self._last = self.axes.apply((x * s, y * s, z * s))
        return self._last


__all__ = ["LIS3MDL", "RANGES_GAUSS", "RATES_HZ"]
