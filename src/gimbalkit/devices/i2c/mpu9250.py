"""InvenSense MPU-9250 (and MPU-9255): MPU-6050-style accel/gyro plus an AK8963 magnetometer.

Facts used (MPU-9250 register map rev 1.6 and AK8963 datasheet):

- WHO_AM_I 0x75 = 0x71 (MPU-9250) or 0x73 (MPU-9255); 0x70 is an MPU-6500 (no magnetometer);
- accel/gyro registers, scales and big-endian layout as the MPU-6050; ACCEL_CONFIG2 0x1D
  holds the accelerometer DLPF; temperature °C = raw / 333.87 + 21;
- the AK8963 sits on the auxiliary bus at 0x0C; with INT_PIN_CFG 0x37 = 0x02 (BYPASS_EN)
  and USER_CTRL.I2C_MST_EN off it answers on the host bus; WIA 0x00 = 0x48;
- CNTL1 0x0A sequence 0x00, 0x0F (fuse-ROM access: read ASA at 0x10-0x12), 0x00, 0x16
  (16-bit output, continuous mode 2 = 100 Hz), ~100 ms between steps (conservative; the
  datasheet's minimum is 100 µs after power-down);
- adjusted = raw · ((ASA − 128)/256 + 1); 0.15 µT/LSB in 16-bit mode; data at 0x03,
  **little-endian**; ST2 0x09 must be read to release the data registers (read here in
  the same burst as ST1 and the data: 0x02-0x09); ST2 bit 3 HOFL flags an overflow.

Sensor frame: the accel/gyro axes. The AK8963's axes differ: mag X = accel Y,
mag Y = accel X, mag Z = −accel Z, i.e. the fixed signed permutation
``AxisMap("+y +x -z")`` (an improper map: the magnetometer die is mirrored).
"""

from __future__ import annotations

import numpy as np

from gimbalkit.devices.i2c.device import AxisMap, I2CDeviceError
from gimbalkit.devices.i2c.mpu6050 import MPU6050
from gimbalkit.devices.i2c.registers import RegisterAccessor, Struct, UInt8
from gimbalkit.devices.sample import Sample
from gimbalkit.devices.uri import flag

AK8963_ADDRESS = 0x0C
AK8963_WIA = 0x48
#: 16-bit output: 0.15 µT per LSB (AK8963 datasheet §8.3.11).
AK8963_UT_PER_LSB = 0.15
AK8963_RANGE_UT = 4912.0


class AK8963:
    """Register map of the AK8963 (an accessor owner, used by :class:`MPU9250`)."""

    wia = UInt8(0x00, readonly=True)
    cntl1 = UInt8(0x0A)
    asa = Struct(0x10, "<3B", readonly=True)  # fuse ROM, readable in mode 0x0F
    burst = Struct(0x02, "<B3hB", readonly=True)  # ST1, HX, HY, HZ (little-endian), ST2

    MODE_POWER_DOWN = 0x00
    MODE_FUSE_ROM = 0x0F
    MODE_CONT2_16BIT = 0x16  # BIT = 1 (16-bit) | MODE = 0110 (continuous, 100 Hz)
    RATE_HZ = 100.0

    def __init__(self, bus, address: int = AK8963_ADDRESS) -> None:
        self.regs = RegisterAccessor(bus, address)


class MPU9250(MPU6050):
    """MPU-9250 driver with the AK8963 magnetometer through the bypass.

    Parameters
    ----------
    bus, address, sleep, retry, bus_label, accel_range_g, gyro_range_dps, rate_hz, dlpf
        As :class:`~gimbalkit.devices.i2c.mpu6050.MPU6050`.
    mag : bool
        Bring up and read the magnetometer (default True).

    Attributes
    ----------
    asa : tuple of 3 float
        Sensitivity factors (ASA − 128)/256 + 1 read from the fuse ROM at init.
    mag_overflows : int
        Samples whose ST2.HOFL flagged a magnetic overflow (their mag is the previous one).
    """

    chip = "MPU-9250"
    expected_ids = (0x71, 0x73)
    mag_axes = AxisMap("+y +x -z")
    uri_params = {**MPU6050.uri_params, "mag": flag}

    accel_config2 = UInt8(0x1D)
    MAG_STEP_WAIT_S = 0.100

    def __init__(self, bus, address=None, *, mag: bool = True, **kw) -> None:
        super().__init__(bus, address, **kw)
        self.use_mag = mag
        self.ak = AK8963(bus)
        self.asa: tuple[float, ...] = (1.0, 1.0, 1.0)
        self.mag_overflows = 0
        self._last_mag: np.ndarray | None = None
        self._mag_scale: tuple[float, ...] = (AK8963_UT_PER_LSB,) * 3

    @property
    def ranges(self) -> dict:
        r = super().ranges
        if self.use_mag:
            r["mag"] = AK8963_RANGE_UT
        return r

    def temperature(self, raw: int) -> float:
        """Die temperature, °C (MPU-9250: raw / 333.87 + 21)."""
        return raw / 333.87 + 21.0

    def configure(self) -> None:
        self.reset_and_wake()
        self.configure_motion()
        self.accel_config2 = self._dlpf  # accel DLPF about the gyro's bandwidth
        if self.use_mag:
            self.user_ctrl = 0x00  # I2C master off, so the bypass can be used
            self.int_pin_cfg = 0x02  # BYPASS_EN: AK8963 appears at 0x0C
            self.configure_mag()
        self.settle()

    def configure_mag(self) -> None:
        """WIA check, fuse-ROM ASA read, then 16-bit continuous 100 Hz mode."""
        wia = self.ak.wia
        self.check_id(0x00, wia, (AK8963_WIA,), chip="AK8963 (in MPU-9250)", address=AK8963_ADDRESS)
        ak = self.ak
        ak.cntl1 = AK8963.MODE_POWER_DOWN
        self.sleep(self.MAG_STEP_WAIT_S)
        ak.cntl1 = AK8963.MODE_FUSE_ROM
        self.sleep(self.MAG_STEP_WAIT_S)
        raw_asa = ak.asa
        if all(a in (0x00, 0xFF) for a in raw_asa):
            raise I2CDeviceError(
                f"AK8963 at 0x{AK8963_ADDRESS:02X}: fuse ROM reads "
                f"{raw_asa}, not sensitivity adjustment values"
            )
        # AK8963 datasheet §8.3.11: Hadj = H · ((ASA − 128) · 0.5 / 128 + 1).
        self.asa = tuple((a - 128) / 256.0 + 1.0 for a in raw_asa)
        self._mag_scale = tuple(AK8963_UT_PER_LSB * f for f in self.asa)
        ak.cntl1 = AK8963.MODE_POWER_DOWN
        self.sleep(self.MAG_STEP_WAIT_S)
        ak.cntl1 = AK8963.MODE_CONT2_16BIT
        self.sleep(self.MAG_STEP_WAIT_S)

    def read_mag(self) -> np.ndarray | None:
        """The newest magnetic field, µT, sensor frame (the previous one if none is new).

        One burst ST1..ST2 (0x02-0x09): reading ST2 releases the data registers.
        """
        st1, hx, hy, hz, st2 = self.ak.burst
        if not st1 & 0x01:
            return self._last_mag  # DRDY clear: no new measurement since last read
        if st2 & 0x08:  # HOFL: |H| beyond the ±4912 µT range
            self.mag_overflows += 1
            return self._last_mag
        sx, sy, sz = self._mag_scale
        self._last_mag = self.mag_axes.apply((hx * sx, hy * sy, hz * sz))
        return self._last_mag

    def read_raw(self, t: float) -> Sample:
        acc, gyr, temp = self.read_motion()
        mag = self.read_mag() if self.use_mag else None
        return Sample(t=t, gyr=gyr, acc=acc, mag=mag, temp=temp)


__all__ = ["MPU9250", "AK8963"]
