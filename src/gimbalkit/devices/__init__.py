"""Devices by role: IMU sample sources and servo joint sinks, one folder per transport.

The interfaces are :class:`Sample` (what every source yields, SI units, sensor frame),
:class:`Source` and :class:`JointSink` (joint commands in radians, limits enforced before
anything is sent). Devices are named by URI, ``SCHEME:TARGET[?key=value&...]``:

>>> from gimbalkit.devices import open_source
>>> with open_source("serial:/dev/ttyUSB0?baud=1000000") as src:   # doctest: +SKIP
...     for sample in src:
...         print(sample.t, sample.gyr)

Transports: ``bridge/`` (the firmware board: protocol, COBS, CRC, clock, source, servos),
``i2c/`` (register maps, IMU drivers, PCA9685), ``dynamixel/``, ``witmotion`` and the
shared ``serial_port``. Nothing here knows of filters.
"""

from gimbalkit.devices.registry import DeviceSpec, build, open_sink, open_source, resolve, schemes
from gimbalkit.devices.sample import Sample
from gimbalkit.devices.sink import JointLimitError, JointLimits, JointSink, SafeState
from gimbalkit.devices.source import Source, SourceCounters, SourceInfo

__all__ = [
    "DeviceSpec",
    "JointLimitError",
    "JointLimits",
    "JointSink",
    "SafeState",
    "Sample",
    "Source",
    "SourceCounters",
    "SourceInfo",
    "build",
    "open_sink",
    "open_source",
    "resolve",
    "schemes",
]
