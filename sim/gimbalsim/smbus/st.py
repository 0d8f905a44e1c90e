"""Register models of the ST LSM6DSOX (accel + gyro) and LIS3MDL (magnetometer).

Both are little-endian. The LSM6DSOX auto-increments while CTRL3_C.IF_INC is set (power-on
default) and honours BDU: with BDU set, once the low byte of an output was read the pair
stays frozen until its high byte is read. The LIS3MDL follows its datasheet's §5.1.1
strictly: a multi-byte transfer auto-increments only when the sub-address MSb is set;
without it every byte comes from the same register (the real part's behaviour is
not confirmed on hardware, so the stricter reading is modelled).
"""

from __future__ import annotations

import math

from gimbalsim.smbus.model import RegisterModel, SampleTimer, counts, put_i16
from gimbalsim.smbus.truth import STANDARD_GRAVITY

DEG = math.pi / 180.0
#: FS_XL code -> mg/LSB (codes out of order: 0 ±2 g, 1 ±16 g, 2 ±4 g, 3 ±8 g)
LSM_ACCEL_MG = {0: 0.061, 1: 0.488, 2: 0.122, 3: 0.244}
#: FS_G code -> m°/s per LSB
LSM_GYRO_MDPS = {0: 8.75, 1: 17.5, 2: 35.0, 3: 70.0}
LSM_ODR_HZ = {
    1: 12.5,
    2: 26.0,
    3: 52.0,
    4: 104.0,
    5: 208.0,
    6: 416.0,
    7: 833.0,
    8: 1666.0,
    9: 3333.0,
    10: 6666.0,
}
LIS_LSB_PER_GAUSS = (6842.0, 3421.0, 2281.0, 1711.0)
LIS_ODR_HZ = (0.625, 1.25, 2.5, 5.0, 10.0, 20.0, 40.0, 80.0)


class LSM6DSOXModel(RegisterModel):
    """LSM6DSOX: WHO_AM_I 0x6C, CTRL1_XL/CTRL2_G ranges and rates, CTRL3_C BDU/IF_INC/reset.

    Accelerometer and gyro are modelled at the gyro's ODR (the driver sets both equal).
    """

    name = "LSM6DSOX"
    default_address = 0x6A
    OUT_FIRST, OUT_LAST = 0x20, 0x2D

    def __init__(self, address=None, truth=None, *, temperature_c: float = 25.0) -> None:
        self.temperature_c = temperature_c
        self._timer = SampleTimer()
        self._frozen = False
        super().__init__(address, truth)

    def reset_registers(self) -> None:
        super().reset_registers()
        self.mem[0x0F] = 0x6C
        self.mem[0x12] = 0x04  # CTRL3_C: IF_INC set at power-on
        self._timer.reset()
        self._frozen = False

    def next_reg(self, start: int, i: int) -> int:
        return (start + i) & 0xFF if self.mem[0x12] & 0x04 else start

    def write_reg(self, reg: int, value: int) -> None:
        if reg == 0x0F or self.OUT_FIRST <= reg <= self.OUT_LAST:
            return  # read-only
        if reg == 0x12 and value & 0x01:  # SW_RESET: registers to defaults
            self.reset_registers()
            return
        self.mem[reg] = value
        if reg in (0x10, 0x11):
            self._timer.reset()

    def read(self, reg: int, n: int) -> bytes:
        data = super().read(reg, n)
        last = self.next_reg(reg, n - 1)
        if self.mem[0x12] & 0x40 and self.OUT_FIRST <= last <= self.OUT_LAST:
            self._frozen = (last - self.OUT_FIRST) % 2 == 0  # stopped after a low byte
        else:
            self._frozen = False
        return data

    def update(self) -> None:
        if self._frozen:
            return
        odr = LSM_ODR_HZ.get(self.mem[0x11] >> 4)
        if odr is None:
            return  # gyro powered down
        t = self._timer.due(self.now(), odr)
        if t is not None:
            self.refresh(t)

    def refresh(self, t: float) -> None:
        s = self.sample_truth(t)
        acc_lsb = 1.0 / (LSM_ACCEL_MG[(self.mem[0x10] >> 2) & 3] * 1e-3 * STANDARD_GRAVITY)
        if self.mem[0x11] & 0x02:
            mdps = 4.375  # FS_125
        else:
            mdps = LSM_GYRO_MDPS[(self.mem[0x11] >> 2) & 3]
        gyr_lsb = 1.0 / (mdps * 1e-3 * DEG)
        accel_on = (self.mem[0x10] >> 4) != 0
        put_i16(self.mem, 0x20, counts(self.temperature_c - 25.0, 256.0), False)
        for i in range(3):
            put_i16(self.mem, 0x22 + 2 * i, counts(s.gyr[i], gyr_lsb), False)
            put_i16(self.mem, 0x28 + 2 * i, counts(s.acc[i], acc_lsb) if accel_on else 0, False)


class LIS3MDLModel(RegisterModel):
    """LIS3MDL: WHO_AM_I 0x3D, FS in CTRL_REG2, DO rate in CTRL_REG1, MD in CTRL_REG3.

    Parameters
    ----------
    axes_from_sensor : tuple of (index, sign)
        Native axis i = sign · sensor axis index (identity: parallel to the paired IMU).
    """

    name = "LIS3MDL"
    default_address = 0x1C

    def __init__(self, address=None, truth=None, *, axes_from_sensor=((0, 1.0), (1, 1.0), (2, 1.0))) -> None:
        self.axes_from_sensor = tuple(axes_from_sensor)
        self._timer = SampleTimer()
        super().__init__(address, truth)

    def reset_registers(self) -> None:
        super().reset_registers()
        self.mem[0x0F] = 0x3D
        self.mem[0x20] = 0x10  # CTRL_REG1 power-on: DO = 4 (10 Hz)
        self.mem[0x22] = 0x03  # CTRL_REG3 power-on: power-down
        self._timer.reset()

    def next_reg(self, start: int, i: int) -> int:
        if start & 0x80:
            return ((start & 0x7F) + i) & 0x7F
        return start & 0x7F

    def write_reg(self, reg: int, value: int) -> None:
        if reg == 0x0F or 0x27 <= reg <= 0x2F:
            return
        if reg == 0x21 and value & 0x04:  # SOFT_RST
            self.reset_registers()
            return
        self.mem[reg] = value
        if reg in (0x20, 0x22):
            self._timer.reset()

    def read_reg(self, reg: int) -> int:
        value = self.mem[reg]
        if reg == 0x2D:  # reading OUT_Z_H completes a sample
            self.mem[0x27] &= ~0x08 & 0xFF
        return value

    def update(self) -> None:
        if self.mem[0x22] & 0x03 != 0:  # not in continuous conversion
            return
        t = self._timer.due(self.now(), LIS_ODR_HZ[(self.mem[0x20] >> 2) & 7])
        if t is None:
            return
        s = self.sample_truth(t)
        lsb = LIS_LSB_PER_GAUSS[(self.mem[0x21] >> 5) & 3] / 100.0  # per µT
        for axis, (idx, sign) in enumerate(self.axes_from_sensor):
            put_i16(self.mem, 0x28 + 2 * axis, counts(sign * s.mag[idx], lsb), False)
        self.mem[0x27] |= 0x08  # ZYXDA
