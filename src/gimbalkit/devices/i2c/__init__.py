"""I2C IMU drivers over an injected smbus2 bus, with declarative register maps.

Drivers: :class:`MPU6050`, :class:`MPU9250` (+AK8963), :class:`ICM20948` (+AK09916),
:class:`BNO055`, :class:`LSM6DSOX` (+ :class:`LIS3MDL`). :class:`I2CSource` polls any of
them as a :class:`~gimbalkit.devices.source.Source`; :func:`i2c_source` builds one (and
:func:`gimbalkit.devices.open_source` one from
``i2c:BUS/CHIP[@ADDR]?...``). Nothing here imports smbus2 until a real bus is opened.
"""

from gimbalkit.devices.i2c.bno055 import BNO055, BNO055Offsets, CalibrationStatus
from gimbalkit.devices.i2c.device import (
    AxisMap,
    I2CBusError,
    I2CDeviceError,
    I2CImu,
    RetryPolicy,
    WhoAmIError,
)
from gimbalkit.devices.i2c.icm20948 import ICM20948
from gimbalkit.devices.i2c.lis3mdl import LIS3MDL
from gimbalkit.devices.i2c.lsm6dsox import LSM6DSOX
from gimbalkit.devices.i2c.mpu6050 import MPU6050
from gimbalkit.devices.i2c.mpu9250 import MPU9250
from gimbalkit.devices.i2c.source import I2CSource, i2c_source, open_smbus

__all__ = [
    "BNO055",
    "BNO055Offsets",
    "CalibrationStatus",
    "AxisMap",
    "I2CBusError",
    "I2CDeviceError",
    "I2CImu",
    "RetryPolicy",
    "WhoAmIError",
    "ICM20948",
    "LIS3MDL",
    "LSM6DSOX",
    "MPU6050",
    "MPU9250",
    "I2CSource",
    "i2c_source",
    "open_smbus",
]
