"""TDK InvenSense ICM-20948 9-axis IMU: banked registers and the AK09916 magnetometer.

Facts used (ICM-20948 datasheet DS-000189 and AK09916 datasheet):

- address 0x69 (AD0 high, the breakout default) or 0x68; WHO_AM_I bank 0 0x00 = 0xEA;
- four register banks selected by REG_BANK_SEL 0x7F (bank in bits 5:4), present in
  every bank;
- bank 0: USER_CTRL 0x03 (I2C_MST_EN bit 5), PWR_MGMT_1 0x06 (DEVICE_RESET bit 7, SLEEP
  bit 6, CLKSEL 1 = best available clock), PWR_MGMT_2 0x07 (0 = all axes on),
  INT_PIN_CFG 0x0F (BYPASS_EN bit 1), accel 0x2D, gyro 0x33, temperature 0x39, all
  **big-endian**, MPU-6050 scales; temperature °C = raw / 333.87 + 21;
- bank 2: GYRO_SMPLRT_DIV 0x00 (rate 1100 / (1 + div) Hz), GYRO_CONFIG_1 0x01 (FS_SEL
  bits 2:1, FCHOICE bit 0 = DLPF on), ACCEL_SMPLRT_DIV 0x10-0x11 (12-bit, rate
  1125 / (1 + div) Hz), ACCEL_CONFIG 0x14 (FS_SEL bits 2:1, FCHOICE bit 0);
- AK09916 at 0x0C through the bypass: WIA2 0x01 = 0x09, CNTL2 0x31 = 0x08 (continuous
  100 Hz; 0x02/04/06 for 10/20/50 Hz), CNTL3 0x32 SRST; ST1 0x10, data 0x11-0x16
  **little-endian**, ST2 0x18 must be read to release the sample; 0.15 µT/LSB, no ASA.

Sensor frame: the accel/gyro axes. The AK09916's Y and Z axes point the other way
(its die is rotated 180° about X): ``AxisMap("+x -y -z")``.
"""

from __future__ import annotations

import numpy as np

from gimbalkit.devices.i2c.device import DEG, IDENTITY_AXES, STANDARD_GRAVITY, AxisMap, I2CImu
from gimbalkit.devices.i2c.mpu6050 import ACCEL_RANGES, GYRO_RANGES
from gimbalkit.devices.i2c.registers import RegisterAccessor, Struct, UInt8, code_for
from gimbalkit.devices.sample import Sample
from gimbalkit.devices.uri import flag, integer, number

AK09916_ADDRESS = 0x0C
AK09916_UT_PER_LSB = 0.15
AK09916_RANGE_UT = 4912.0
#: Continuous measurement mode codes of CNTL2 (AK09916 datasheet §9.3), by rate.
AK09916_MODES = {10: 0x02, 20: 0x04, 50: 0x06, 100: 0x08}
GYRO_BASE_HZ = 1100.0
ACCEL_BASE_HZ = 1125.0
BANK0, BANK2 = 0, 2


class AK09916:
    """Register map of the AK09916."""

    wia2 = UInt8(0x01, readonly=True)
    cntl2 = UInt8(0x31)
    cntl3 = UInt8(0x32)
    burst = Struct(0x10, "<B3hBB", readonly=True)  # ST1, HX, HY, HZ, TMPS (dummy), ST2

    def __init__(self, bus, address: int = AK09916_ADDRESS) -> None:
        self.regs = RegisterAccessor(bus, address)


class ICM20948(I2CImu):
    """ICM-20948 driver (accel, gyro, AK09916 magnetometer through the bypass).

    Parameters
    ----------
    bus, address, sleep, retry, bus_label
        See :class:`~gimbalkit.devices.i2c.device.I2CImu`; default address 0x69.
    accel_range_g : int
        ±2, 4, 8 or 16 g.
    gyro_range_dps : int
        ±250, 500, 1000 or 2000 °/s.
    rate_hz : float
        Requested accel/gyro rate; gyro 1100/(1 + div), accel 1125/(1 + div), nearest.
    mag : bool
        Bring up and read the magnetometer.
    mag_rate_hz : int
        10, 20, 50 or 100 Hz.
    """

    chip = "ICM-20948"
    default_address = 0x69
    axes = IDENTITY_AXES
    mag_axes = AxisMap("+x -y -z")
    uri_params = {
        "accel_range_g": integer,
        "gyro_range_dps": integer,
        "rate_hz": number,
        "mag": flag,
        "mag_rate_hz": integer,
    }

    # ---- bank 0 ---------------------------------------------------------------------------
    who_am_i = UInt8(0x00, bank=BANK0, readonly=True)
    user_ctrl = UInt8(0x03, bank=BANK0)
    pwr_mgmt_1 = UInt8(0x06, bank=BANK0)
    pwr_mgmt_2 = UInt8(0x07, bank=BANK0)
    int_pin_cfg = UInt8(0x0F, bank=BANK0)
    motion = Struct(0x2D, ">7h", bank=BANK0, readonly=True)  # ax ay az gx gy gz temp
    # ---- bank 2 ---------------------------------------------------------------------------
    gyro_smplrt_div = UInt8(0x00, bank=BANK2)
    gyro_config_1 = UInt8(0x01, bank=BANK2)
    accel_smplrt_div = Struct(0x10, ">H", bank=BANK2)  # 12 bits, high byte first
    accel_config = UInt8(0x14, bank=BANK2)

    RESET_WAIT_S = 0.100
    MAG_RESET_WAIT_S = 0.010

    def __init__(
        self,
        bus,
        address=None,
        *,
        accel_range_g: int = 4,
        gyro_range_dps: int = 500,
        rate_hz: float = 220.0,
        mag: bool = True,
        mag_rate_hz: int = 100,
        **kw,
    ) -> None:
        super().__init__(bus, address, bank_register=0x7F, bank_shift=4, **kw)
        self._acc_code, acc_lsb = code_for(ACCEL_RANGES, accel_range_g, "ICM-20948 accel range (g)")
        self._gyr_code, gyr_lsb = code_for(GYRO_RANGES, gyro_range_dps, "ICM-20948 gyro range (°/s)")
        self._mag_mode = code_for(AK09916_MODES, mag_rate_hz, "ICM-20948 magnetometer rate (Hz)")
        if not rate_hz > 0:
            raise ValueError(f"ICM-20948 rate_hz must be > 0, got {rate_hz}")
        self._gyro_div = int(min(255, max(0, round(GYRO_BASE_HZ / rate_hz) - 1)))
        self._accel_div = int(min(4095, max(0, round(ACCEL_BASE_HZ / rate_hz) - 1)))
        self.accel_range_g, self.gyro_range_dps = accel_range_g, gyro_range_dps
        self._acc_scale = STANDARD_GRAVITY / acc_lsb
        self._gyr_scale = DEG / gyr_lsb
        self.use_mag = mag
        self.ak = AK09916(bus)
        self.mag_overflows = 0
        self._last_mag: np.ndarray | None = None

    @property
    def rate_hz(self) -> float:
        return GYRO_BASE_HZ / (1 + self._gyro_div)

    @property
    def accel_rate_hz(self) -> float:
        """Configured accelerometer output rate, Hz."""
        return ACCEL_BASE_HZ / (1 + self._accel_div)

    @property
    def ranges(self) -> dict:
        r = {"gyr": self.gyro_range_dps * DEG, "acc": self.accel_range_g * STANDARD_GRAVITY}
        if self.use_mag:
            r["mag"] = AK09916_RANGE_UT
        return r

    def identify(self) -> None:
        self.check_id(0x00, self.who_am_i, (0xEA,))

    def configure(self) -> None:
        self.pwr_mgmt_1 = 0x80  # DEVICE_RESET (register bank returns to 0)
        self.sleep(self.RESET_WAIT_S)
        self.regs.forget_bank()
        self.pwr_mgmt_1 = 0x01  # wake, CLKSEL 1: PLL when ready
        self.pwr_mgmt_2 = 0x00  # accel and gyro axes on
        self.gyro_smplrt_div = self._gyro_div
        self.gyro_config_1 = (self._gyr_code << 1) | 0x01  # FS_SEL, FCHOICE = DLPF on
        self.accel_smplrt_div = self._accel_div
        self.accel_config = (self._acc_code << 1) | 0x01
        if self.use_mag:
            self.user_ctrl = 0x00  # I2C master off
            self.int_pin_cfg = 0x02  # BYPASS_EN: AK09916 appears at 0x0C
            self.configure_mag()
        self.regs.select_bank(BANK0)  # leave the chip in the data bank
        # Gyro start-up (35 ms, datasheet table 1) and two samples at the new settings.
        self.sleep(max(0.035, 2.0 / self.rate_hz))

    def configure_mag(self) -> None:
        """Soft-reset the AK09916, check WIA2, start continuous mode."""
        self.ak.cntl3 = 0x01
        self.sleep(self.MAG_RESET_WAIT_S)
        self.check_id(0x01, self.ak.wia2, (0x09,), chip="AK09916 (in ICM-20948)", address=AK09916_ADDRESS)
        self.ak.cntl2 = 0x00
        self.sleep(self.MAG_RESET_WAIT_S)
        self.ak.cntl2 = self._mag_mode

    def read_mag(self) -> np.ndarray | None:
        """Newest field, µT, sensor frame; one burst ST1..ST2 releases the sample."""
        st1, hx, hy, hz, _tmps, st2 = self.ak.burst
        if not st1 & 0x01:
            return self._last_mag
        if st2 & 0x08:  # HOFL
            self.mag_overflows += 1
            return self._last_mag
        s = AK09916_UT_PER_LSB
        self._last_mag = self.mag_axes.apply((hx * s, hy * s, hz * s))
        return self._last_mag

    def read_raw(self, t: float) -> Sample:
        ax, ay, az, gx, gy, gz, temp = self.motion
        a, g = self._acc_scale, self._gyr_scale
        acc = self.axes.apply((ax * a, ay * a, az * a))
        gyr = self.axes.apply((gx * g, gy * g, gz * g))
        mag = self.read_mag() if self.use_mag else None
        return Sample(t=t, gyr=gyr, acc=acc, mag=mag, temp=temp / 333.87 + 21.0)


__all__ = ["ICM20948", "AK09916"]
