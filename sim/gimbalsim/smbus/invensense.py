"""Register models of InvenSense IMUs and their Asahi Kasei magnetometers.

MPU-6050, MPU-9250 (+ AK8963 behind its bypass), ICM-20948 (+ AK09916, register banks).
Scales and layouts follow the chips' datasheets and register maps; the truth arrives
in gimbalkit's sensor frame and is turned into each chip's native axes here.
"""

from __future__ import annotations

import math
import os

from gimbalsim.smbus.model import RegisterModel, SampleTimer, counts, put_i16
from gimbalsim.smbus.truth import STANDARD_GRAVITY

DEG = math.pi / 180.0
#: FS_SEL code -> LSB per g / LSB per °/s (MPU-6050 register map; the same on 9250/20948).
ACCEL_LSB_PER_G = (16384.0, 8192.0, 4096.0, 2048.0)
GYRO_LSB_PER_DPS = (131.0, 65.5, 32.8, 16.4)


def _nack() -> OSError:
    return OSError(121, os.strerror(121))


class MPU6050Model(RegisterModel):
    """MPU-6050: reset/sleep semantics, DLPF + divider rate, big-endian data at 0x3B.

    Parameters
    ----------
    address, truth
        See :class:`RegisterModel` (default address 0x68).
    temperature_c : float
        Die temperature the model reports, °C.
    """

    name = "MPU-6050"
    default_address = 0x68
    WHO_AM_I = 0x68
    RESET_WAIT_S = 0.100
    DATA = 0x3B

    def __init__(self, address=None, truth=None, *, temperature_c: float = 25.0) -> None:
        self.temperature_c = temperature_c
        self._timer = SampleTimer()
        self._reset_until = -1.0
        super().__init__(address, truth)

    def reset_registers(self) -> None:
        super().reset_registers()
        self.mem[0x6B] = 0x40  # PWR_MGMT_1: SLEEP set at power-on/reset
        self.mem[0x75] = self.WHO_AM_I
        self._timer.reset()

    # -- semantics --------------------------------------------------------------------------
    @property
    def asleep(self) -> bool:
        """SLEEP bit of PWR_MGMT_1."""
        return bool(self.mem[0x6B] & 0x40)

    def rate_hz(self) -> float:
        """Output rate from CONFIG.DLPF_CFG and SMPLRT_DIV (1 kHz base with DLPF, else 8 kHz)."""
        dlpf = self.mem[0x1A] & 0x07
        base = 1000.0 if 1 <= dlpf <= 6 else 8000.0
        return base / (1 + self.mem[0x19])

    def write_reg(self, reg: int, value: int) -> None:
        if self.now() < self._reset_until:
            self.violation(f"write 0x{value:02X} to 0x{reg:02X} during the 100 ms after DEVICE_RESET (lost)")
            return
        if reg == 0x75:
            return  # WHO_AM_I is read-only
        if reg == 0x6B and value & 0x80:
            self.reset_registers()
            self._reset_until = self.now() + self.RESET_WAIT_S
            return
        self.mem[reg] = value
        if reg in (0x19, 0x1A):
            self._timer.reset()

    def update(self) -> None:
        t = self._timer.due(self.now(), self.rate_hz())
        if t is not None:
            self.refresh(t)

    def refresh(self, t: float) -> None:
        """Latch the sample due at ``t`` into the data registers."""
        base = self.DATA
        if self.asleep:
            self.mem[base : base + 14] = bytes(14)  # asleep: no conversions
            return
        s = self.sample_truth(t)
        a_lsb = ACCEL_LSB_PER_G[(self.mem[0x1C] >> 3) & 3] / STANDARD_GRAVITY
        g_lsb = GYRO_LSB_PER_DPS[(self.mem[0x1B] >> 3) & 3] / DEG
        for i in range(3):
            put_i16(self.mem, base + 2 * i, counts(s.acc[i], a_lsb), True)
            put_i16(self.mem, base + 8 + 2 * i, counts(s.gyr[i], g_lsb), True)
        put_i16(self.mem, base + 6, self.temperature_raw(), True)

    def temperature_raw(self) -> int:
        """TEMP_OUT for :attr:`temperature_c` (°C = raw / 340 + 36.53)."""
        return counts(self.temperature_c - 36.53, 340.0)


class AKMagnetometerModel(RegisterModel):
    """Common behaviour of the AK8963 and AK09916: modes, DRDY/DOR, ST2 data protection.

    A measurement lands in the output registers at the mode's rate unless a read of the
    data is in progress (a data register was read and ST2 not yet): then it is skipped and
    DOR set. Reading ST2 ends the read, clears DRDY and releases the registers.
    """

    WIA_REGS: dict[int, int] = {}
    ST1, HXL, ST2 = 0, 0, 0
    MODE_REG = 0
    MODE_RATES: dict[int, float] = {}
    UT_PER_LSB = 0.15
    #: native axis i = sign * sensor axis idx (the inverse of the driver's axis map)
    NATIVE_FROM_SENSOR = ((0, 1.0), (1, 1.0), (2, 1.0))
    default_address = 0x0C

    def __init__(self, address=None, truth=None, *, gate=None) -> None:
        self.gate = gate
        self._next_meas: float | None = None
        self._locked = False
        super().__init__(address, truth)

    def reset_registers(self) -> None:
        super().reset_registers()
        for reg, value in self.WIA_REGS.items():
            self.mem[reg] = value
        self._mode = 0
        # Power-down since power-on (or since this soft reset).
        self._mode_since = self.now() if self.bus is not None else float("-inf")
        self._next_meas = None
        self._locked = False

    def check_alive(self) -> None:
        if self.gate is not None and not self.gate():
            raise _nack()  # behind a closed bypass switch nobody answers

    def mode_value(self, value: int) -> int:
        """The operating-mode part of a mode-register write."""
        return value & 0x1F

    def set_mode(self, value: int) -> None:
        mode = self.mode_value(value)
        now = self.now()
        if mode != 0 and self._mode != 0:
            self.violation(
                f"mode 0x{mode:02X} set from mode 0x{self._mode:02X} without power-down first (ignored)"
            )
            return
        if mode != 0 and now - self._mode_since < 100e-6:
            self.violation(
                f"mode 0x{mode:02X} set {1e6 * (now - self._mode_since):.0f} µs "
                "after power-down; the datasheet asks for ≥ 100 µs"
            )
        self._mode = mode
        self._mode_since = now
        rate = self.MODE_RATES.get(mode)
        self._next_meas = None if rate is None else now + 1.0 / rate

    def update(self) -> None:
        rate = self.MODE_RATES.get(self._mode)
        if rate is None or self._next_meas is None:
            return
        now = self.now()
        if now < self._next_meas:
            return
        n = math.floor((now - self._next_meas) * rate) + 1
        t_last = self._next_meas + (n - 1) / rate
        self._next_meas += n / rate
        st1 = self.mem[self.ST1]
        if self._locked:
            self.mem[self.ST1] = st1 | 0x02  # DOR: a measurement was skipped
            return
        if st1 & 0x01 or n > 1:
            st1 |= 0x02  # previous data never read: overrun
        self.measure(t_last)
        self.mem[self.ST1] = st1 | 0x01  # DRDY

    def lsb_per_ut(self) -> float:
        return 1.0 / self.UT_PER_LSB

    def sensitivity_gain(self, axis: int) -> float:
        """Factor between the true field and the raw output (the AK8963's ASA)."""
        return 1.0

    def measure(self, t: float) -> None:
        s = self.sample_truth(t)
        overflow = False
        lsb = self.lsb_per_ut()
        for axis, (idx, sign) in enumerate(self.NATIVE_FROM_SENSOR):
            field = sign * s.mag[idx]
            raw = counts(field / self.sensitivity_gain(axis), lsb)
            if abs(field) > 4912.0:  # ±4912 µT measurement range
                overflow = True
            put_i16(self.mem, self.HXL + 2 * axis, raw, False)  # little-endian
        self.mem[self.ST2] = (self.mem[self.ST2] & ~0x08 & 0xFF) | (0x08 if overflow else 0)

    def read_reg(self, reg: int) -> int:
        value = self.mem[reg]
        if self.HXL <= reg < self.HXL + 6:
            self._locked = True
        elif reg == self.ST2:
            self._locked = False
            self.mem[self.ST1] &= ~0x03 & 0xFF  # DRDY and DOR clear on ST2 read
        return value


class AK8963Model(AKMagnetometerModel):
    """AK8963 (inside the MPU-9250): fuse ROM with ASA, 14/16-bit output, CNTL1 modes.

    Parameters
    ----------
    asa : tuple of 3 ints
        Sensitivity adjustment values in the fuse ROM (0x10-0x12); the output is the field
        divided by ((ASA − 128)/256 + 1), so the datasheet's correction restores it.
    """

    name = "AK8963"
    WIA_REGS = {0x00: 0x48}
    ST1, HXL, ST2 = 0x02, 0x03, 0x09
    MODE_REG = 0x0A
    MODE_RATES = {0x02: 8.0, 0x06: 100.0}
    # AK8963 axes in the MPU-9250: mag X = accel Y, mag Y = accel X, mag Z = −accel Z.
    NATIVE_FROM_SENSOR = ((1, 1.0), (0, 1.0), (2, -1.0))

    def __init__(self, address=None, truth=None, *, gate=None, asa=(176, 177, 165)) -> None:
        self.asa = tuple(int(a) for a in asa)
        self._bit16 = False
        super().__init__(address, truth, gate=gate)

    def reset_registers(self) -> None:
        super().reset_registers()
        self._bit16 = False

    def mode_value(self, value: int) -> int:
        return value & 0x0F

    def lsb_per_ut(self) -> float:
        # BIT = 1: 16-bit output, 0.15 µT/LSB; BIT = 0: 14-bit, 0.6 µT/LSB.
        return 1.0 / (0.15 if self._bit16 else 0.6)

    def sensitivity_gain(self, axis: int) -> float:
        return (self.asa[axis] - 128) / 256.0 + 1.0

    def write_reg(self, reg: int, value: int) -> None:
        if reg == 0x0A:  # CNTL1
            self._bit16 = bool(value & 0x10)
            self.set_mode(value)
            self.mem[reg] = (value & 0x10) | self._mode
        elif reg == 0x0B and value & 0x01:  # CNTL2 SRST
            self.reset_registers()
        elif reg in (0x0C, 0x0F):  # ASTC, I2CDIS
            self.mem[reg] = value
        # everything else (WIA, data, fuse ROM) is read-only

    def read_reg(self, reg: int) -> int:
        if 0x10 <= reg <= 0x12:
            # The fuse ROM is only readable in fuse-ROM access mode (CNTL1 MODE = 0x0F).
            return self.asa[reg - 0x10] if self._mode == 0x0F else 0
        if reg == self.ST2:
            value = super().read_reg(reg)
            return (value & 0x08) | (0x10 if self._bit16 else 0)  # HOFL, BITM
        return super().read_reg(reg)


class AK09916Model(AKMagnetometerModel):
    """AK09916 (inside the ICM-20948): WIA2 0x09, CNTL2 0x31 modes, ST2 at 0x18."""

    name = "AK09916"
    WIA_REGS = {0x00: 0x48, 0x01: 0x09}
    ST1, HXL, ST2 = 0x10, 0x11, 0x18
    MODE_REG = 0x31
    MODE_RATES = {0x02: 10.0, 0x04: 20.0, 0x06: 50.0, 0x08: 100.0}
    # AK09916 axes relative to the ICM-20948 accel/gyro: x same, y and z inverted.
    NATIVE_FROM_SENSOR = ((0, 1.0), (1, -1.0), (2, -1.0))

    def write_reg(self, reg: int, value: int) -> None:
        if reg == 0x31:  # CNTL2
            self.set_mode(value)
            self.mem[reg] = self._mode
        elif reg == 0x32 and value & 0x01:  # CNTL3 SRST
            self.reset_registers()


class MPU9250Model(MPU6050Model):
    """MPU-9250: MPU-6050-compatible motion registers plus an AK8963 behind the bypass.

    The AK8963 answers at 0x0C only while INT_PIN_CFG.BYPASS_EN (0x37 bit 1) is set and
    USER_CTRL.I2C_MST_EN (0x6A bit 5) is clear; a reset of the MPU closes the bypass.

    Parameters
    ----------
    who_am_i : int
        0x71 (MPU-9250) or 0x73 (MPU-9255).
    asa : tuple of 3 ints
        The AK8963's fuse-ROM sensitivity adjustment values.
    """

    name = "MPU-9250"

    def __init__(
        self,
        address=None,
        truth=None,
        *,
        temperature_c: float = 25.0,
        who_am_i: int = 0x71,
        asa=(176, 177, 165),
    ) -> None:
        self.WHO_AM_I = who_am_i
        super().__init__(address, truth, temperature_c=temperature_c)
        self.mag = AK8963Model(truth=self.truth, gate=self.bypass_open, asa=asa)

    def attach(self, bus) -> None:
        super().attach(bus)
        bus.attach(self.mag)

    def bypass_open(self) -> bool:
        """Whether the auxiliary bus is switched through to the host bus."""
        return bool(self.mem[0x37] & 0x02) and not self.mem[0x6A] & 0x20

    def temperature_raw(self) -> int:
        # MPU-9250: °C = (TEMP_OUT − RoomTemp_Offset) / 333.87 + 21, offset 0.
        return counts(self.temperature_c - 21.0, 333.87)


class ICM20948Model(RegisterModel):
    """ICM-20948: four register banks selected by REG_BANK_SEL 0x7F, AK09916 via bypass.

    Bank 0: WHO_AM_I 0x00 = 0xEA, USER_CTRL 0x03, PWR_MGMT_1 0x06, INT_PIN_CFG 0x0F,
    accel 0x2D, gyro 0x33, temperature 0x39 (big-endian). Bank 2: GYRO_SMPLRT_DIV 0x00,
    GYRO_CONFIG_1 0x01 (FS bits 2:1), ACCEL_SMPLRT_DIV 0x10-0x11 (12 bits), ACCEL_CONFIG
    0x14 (FS bits 2:1).
    """

    name = "ICM-20948"
    default_address = 0x69

    def __init__(self, address=None, truth=None, *, temperature_c: float = 25.0) -> None:
        self.temperature_c = temperature_c
        self._timer = SampleTimer()
        super().__init__(address, truth)
        self.mag = AK09916Model(truth=self.truth, gate=self.bypass_open)

    def reset_registers(self) -> None:
        self.banks = {b: bytearray(256) for b in range(4)}
        self.bank = 0
        self.banks[0][0x00] = 0xEA
        self.banks[0][0x06] = 0x41  # PWR_MGMT_1: SLEEP, CLKSEL 1
        self.banks[2][0x01] = 0x01  # GYRO_CONFIG_1 reset value
        self.banks[2][0x14] = 0x01  # ACCEL_CONFIG reset value
        self._timer.reset()

    def attach(self, bus) -> None:
        super().attach(bus)
        bus.attach(self.mag)

    def bypass_open(self) -> bool:
        b0 = self.banks[0]
        return bool(b0[0x0F] & 0x02) and not b0[0x03] & 0x20

    def gyro_rate_hz(self) -> float:
        return 1100.0 / (1 + self.banks[2][0x00])

    def accel_rate_hz(self) -> float:
        div = ((self.banks[2][0x10] & 0x0F) << 8) | self.banks[2][0x11]
        return 1125.0 / (1 + div)

    def read_reg(self, reg: int) -> int:
        if reg == 0x7F:
            return self.bank << 4
        return self.mem[reg]

    def write_reg(self, reg: int, value: int) -> None:
        if reg == 0x7F:
            self.bank = (value >> 4) & 0x03
            return
        if self.bank == 0 and reg == 0x00:
            return  # WHO_AM_I read-only
        if self.bank == 0 and reg == 0x06 and value & 0x80:
            self.reset_registers()  # DEVICE_RESET; bank returns to 0
            return
        self.mem[reg] = value
        if self.bank == 2:
            self._timer.reset()

    def update(self) -> None:
        t = self._timer.due(self.now(), self.gyro_rate_hz())
        if t is not None:
            self.refresh(t)

    def refresh(self, t: float) -> None:
        b0, b2 = self.banks[0], self.banks[2]
        if b0[0x06] & 0x40:
            b0[0x2D:0x3B] = bytes(14)
            return
        s = self.sample_truth(t)
        a_lsb = ACCEL_LSB_PER_G[(b2[0x14] >> 1) & 3] / STANDARD_GRAVITY
        g_lsb = GYRO_LSB_PER_DPS[(b2[0x01] >> 1) & 3] / DEG
        for i in range(3):
            put_i16(b0, 0x2D + 2 * i, counts(s.acc[i], a_lsb), True)
            put_i16(b0, 0x33 + 2 * i, counts(s.gyr[i], g_lsb), True)
        # °C = (TEMP_OUT − RoomTemp_Offset) / 333.87 + 21 (datasheet §11.24), offset 0.
        put_i16(b0, 0x39, counts(self.temperature_c - 21.0, 333.87), True)
