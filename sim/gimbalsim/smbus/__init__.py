"""A fake SMBus and register models of gimbalkit's I2C chips, for tests without hardware.

>>> from gimbalsim.smbus import FakeSMBus, MPU6050Model
>>> bus = FakeSMBus()
>>> mpu = bus.attach(MPU6050Model())
>>> hex(bus.read_byte_data(0x68, 0x75))
'0x68'

:class:`FakeSMBus` has smbus2's method signatures and limits (32-byte blocks, OSError
errno 121 for absent addresses, injectable 121/5/110/16 errors); each model keeps the
chip's register semantics and records the writes it received and the datasheet rules a
client broke. Sensor values come from a truth callable (:mod:`gimbalsim.smbus.truth`),
e.g. a :mod:`gimbalsim.motion` trajectory through :func:`from_trajectory`.
"""

from gimbalsim.smbus.bno055 import BNO055Model
from gimbalsim.smbus.bus import FakeSMBus, Fault, Transfer, i2c_msg
from gimbalsim.smbus.clock import VirtualClock, WallClock
from gimbalsim.smbus.invensense import AK09916Model, AK8963Model, ICM20948Model, MPU6050Model, MPU9250Model
from gimbalsim.smbus.model import RegisterModel, RegWrite
from gimbalsim.smbus.pca9685 import PCA9685Model
from gimbalsim.smbus.st import LIS3MDLModel, LSM6DSOXModel
from gimbalsim.smbus.truth import TruthSample, from_trajectory, spinning, still

__all__ = [
    "FakeSMBus",
    "Fault",
    "Transfer",
    "i2c_msg",
    "VirtualClock",
    "WallClock",
    "RegisterModel",
    "RegWrite",
    "AK8963Model",
    "AK09916Model",
    "ICM20948Model",
    "MPU6050Model",
    "MPU9250Model",
    "BNO055Model",
    "LIS3MDLModel",
    "LSM6DSOXModel",
    "PCA9685Model",
    "TruthSample",
    "from_trajectory",
    "spinning",
    "still",
]
