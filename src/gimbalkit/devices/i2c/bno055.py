"""Bosch BNO055: 9-axis IMU with its own fusion processor.

Facts used (BNO055 datasheet BST-BNO055-DS000):

- address 0x28 (COM3 low) or 0x29; CHIP_ID 0x00 = 0xA0; boots in up to 850 ms after
  power-on or a reset (SYS_TRIGGER 0x3F bit 5), not answering meanwhile;
- OPR_MODE 0x3D: 0x00 CONFIG, 0x07 AMG (raw accel/mag/gyro, no fusion), 0x08 IMU
  (accel+gyro fusion), 0x0B NDOF_FMC_OFF, 0x0C NDOF (9-axis fusion); a switch into CONFIG
  takes 19 ms and out of it 7 ms (waited here as 20 ms and 10 ms);
- settings (UNIT_SEL 0x3B, the offsets) are writable only in CONFIG mode;
- UNIT_SEL = 0x02: accel m/s² (1 m/s² = 100 LSB), gyro rad/s (1 rad/s = 900 LSB),
  temperature °C (1 LSB = 1 °C); magnetometer 1 µT = 16 LSB;
- data little-endian: accel 0x08, mag 0x0E, gyro 0x14, Euler 0x1A, quaternion 0x20
  (w, x, y, z, int16 / 2¹⁴; not exactly unit length: normalised here), temperature 0x34;
- CALIB_STAT 0x35: two bits each sys (7:6), gyro (5:4), accel (3:2), mag (1:0), 3 = done;
  SYS_STATUS 0x39: 5 = fusion algorithm running, 6 = running without fusion;
- calibration offsets: 22 bytes at 0x55-0x6A (accel xyz, mag xyz, gyro xyz, accel
  radius, mag radius; int16 LE), readable/writable in CONFIG mode only: save them once
  calibrated and restore them at every boot.

Sensor frame: the chip's axes as set by its power-on AXIS_MAP_CONFIG/SIGN (placement P1),
left untouched (mounting belongs in the rig config), so the axis map is the identity.
The fusion quaternion is exposed by :meth:`BNO055.read_quaternion` and by
:attr:`BNO055.last_quaternion` after every sample; it is the device's own estimate, in
the device's world frame (assumed East-North-Up with heading 0 when sensor +Y points to
magnetic north, which is unverified: check on hardware before relying on its yaw).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

import numpy as np

from gimbalkit.devices.i2c.device import IDENTITY_AXES, RETRY_ERRNOS, I2CBusError, I2CImu, WhoAmIError
from gimbalkit.devices.i2c.registers import Block, Struct, UInt8
from gimbalkit.devices.sample import Sample
from gimbalkit.devices.uri import flag, word

CHIP_ID = 0xA0
#: Operating modes by name (OPR_MODE codes, datasheet table 3-5).
MODES = {"config": 0x00, "amg": 0x07, "imu": 0x08, "m4g": 0x0A, "ndof_fmc_off": 0x0B, "ndof": 0x0C}
FUSION_MODES = {0x08, 0x0A, 0x0B, 0x0C}
MAG_MODES = {0x07, 0x0A, 0x0B, 0x0C}
ACC_LSB_PER_MS2 = 100.0
GYR_LSB_PER_RADS = 900.0
MAG_LSB_PER_UT = 16.0
QUAT_LSB = float(1 << 14)
OFFSETS_LEN = 22


@dataclass(frozen=True)
class CalibrationStatus:
    """CALIB_STAT decoded: 0 (uncalibrated) to 3 (fully calibrated) per subsystem."""

    sys: int
    gyr: int
    acc: int
    mag: int

    @classmethod
    def from_byte(cls, value: int) -> CalibrationStatus:
        """Decode the CALIB_STAT register."""
        return cls((value >> 6) & 3, (value >> 4) & 3, (value >> 2) & 3, value & 3)

    def complete(self, mag: bool = True) -> bool:
        """All relevant subsystems at 3 (``mag=False`` ignores the magnetometer and sys)."""
        if mag:
            return min(self.sys, self.gyr, self.acc, self.mag) == 3
        return min(self.gyr, self.acc) == 3


@dataclass(frozen=True)
class BNO055Offsets:
    """The 22 calibration bytes, decoded (register units, int16 each).

    Attributes
    ----------
    acc, mag, gyr : tuple of 3 int
        Offsets in the data registers' LSB (with UNIT_SEL m/s², µT, rad/s: 1/100 m/s²,
        1/16 µT, 1/16 °/s, as the datasheet fixes the offset registers' units).
    acc_radius, mag_radius : int
        Radii of the accelerometer and magnetometer calibration.
    """

    acc: tuple[int, int, int]
    mag: tuple[int, int, int]
    gyr: tuple[int, int, int]
    acc_radius: int
    mag_radius: int

    _FMT = struct.Struct("<11h")

    @classmethod
    def from_bytes(cls, data: bytes | bytearray) -> BNO055Offsets:
        """Decode the 22 bytes read from 0x55."""
        data = bytes(data)
        if len(data) != OFFSETS_LEN:
            raise ValueError(f"BNO055 offsets are {OFFSETS_LEN} bytes, got {len(data)}")
        v = cls._FMT.unpack(data)
        return cls(tuple(v[0:3]), tuple(v[3:6]), tuple(v[6:9]), v[9], v[10])

    @classmethod
    def from_hex(cls, text: str) -> BNO055Offsets:
        """Decode the 44-hex-digit form written by :meth:`hex` (for configs)."""
        try:
            data = bytes.fromhex(text)
        except ValueError:
            raise ValueError(f"BNO055 offsets {text!r} are not hex digits") from None
        return cls.from_bytes(data)

    def to_bytes(self) -> bytes:
        """The 22 bytes to write at 0x55."""
        return self._FMT.pack(*self.acc, *self.mag, *self.gyr, self.acc_radius, self.mag_radius)

    def describe(self) -> str:
        """The offsets in SI-adjacent units (accelerometer m/s², magnetometer µT, gyro °/s) and
        the two radii, as one line (datasheet §3.6.4: 1/100 m/s², 1/16 µT, 1/16 °/s per LSB)."""

        def three(v, scale):
            return "[" + ", ".join(f"{x / scale:.2f}" for x in v) + "]"

        return (
            f"acc {three(self.acc, 100.0)} m/s², mag {three(self.mag, 16.0)} µT, "
            f"gyr {three(self.gyr, 16.0)} °/s, radii acc {self.acc_radius} mag {self.mag_radius}"
        )

    def hex(self) -> str:
        """44 hex digits, for storing in a config file."""
        return self.to_bytes().hex()


class BNO055(I2CImu):
    """BNO055 driver: raw sensors (``mode="amg"``) or the device's fusion.

    Parameters
    ----------
    bus, address, sleep, retry, bus_label
        See :class:`~gimbalkit.devices.i2c.device.I2CImu`; default address 0x28.
    mode : str
        ``"ndof"`` (default), ``"ndof_fmc_off"``, ``"imu"``, ``"m4g"`` or ``"amg"`` (raw).
    offsets : BNO055Offsets, bytes or hex str, or None
        Calibration to restore during init (in CONFIG mode).
    external_crystal : bool
        Clock the chip from the board's 32.768 kHz crystal (SYS_TRIGGER bit 7).
    reset : bool
        Reset the chip during the first init (SYS_TRIGGER RST_SYS), for a known state.
        A re-init after bus errors does not reset: that would throw away the
        calibration the chip has learnt since (a chip that really lost power comes back
        reset anyway; ``offsets`` are restored either way).
    """

    chip = "BNO055"
    default_address = 0x28
    axes = IDENTITY_AXES
    uri_params = {"mode": word, "offsets": word, "external_crystal": flag, "reset": flag}

    chip_id = UInt8(0x00, readonly=True)
    page_id = UInt8(0x07)
    data = Struct(0x08, "<16h", readonly=True)  # acc, mag, gyr, euler (h r p), quat w x y z
    temp = Struct(0x34, "<b", readonly=True)
    calib_stat = UInt8(0x35, readonly=True)
    sys_status = UInt8(0x39, readonly=True)
    sys_err = UInt8(0x3A, readonly=True)
    unit_sel = UInt8(0x3B)
    opr_mode = UInt8(0x3D)
    pwr_mode = UInt8(0x3E)
    sys_trigger = UInt8(0x3F)
    offsets_block = Block(0x55, OFFSETS_LEN)

    BOOT_TIMEOUT_S = 0.850
    BOOT_POLL_S = 0.010
    RESET_MIN_S = 0.650
    INTO_CONFIG_S = 0.020
    OUT_OF_CONFIG_S = 0.010
    UNITS = 0x02  # m/s², rad/s, degrees, °C, Windows orientation

    def __init__(
        self,
        bus,
        address=None,
        *,
        mode: str = "ndof",
        offsets=None,
        external_crystal: bool = False,
        reset: bool = True,
        **kw,
    ) -> None:
        super().__init__(bus, address, **kw)
        key = mode.lower()
        if key not in MODES or key == "config":
            raise ValueError(
                f"BNO055 mode {mode!r}: choose one of {', '.join(m for m in MODES if m != 'config')}"
            )
        self.mode = key
        self._mode_code = MODES[key]
        if isinstance(offsets, str):
            offsets = BNO055Offsets.from_hex(offsets)
        elif isinstance(offsets, (bytes, bytearray)):
            offsets = BNO055Offsets.from_bytes(offsets)
        self.offsets = offsets
        self.external_crystal = external_crystal
        self.do_reset = reset
        self.last_quaternion: np.ndarray | None = None
        self._initialised = False

    @property
    def rate_hz(self) -> float:
        return 100.0  # fusion and AMG outputs update at 100 Hz

    @property
    def ranges(self) -> dict:
        # Power-on ranges (page 1 registers left at default): accel ±4 g, gyro ±2000 °/s,
        # magnetometer ±1300 µT (x, y; z ±2500 µT).
        r = {"gyr": 2000 * math.pi / 180, "acc": 4 * 9.80665}
        if self._mode_code in MAG_MODES:
            r["mag"] = 1300.0
        return r

    @property
    def has_mag(self) -> bool:
        """Whether the configured mode runs the magnetometer."""
        return self._mode_code in MAG_MODES

    # ---- bring-up ----------------------------------------------------------------------------
    def identify(self) -> None:
        self.wait_for_boot()

    def wait_for_boot(self) -> None:
        """Poll CHIP_ID for up to 850 ms: the chip does not answer while it boots."""
        found = None
        last_err: OSError | None = None
        for _ in range(int(self.BOOT_TIMEOUT_S / self.BOOT_POLL_S) + 1):
            try:
                found = self.chip_id
            except OSError as exc:
                if exc.errno not in RETRY_ERRNOS:
                    raise
                last_err = exc
            else:
                if found == CHIP_ID:
                    return
            self.sleep(self.BOOT_POLL_S)
        if found is not None:
            raise WhoAmIError(self.chip, self.address, 0x00, found, (CHIP_ID,), self.bus_label)
        errno = last_err.errno if last_err is not None else None
        raise I2CBusError(
            errno,
            f"BNO055 at 0x{self.address:02X}: no answer within "
            f"{self.BOOT_TIMEOUT_S * 1000:.0f} ms of boot (errno {errno}: "
            f"{RETRY_ERRNOS.get(errno or 0, 'no error seen')})",
        )

    def set_mode(self, code: int) -> None:
        """Write OPR_MODE and wait the datasheet's switching time."""
        self.opr_mode = code
        self.sleep(self.INTO_CONFIG_S if code == 0 else self.OUT_OF_CONFIG_S)

    def configure(self) -> None:
        self.set_mode(MODES["config"])
        if self.do_reset and not self._initialised:
            self.sys_trigger = 0x20  # RST_SYS
            self.sleep(self.RESET_MIN_S)
            self.wait_for_boot()  # a reset comes back in CONFIG mode
        self.pwr_mode = 0x00  # normal power
        self.page_id = 0x00
        self.sys_trigger = 0x80 if self.external_crystal else 0x00
        self.sleep(self.OUT_OF_CONFIG_S)
        self.unit_sel = self.UNITS
        if self.offsets is not None:
            self.offsets_block = self.offsets.to_bytes()
        self.set_mode(self._mode_code)
        self._initialised = True

    # ---- calibration -----------------------------------------------------------------------
    def calibration_status(self) -> CalibrationStatus:
        """CALIB_STAT decoded."""
        return CalibrationStatus.from_byte(self.calib_stat)

    def save_offsets(self) -> BNO055Offsets:
        """Read the 22 offset bytes (switches to CONFIG and back, ~30 ms)."""
        self.set_mode(MODES["config"])
        try:
            return BNO055Offsets.from_bytes(self.offsets_block)
        finally:
            self.set_mode(self._mode_code)

    def calibration_profile(self) -> tuple[BNO055Offsets, CalibrationStatus]:
        """The chip's own calibration profile and how complete it is.

        CALIB_STAT is read first, in the current (fusion) mode, then the 22 offset bytes in
        CONFIG mode (:meth:`save_offsets`). A profile is worth keeping only when the
        status is complete for the sensors the mode uses (Bosch: the offsets are valid once
        the subsystems report 3).

        Returns
        -------
        (BNO055Offsets, CalibrationStatus)
        """
        status = self.calibration_status()
        return self.save_offsets(), status

    def restore_offsets(self, offsets: BNO055Offsets) -> None:
        """Write the 22 offset bytes (in CONFIG mode) and keep them for later re-inits."""
        self.set_mode(MODES["config"])
        try:
            self.offsets_block = offsets.to_bytes()
        finally:
            self.set_mode(self._mode_code)
        self.offsets = offsets

    # ---- data --------------------------------------------------------------------------------
    def read_quaternion(self) -> np.ndarray | None:
        """The fusion quaternion [w, x, y, z], normalised (fusion modes only); None until the
        fusion has produced its first output (all-zero registers)."""
        if self._mode_code not in FUSION_MODES:
            raise RuntimeError(f"BNO055 in mode {self.mode!r} runs no fusion: no quaternion")
        return self._quaternion(self.data[12:16])

    def _quaternion(self, raw) -> np.ndarray | None:
        w, x, y, z = (v / QUAT_LSB for v in raw)
        n = math.sqrt(w * w + x * x + y * y + z * z)
        if n < 0.5:  # all zero before the fusion has produced its first output
            return None
        return np.array([w / n, x / n, y / n, z / n])

    def read_raw(self, t: float) -> Sample:
        d = self.data  # 0x08-0x27: 32 bytes, one block read
        temp = self.temp
        a, g, m = 1.0 / ACC_LSB_PER_MS2, 1.0 / GYR_LSB_PER_RADS, 1.0 / MAG_LSB_PER_UT
        acc = self.axes.apply((d[0] * a, d[1] * a, d[2] * a))
        mag = self.axes.apply((d[3] * m, d[4] * m, d[5] * m)) if self.has_mag else None
        gyr = self.axes.apply((d[6] * g, d[7] * g, d[8] * g))
        if self._mode_code in FUSION_MODES:
            self.last_quaternion = self._quaternion(d[12:16])
        return Sample(t=t, gyr=gyr, acc=acc, mag=mag, temp=float(temp))


__all__ = ["BNO055", "BNO055Offsets", "CalibrationStatus", "MODES"]
