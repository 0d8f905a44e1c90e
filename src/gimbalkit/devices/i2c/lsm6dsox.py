"""ST LSM6DSOX 6-axis IMU, alone or combined with a LIS3MDL magnetometer.

Facts used (LSM6DSOX datasheet DS12814, tables 2 and 3):

- address 0x6A (SA0 low) or 0x6B; WHO_AM_I 0x0F = 0x6C;
- CTRL1_XL 0x10: ODR_XL bits 7:4, FS_XL bits 3:2 with the codes **out of order**:
  0 ±2 g, 1 ±16 g, 2 ±4 g, 3 ±8 g; sensitivity 0.061/0.122/0.244/0.488 mg/LSB;
- CTRL2_G 0x11: ODR_G bits 7:4, FS_G bits 3:2 (0 ±250, 1 ±500, 2 ±1000, 3 ±2000 °/s),
  FS_125 bit 1; sensitivity 4.375/8.75/17.5/35/70 m°/s per LSB for ±125 ... ±2000 °/s;
- ODR codes 1 = 12.5 Hz, 2 = 26, 3 = 52, 4 = 104, ... 10 = 6.66 kHz;
- CTRL3_C 0x12: BDU bit 6 (set: the two bytes of an output come from one sample),
  IF_INC bit 2 (auto-increment, on by default), SW_RESET bit 0 (self-clearing);
- OUT_TEMP 0x20 (°C = raw / 256 + 25), gyro 0x22, accel 0x28, all little-endian.

Sensor frame: the LSM6DSOX's own axes (identity map). With a LIS3MDL (``lsm6dsox+lis3mdl``)
the field is brought into the same frame by the LIS3MDL's own axis map.
"""

from __future__ import annotations

from gimbalkit.devices.i2c.device import DEG, IDENTITY_AXES, STANDARD_GRAVITY, I2CImu
from gimbalkit.devices.i2c.lis3mdl import LIS3MDL
from gimbalkit.devices.i2c.registers import Struct, UInt8, code_for
from gimbalkit.devices.sample import Sample
from gimbalkit.devices.uri import integer, number

WHO_AM_I = 0x6C
#: full scale (g) -> (FS_XL code, mg per LSB); note the code order 0, 2, 3, 1.
ACCEL_RANGES = {2: (0, 0.061), 4: (2, 0.122), 8: (3, 0.244), 16: (1, 0.488)}
#: full scale (°/s) -> ((FS_G code, FS_125 bit), m°/s per LSB)
GYRO_RANGES = {
    125: ((0, 1), 4.375),
    250: ((0, 0), 8.75),
    500: ((1, 0), 17.5),
    1000: ((2, 0), 35.0),
    2000: ((3, 0), 70.0),
}
#: output data rate (Hz) -> ODR code
ODR_CODES = {
    12.5: 1,
    26.0: 2,
    52.0: 3,
    104.0: 4,
    208.0: 5,
    416.0: 6,
    833.0: 7,
    1666.0: 8,
    3333.0: 9,
    6666.0: 10,
}


class LSM6DSOX(I2CImu):
    """LSM6DSOX driver, optionally reading a LIS3MDL into the same samples.

    Parameters
    ----------
    bus, address, sleep, retry, bus_label
        See :class:`~gimbalkit.devices.i2c.device.I2CImu`; default address 0x6A.
    accel_range_g : int
        ±2, 4, 8 or 16 g.
    gyro_range_dps : int
        ±125, 250, 500, 1000 or 2000 °/s.
    rate_hz : float
        Nearest of the ODR table (12.5 Hz ... 6.66 kHz), for both accel and gyro.
    magnetometer : LIS3MDL or None
        A companion magnetometer on the same bus.
    """

    chip = "LSM6DSOX"
    default_address = 0x6A
    axes = IDENTITY_AXES
    uri_params = {"accel_range_g": integer, "gyro_range_dps": integer, "rate_hz": number}

    who_am_i = UInt8(0x0F, readonly=True)
    ctrl1_xl = UInt8(0x10)
    ctrl2_g = UInt8(0x11)
    ctrl3_c = UInt8(0x12)
    motion = Struct(0x20, "<7h", readonly=True)  # temp, gx gy gz, ax ay az

    CTRL3_BDU_IF_INC = 0x44
    RESET_POLL_S = 0.001

    def __init__(
        self,
        bus,
        address=None,
        *,
        accel_range_g: int = 4,
        gyro_range_dps: int = 500,
        rate_hz: float = 208.0,
        magnetometer: LIS3MDL | None = None,
        **kw,
    ) -> None:
        super().__init__(bus, address, **kw)
        self._acc_code, mg = code_for(ACCEL_RANGES, accel_range_g, "LSM6DSOX accel range (g)")
        (self._gyr_code, self._fs125), mdps = code_for(
            GYRO_RANGES, gyro_range_dps, "LSM6DSOX gyro range (°/s)"
        )
        if not rate_hz > 0:
            raise ValueError(f"LSM6DSOX rate_hz must be > 0, got {rate_hz}")
        self._odr = min(ODR_CODES, key=lambda r: abs(r - rate_hz))
        self.accel_range_g, self.gyro_range_dps = accel_range_g, gyro_range_dps
        self._acc_scale = mg * 1e-3 * STANDARD_GRAVITY
        self._gyr_scale = mdps * 1e-3 * DEG
        self.magnetometer = magnetometer
        if magnetometer is not None:
            self.chip = "LSM6DSOX+LIS3MDL"

    @property
    def rate_hz(self) -> float:
        return self._odr

    @property
    def ranges(self) -> dict:
        r = {"gyr": self.gyro_range_dps * DEG, "acc": self.accel_range_g * STANDARD_GRAVITY}
        if self.magnetometer is not None:
            r["mag"] = self.magnetometer.range_ut
        return r

    def identify(self) -> None:
        self.check_id(0x0F, self.who_am_i, (WHO_AM_I,), chip="LSM6DSOX")
        if self.magnetometer is not None:
            self.magnetometer.identify(self.bus_label)

    def configure(self) -> None:
        self.ctrl3_c = 0x01  # SW_RESET, clears itself when done
        for _ in range(10):
            self.sleep(self.RESET_POLL_S)
            if not self.ctrl3_c & 0x01:
                break
        self.ctrl3_c = self.CTRL3_BDU_IF_INC
        odr = ODR_CODES[self._odr]
        self.ctrl1_xl = (odr << 4) | (self._acc_code << 2)
        self.ctrl2_g = (odr << 4) | (self._gyr_code << 2) | (self._fs125 << 1)
        if self.magnetometer is not None:
            self.magnetometer.configure(self.sleep)
        # Gyro turn-on takes tens of ms (70 ms waited, a margin) before trusted samples.
        self.sleep(max(0.070, 2.0 / self.rate_hz))

    def read_raw(self, t: float) -> Sample:
        temp, gx, gy, gz, ax, ay, az = self.motion
        a, g = self._acc_scale, self._gyr_scale
        acc = self.axes.apply((ax * a, ay * a, az * a))
        gyr = self.axes.apply((gx * g, gy * g, gz * g))
        mag = self.magnetometer.read_field() if self.magnetometer is not None else None
        return Sample(t=t, gyr=gyr, acc=acc, mag=mag, temp=temp / 256.0 + 25.0)


__all__ = ["LSM6DSOX", "ACCEL_RANGES", "GYRO_RANGES", "ODR_CODES"]
