"""InvenSense MPU-6050 6-axis IMU (accelerometer + gyroscope) over I2C.

Facts used (MPU-6000/6050 register map rev 4.2):

- address 0x68 (AD0 low) or 0x69; WHO_AM_I 0x75 reads 0x68 whatever AD0 is;
- the part wakes asleep: reset with PWR_MGMT_1 0x6B = 0x80, wait 100 ms, then 0x01
  (clock from the X gyro PLL, SLEEP cleared);
- accel ±2/4/8/16 g = 16384/8192/4096/2048 LSB/g (ACCEL_CONFIG 0x1C bits 4:3);
  gyro ±250/500/1000/2000 °/s = 131/65.5/32.8/16.4 LSB/(°/s) (GYRO_CONFIG 0x1B bits 4:3);
- sample rate = 1 kHz / (1 + SMPLRT_DIV 0x19) while the DLPF (CONFIG 0x1A) is on;
- data 0x3B-0x48: accel xyz, temperature, gyro xyz, int16 **big-endian**;
  temperature °C = raw / 340 + 36.53.

Sensor frame: the chip's own accel/gyro axes (as printed on the package), so the axis
map is the identity.
"""

from __future__ import annotations

from gimbalkit.devices.i2c.device import DEG, IDENTITY_AXES, STANDARD_GRAVITY, AxisMap, I2CImu
from gimbalkit.devices.i2c.registers import Bit, Bits, Struct, UInt8, code_for
from gimbalkit.devices.sample import Sample
from gimbalkit.devices.uri import integer, number

#: full scale (g) -> (ACCEL_FS_SEL code, LSB per g)
ACCEL_RANGES = {2: (0, 16384.0), 4: (1, 8192.0), 8: (2, 4096.0), 16: (3, 2048.0)}
#: full scale (°/s) -> (FS_SEL code, LSB per °/s)
GYRO_RANGES = {250: (0, 131.0), 500: (1, 65.5), 1000: (2, 32.8), 2000: (3, 16.4)}
#: Gyro output rate with the DLPF enabled (DLPF_CFG 1-6), Hz.
DLPF_BASE_RATE_HZ = 1000.0


class MPU6050(I2CImu):
    """MPU-6050 driver.

    Parameters
    ----------
    bus, address, sleep, retry, bus_label
        See :class:`~gimbalkit.devices.i2c.device.I2CImu`; default address 0x68.
    accel_range_g : int
        ±2, 4, 8 or 16 g.
    gyro_range_dps : int
        ±250, 500, 1000 or 2000 °/s.
    rate_hz : float
        Requested sample rate; the nearest 1 kHz / (1 + divider) is used (3.9-1000 Hz).
    dlpf : int
        DLPF_CFG 1-6 (1 = 188 Hz ... 6 = 5 Hz gyro bandwidth); 0 (off) is refused because
        it changes the base rate to 8 kHz and the accel would be oversampled.
    """

    chip = "MPU-6050"
    default_address = 0x68
    expected_ids: tuple[int, ...] = (0x68,)
    axes: AxisMap = IDENTITY_AXES
    uri_params = {"accel_range_g": integer, "gyro_range_dps": integer, "rate_hz": number, "dlpf": integer}

    # ---- register map -----------------------------------------------------------------
    smplrt_div = UInt8(0x19)
    dlpf_cfg = Bits(0x1A, lsb=0, width=3)
    gyro_config = UInt8(0x1B)
    gyro_fs_sel = Bits(0x1B, lsb=3, width=2)
    accel_config = UInt8(0x1C)
    accel_fs_sel = Bits(0x1C, lsb=3, width=2)
    int_pin_cfg = UInt8(0x37)
    motion = Struct(0x3B, ">7h")  # ax ay az temp gx gy gz, big-endian
    user_ctrl = UInt8(0x6A)
    pwr_mgmt_1 = UInt8(0x6B)
    device_reset = Bit(0x6B, 7)
    who_am_i = UInt8(0x75, readonly=True)

    PWR_RESET = 0x80  # DEVICE_RESET
    PWR_CLOCK_PLL_X = 0x01  # CLKSEL = 1, SLEEP = 0
    RESET_WAIT_S = 0.100  # register map §4.28: wait 100 ms after DEVICE_RESET
    STARTUP_S = 0.030  # product spec: gyro start-up time 30 ms

    def __init__(
        self,
        bus,
        address=None,
        *,
        accel_range_g: int = 4,
        gyro_range_dps: int = 500,
        rate_hz: float = 200.0,
        dlpf: int = 3,
        **kw,
    ) -> None:
        super().__init__(bus, address, **kw)
        self._acc_code, self._acc_lsb = code_for(ACCEL_RANGES, accel_range_g, f"{self.chip} accel range (g)")
        self._gyr_code, self._gyr_lsb = code_for(GYRO_RANGES, gyro_range_dps, f"{self.chip} gyro range (°/s)")
        if not 1 <= dlpf <= 6:
            raise ValueError(f"{self.chip} dlpf: {dlpf} is not 1-6")
        if not rate_hz > 0:
            raise ValueError(f"{self.chip} rate_hz must be > 0, got {rate_hz}")
        self._dlpf = dlpf
        self._divider = int(min(255, max(0, round(DLPF_BASE_RATE_HZ / rate_hz) - 1)))
        self.accel_range_g = accel_range_g
        self.gyro_range_dps = gyro_range_dps
        # Per-sample scale factors, plain floats for the hot path.
        self._acc_scale = STANDARD_GRAVITY / self._acc_lsb
        self._gyr_scale = DEG / self._gyr_lsb

    @property
    def rate_hz(self) -> float:
        return DLPF_BASE_RATE_HZ / (1 + self._divider)

    @property
    def ranges(self) -> dict:
        return {"gyr": self.gyro_range_dps * DEG, "acc": self.accel_range_g * STANDARD_GRAVITY}

    def identify(self) -> None:
        self.check_id(0x75, self.who_am_i, self.expected_ids)

    def configure(self) -> None:
        self.reset_and_wake()
        self.configure_motion()
        self.settle()

    def settle(self) -> None:
        """Wait out the gyro start-up (~30 ms) and two samples, so that no sample converted
        under the previous settings is read as one under the new ranges."""
        self.sleep(max(self.STARTUP_S, 2.0 / self.rate_hz))

    def reset_and_wake(self) -> None:
        """DEVICE_RESET, wait 100 ms, then wake on the gyro PLL clock."""
        self.pwr_mgmt_1 = self.PWR_RESET
        self.sleep(self.RESET_WAIT_S)
        self.pwr_mgmt_1 = self.PWR_CLOCK_PLL_X

    def configure_motion(self) -> None:
        """Write DLPF, sample-rate divider and both full-scale ranges."""
        self.dlpf_cfg = self._dlpf
        self.smplrt_div = self._divider
        self.gyro_config = self._gyr_code << 3
        self.accel_config = self._acc_code << 3

    def temperature(self, raw: int) -> float:
        """Die temperature, °C, from the raw TEMP_OUT count (raw / 340 + 36.53)."""
        return raw / 340.0 + 36.53

    def read_motion(self):
        """One burst read of 0x3B-0x48: (acc m/s², gyr rad/s, temp °C), sensor frame."""
        ax, ay, az, temp, gx, gy, gz = self.motion
        a, g = self._acc_scale, self._gyr_scale
        acc = self.axes.apply((ax * a, ay * a, az * a))
        gyr = self.axes.apply((gx * g, gy * g, gz * g))
        return acc, gyr, self.temperature(temp)

    def read_raw(self, t: float) -> Sample:
        acc, gyr, temp = self.read_motion()
        return Sample(t=t, gyr=gyr, acc=acc, temp=temp)


__all__ = ["MPU6050", "ACCEL_RANGES", "GYRO_RANGES"]
