"""Register model of the Bosch BNO055: boot time, operating modes, units, fusion output,
calibration status and the 22 offset bytes.

What it enforces (each a datasheet rule a driver must follow, recorded in
:attr:`violations` when broken): no answer (errno 121) while booting (650 ms after
power-on or a reset); settings (UNIT_SEL, offsets, axis map) and the offset registers
are accessible only in CONFIG mode; nothing but OPR_MODE should be accessed during a mode
switch (19 ms into CONFIG, 7 ms out of it).
"""

from __future__ import annotations

import math
import os

import numpy as np

from gimbalkit.quat import normalize
from gimbalsim.smbus.model import RegisterModel, SampleTimer, counts, put_i16
from gimbalsim.smbus.truth import orientation_from_vectors

CONFIG = 0x00
FUSION_MODES = {0x08, 0x09, 0x0A, 0x0B, 0x0C}
MAG_MODES = {0x02, 0x04, 0x06, 0x07, 0x09, 0x0A, 0x0B, 0x0C}
ACC_MODES = {0x01, 0x04, 0x05, 0x07, 0x08, 0x09, 0x0A, 0x0B, 0x0C}
GYR_MODES = {0x03, 0x05, 0x06, 0x07, 0x08, 0x0B, 0x0C}
CONFIG_ONLY = set(range(0x3B, 0x3D)) | {0x40, 0x41, 0x42} | set(range(0x55, 0x6B))


class BNO055Model(RegisterModel):
    """BNO055 on the fake bus.

    Parameters
    ----------
    address, truth
        See :class:`RegisterModel` (default address 0x28).
    boot_time_s : float
        Time from power-on or reset until the chip answers (datasheet: 650 ms typical).
    calibrate_after_s : float
        Seconds in a fusion mode after which CALIB_STAT reads fully calibrated and the
        offset registers hold :attr:`learned_offsets`.
    learned_offsets : bytes
        22 bytes the "calibration" produces.
    temperature_c : int
        TEMP register value, °C.
    """

    name = "BNO055"
    default_address = 0x28
    INTO_CONFIG_S = 0.019
    OUT_OF_CONFIG_S = 0.007

    def __init__(
        self,
        address=None,
        truth=None,
        *,
        boot_time_s: float = 0.65,
        calibrate_after_s: float = 2.0,
        learned_offsets: bytes | None = None,
        temperature_c: int = 26,
    ) -> None:
        self.boot_time_s = boot_time_s
        self.calibrate_after_s = calibrate_after_s
        self.learned_offsets = (
            bytes(learned_offsets)
            if learned_offsets is not None
            else bytes(
                [
                    0xF0,
                    0xFF,
                    0x12,
                    0x00,
                    0xE8,
                    0xFF,
                    0x40,
                    0x01,
                    0xC0,
                    0xFE,
                    0x20,
                    0x00,
                    0xFE,
                    0xFF,
                    0x01,
                    0x00,
                    0x00,
                    0x00,
                    0xE8,
                    0x03,
                    0x8A,
                    0x02,
                ]
            )
        )
        self.temperature_c = temperature_c
        self._timer = SampleTimer()
        self._boot_until = 0.0
        self._switch_until = -1.0
        self._fusion_since: float | None = None
        self.offsets = bytearray(22)
        self.resets = 0
        super().__init__(address, truth)
        self._boot_until = boot_time_s

    def reset_registers(self) -> None:
        self.banks = {0: bytearray(256), 1: bytearray(256)}
        self.bank = 0
        m = self.banks[0]
        m[0x00], m[0x01], m[0x02], m[0x03] = 0xA0, 0xFB, 0x32, 0x0F  # chip, acc, mag, gyr IDs
        m[0x36] = 0x0F  # ST_RESULT: all self tests passed
        m[0x3B] = 0x80  # UNIT_SEL power-on value (Android orientation)
        m[0x41], m[0x42] = 0x24, 0x00  # AXIS_MAP_CONFIG / SIGN power-on values (P1)
        self.banks[1][0x08] = 0x0D  # ACC_Config: ±4 g
        self.offsets = bytearray(22)
        self._fusion_since = None
        self._timer.reset()

    # ---- state ------------------------------------------------------------------------------
    @property
    def mode(self) -> int:
        """Current OPR_MODE code."""
        return self.banks[0][0x3D] & 0x0F

    def check_alive(self) -> None:
        if self.now() < self._boot_until:
            raise OSError(121, os.strerror(121))  # still booting: no ACK

    def _during_switch(self, what: str) -> None:
        if self.now() < self._switch_until:
            self.violation(f"{what} during an OPR_MODE switch")

    # ---- registers --------------------------------------------------------------------------
    def read_reg(self, reg: int) -> int:
        if reg == 0x07:
            return self.bank
        if self.bank == 0 and 0x55 <= reg <= 0x6A:
            if self.mode != CONFIG:
                self.violation(f"offset register 0x{reg:02X} read outside CONFIG mode")
            return self.offsets[reg - 0x55]
        if self.bank == 0 and reg == 0x35:
            return self._calib_stat()
        if self.bank == 0 and reg == 0x39:
            return 0 if self.mode == CONFIG else (5 if self.mode in FUSION_MODES else 6)
        return self.mem[reg]

    def read(self, reg: int, n: int) -> bytes:
        self._during_switch(f"read of 0x{reg:02X}")
        return super().read(reg, n)

    def write(self, reg: int, data: bytes) -> None:
        if reg != 0x3D:
            self._during_switch(f"write to 0x{reg:02X}")
        super().write(reg, data)

    def write_reg(self, reg: int, value: int) -> None:
        if reg == 0x07:
            self.bank = value & 0x01
            return
        if self.bank == 1:
            if self.mode != CONFIG:
                self.violation(f"page-1 register 0x{reg:02X} written outside CONFIG mode")
                return
            self.mem[reg] = value
            return
        if reg <= 0x3A and reg not in (0x07,):
            return  # IDs, data, status: read-only
        if reg == 0x3D:
            self._set_mode(value & 0x0F)
            return
        if reg == 0x3F:
            if value & 0x20:  # RST_SYS
                self.resets += 1
                self.reset_registers()
                self._boot_until = self.now() + self.boot_time_s
                return
            self.mem[reg] = value & 0xC1
            return
        if reg in CONFIG_ONLY and self.mode != CONFIG:
            self.violation(f"write to 0x{reg:02X} outside CONFIG mode (ignored)")
            return
        if 0x55 <= reg <= 0x6A:
            self.offsets[reg - 0x55] = value
            return
        self.mem[reg] = value

    def _set_mode(self, mode: int) -> None:
        old = self.mode
        if mode == old:
            return
        self.banks[0][0x3D] = mode
        self._switch_until = self.now() + (self.INTO_CONFIG_S if mode == CONFIG else self.OUT_OF_CONFIG_S)
        self._fusion_since = self.now() if mode in FUSION_MODES else None
        self._timer.reset()
        if mode == CONFIG:
            self.banks[0][0x08:0x34] = bytes(0x34 - 0x08)  # no outputs in CONFIG

    def _calibrated(self) -> bool:
        return self._fusion_since is not None and self.now() - self._fusion_since >= self.calibrate_after_s

    def _calib_stat(self) -> int:
        if not self._calibrated():
            return 0
        level = 3
        mag = level if self.mode in MAG_MODES else 0
        sys = level if self.mode in MAG_MODES else 0
        return (sys << 6) | (level << 4) | (level << 2) | mag

    # ---- data --------------------------------------------------------------------------------
    def update(self) -> None:
        if self._calibrated() and not any(self.offsets):
            self.offsets[:] = self.learned_offsets
        if self.mode == CONFIG:
            return
        t = self._timer.due(self.now(), 100.0)
        if t is not None:
            self.refresh(t)

    def refresh(self, t: float) -> None:
        """Write the 100 Hz outputs of the current mode for the truth at ``t``."""
        s = self.sample_truth(t)
        m = self.banks[0]
        units = m[0x3B]
        acc_lsb = 1.0 / (9.80665e-3) if units & 0x01 else 100.0  # mg or m/s²
        gyr_lsb = 900.0 if units & 0x02 else 16.0 * 180.0 / math.pi  # rad/s or °/s
        mode = self.mode
        for i in range(3):
            put_i16(m, 0x08 + 2 * i, counts(s.acc[i], acc_lsb) if mode in ACC_MODES else 0, False)
            put_i16(m, 0x0E + 2 * i, counts(s.mag[i], 16.0) if mode in MAG_MODES else 0, False)
            put_i16(m, 0x14 + 2 * i, counts(s.gyr[i], gyr_lsb) if mode in GYR_MODES else 0, False)
        if mode in FUSION_MODES:
            q = s.q
            if q is None:
                q = orientation_from_vectors(s.acc, s.mag) if mode in MAG_MODES else _tilt_only(s.acc)
            q = normalize(q)
            for i in range(4):
                put_i16(m, 0x20 + 2 * i, counts(q[i], 16384.0), False)
        else:
            m[0x20:0x28] = bytes(8)
        m[0x34] = (self.temperature_c * (2 if units & 0x10 else 1)) & 0xFF


def _tilt_only(acc) -> np.ndarray:
    """Shortest rotation taking the specific-force direction to +z (yaw left at 0)."""
    a = np.asarray(acc, float) / np.linalg.norm(acc)
    w = 1.0 + a[2]
    q = np.array([w, a[1], -a[0], 0.0]) if w > 1e-9 else np.array([0.0, 1.0, 0.0, 0.0])
    return normalize(q)
