"""``I2CSource``: any I2C IMU driver as a polled :class:`~gimbalkit.devices.source.Source`.

URIs (scheme ``i2c``)::

    i2c:1/mpu6050@0x68?rate=200&gyro_range_dps=1000
    i2c:1/mpu9250                 i2c:1/icm20948@0x69
    i2c:1/bno055?mode=amg         i2c:/dev/i2c-3/lsm6dsox+lis3mdl@0x1e

``BUS`` is the Linux bus number (``/dev/i2c-BUS``) or a device path; each chip may carry
``@ADDRESS`` (hex or decimal). ``rate`` is the polling rate in Hz (default: the chip's
configured output rate); every other parameter is passed to the driver (listed in the
error message when unknown). ``retries`` sets the attempts per read. The URI is read by
:func:`gimbalkit.devices.open_source`; :func:`i2c_source` takes the same as values.

smbus2 imports ``fcntl``, so it is imported only when a real bus is opened: this module
imports anywhere, and tests inject :class:`gimbalsim.smbus.FakeSMBus` with ``bus=``.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from gimbalkit.devices.i2c.bno055 import BNO055
from gimbalkit.devices.i2c.device import I2CBusError, I2CImu, RetryPolicy
from gimbalkit.devices.i2c.icm20948 import ICM20948
from gimbalkit.devices.i2c.lis3mdl import LIS3MDL
from gimbalkit.devices.i2c.lsm6dsox import LSM6DSOX
from gimbalkit.devices.i2c.mpu6050 import MPU6050
from gimbalkit.devices.i2c.mpu9250 import MPU9250
from gimbalkit.devices.i2c.registers import RegisterAccessor
from gimbalkit.devices.registry import Scheme, register_scheme
from gimbalkit.devices.sample import Sample
from gimbalkit.devices.source import Source
from gimbalkit.devices.uri import Param, integer, number
from gimbalkit.errors import ConfigError, DeviceError

#: URI chip names -> driver classes.
DRIVERS: dict[str, type[I2CImu]] = {
    "mpu6050": MPU6050,
    "mpu9250": MPU9250,
    "mpu9255": MPU9250,
    "icm20948": ICM20948,
    "bno055": BNO055,
    "lsm6dsox": LSM6DSOX,
}
#: Parameters of the LIS3MDL half of ``lsm6dsox+lis3mdl``: URI name -> (LIS3MDL keyword, type).
LIS3MDL_PARAMS = {"mag_range_gauss": ("range_gauss", integer), "mag_rate_hz": ("rate_hz", number)}


def open_smbus(bus_id):
    """Open a real Linux I2C bus with smbus2 (imported here: it needs ``fcntl``).

    Parameters
    ----------
    bus_id : int or str
        Bus number (``/dev/i2c-N``) or device path.
    """
    try:
        from smbus2 import SMBus
    except ImportError as exc:  # fcntl is missing off Linux
        raise RuntimeError(
            f"cannot open I2C bus {bus_id!r}: smbus2 needs Linux ({exc}); "
            "off Linux use gimbalsim.smbus.FakeSMBus"
        ) from exc
    return SMBus(bus_id)


def _rebind(driver, bus) -> None:
    """Point every register accessor of a driver (and its companions) at ``bus``."""
    for obj in (driver, *vars(driver).values()):
        regs = getattr(obj, "regs", None)
        if isinstance(regs, RegisterAccessor):
            regs.bus = bus


class I2CSource(Source):
    """Polls an I2C IMU driver at a fixed rate.

    Parameters
    ----------
    driver : I2CImu or callable
        A driver over an already opened bus, or ``make(bus) -> I2CImu`` when the source
        opens the bus itself (``open_bus``).
    rate_hz : float or None
        Polling rate; the driver's output rate when None.
    open_bus : callable or None
        ``open_bus() -> bus``; set when the source owns the bus, so it can reopen it after
        ``reopen_after`` reads in a row failed (counted in ``counters.reconnects``).
    clock : callable
        ``clock() -> seconds`` (monotonic); stamps samples and paces polling.
    sleep : callable
        ``sleep(seconds)`` used to pace polling (the driver keeps its own).
    reopen_after : int
        Failed reads in a row before the bus is reopened and the device re-initialised.

    Notes
    -----
    A read whose retries are exhausted is counted in ``counters.dropped`` and returns no
    sample; the stream goes on. ``counters.bus_errors`` mirrors the driver's count of
    every OSError seen. For a BNO055 in a fusion mode :attr:`device_orientation` holds
    the device's own latest quaternion [w, x, y, z].
    """

    def __init__(
        self,
        driver,
        *,
        rate_hz: float | None = None,
        open_bus: Callable | None = None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        reopen_after: int = 3,
    ) -> None:
        super().__init__()
        self._factory: Callable[[object], I2CImu] | None = None if isinstance(driver, I2CImu) else driver
        self.driver: I2CImu | None = driver if isinstance(driver, I2CImu) else None
        self._open_bus = open_bus
        self._bus = None
        self._rate = rate_hz
        self.clock = clock
        self.sleep = sleep
        self.reopen_after = reopen_after
        self._next = 0.0
        self._failed_in_a_row = 0
        self._open = False
        self.device_orientation = None
        self._reopen_errors = 0

    # ---- Source interface -------------------------------------------------------------------
    def open(self) -> I2CSource:
        if self._open:
            return self
        if self.driver is None:
            if self._open_bus is None:
                raise ValueError("I2CSource needs a driver, or a driver factory with open_bus")
            if self._factory is None:
                raise ValueError("I2CSource needs a driver, or a driver factory with open_bus")
            self._bus = self._open_bus()
            self.driver = self._factory(self._bus)
        try:
            self.driver.begin()
        except BaseException:
            self._close_bus()
            raise
        rate = self._rate if self._rate is not None else self.driver.rate_hz
        if not rate > 0:
            raise ValueError(f"I2C source polling rate must be > 0 Hz, got {rate}")
        self._period = 1.0 / rate
        self.info.chip = self.driver.chip
        self.info.rate_hz = rate
        self.info.ranges = dict(self.driver.ranges)
        self.info.extra.update(
            address=f"0x{self.driver.address:02X}",
            bus=self.driver.bus_label,
            device_rate_hz=self.driver.rate_hz,
        )
        self._next = self.clock()
        self._open = True
        self._sync_counters()
        return self

    def close(self) -> None:
        self._open = False
        self._close_bus()

    def read(self, timeout: float | None = None) -> list[Sample]:
        if not self._open:
            raise RuntimeError("I2CSource.read() before open()")
        now = self.clock()
        wait = self._next - now
        if wait > 0:
            if timeout is not None and wait > timeout:
                self.sleep(timeout)
                return []
            self.sleep(wait)
        t = self.clock()
        nxt = self._next + self._period
        # More than a period late (a slow bus, a stalled host): skip the missed polls
        # instead of reading a burst of back-to-back samples.
        self._next = nxt if nxt > t else t + self._period
        try:
            sample = self._imu().read_sample(t)
        except I2CBusError:
            self.counters.dropped += 1
            self._failed_in_a_row += 1
            if self._failed_in_a_row >= self.reopen_after:
                self._reopen()
            self._sync_counters()
            return []
        self._failed_in_a_row = 0
        self.counters.frames += 1
        self._sync_counters()
        q = getattr(self.driver, "last_quaternion", None)
        if q is not None:
            self.device_orientation = q
        return [sample]

    # ---- internals ---------------------------------------------------------------------------
    def _imu(self) -> I2CImu:
        """The driver of an opened source."""
        if self.driver is None:
            raise DeviceError("I2C source is not open: call open() (or use it as a context manager)")
        return self.driver

    def _sync_counters(self) -> None:
        self.counters.bus_errors = self._imu().bus_errors + self._reopen_errors
        self.info.extra["reinits"] = self._imu().reinits

    def _reopen(self) -> None:
        self._failed_in_a_row = 0
        if self._open_bus is None:
            return
        self._close_bus()
        try:
            self._bus = self._open_bus()
            _rebind(self._imu(), self._bus)
            self._imu().begin()
        except OSError:
            self._reopen_errors += 1
            return
        self.counters.reconnects += 1

    def _close_bus(self) -> None:
        if self._bus is not None and self._open_bus is not None:
            try:
                self._bus.close()
            except OSError:
                pass
            self._bus = None


def _address(text: str) -> int:
    try:
        return int(text, 0)
    except ValueError:
        raise ValueError(f"address {text!r} is not a number like 0x68") from None


#: The I2C addresses each chip can answer at (its address pin low / high), from the
#: datasheets: MPU-6000/6050 PS rev 3.4 §9.2 (0x68/0x69, AD0), MPU-9250 PS rev 1.1 §7.1
#: (0x68/0x69), ICM-20948 DS rev 1.3 §6.5 (0x68/0x69), BNO055 DS rev 1.4 §4.6 (0x28/0x29,
#: COM3), LSM6DSOX DS rev 3 §6.1.1 (0x6A/0x6B, SA0), LIS3MDL DS rev 3 §5.1.1 (0x1C/0x1E).
ADDRESSES: dict[str, tuple[int, ...]] = {
    "mpu6050": (0x68, 0x69),
    "mpu9250": (0x68, 0x69),
    "mpu9255": (0x68, 0x69),
    "icm20948": (0x68, 0x69),
    "bno055": (0x28, 0x29),
    "lsm6dsox": (0x6A, 0x6B),
    "lis3mdl": (0x1C, 0x1E),
}


def read_target(target: str) -> dict:
    """The keywords of an ``i2c:`` TARGET, ``BUS/CHIP[@ADDR][+CHIP[@ADDR]]``.

    Returns
    -------
    dict
        ``bus_id`` (int, or a device path) and ``chips``: ((name, address or None), ...).
    """
    bus_part, sep, chips = target.rpartition("/")
    if not sep or not bus_part or not chips:
        raise ValueError("expected i2c:BUS/CHIP[@ADDR], e.g. i2c:1/mpu6050@0x68")
    parts = []
    for piece in chips.split("+"):
        name, _, addr = piece.partition("@")
        parts.append((name.lower(), _address(addr) if addr else None))
    names = [n for n, _ in parts]
    if names != ["lsm6dsox", "lis3mdl"] and not (len(parts) == 1 and names[0] in DRIVERS):
        raise ValueError(f"unknown chip {chips!r}; known: {', '.join(sorted(DRIVERS))}, lsm6dsox+lis3mdl")
    for chip, chip_addr in parts:
        allowed = ADDRESSES.get(chip, ())
        if chip_addr is not None and allowed and chip_addr not in allowed:
            raise ValueError(
                f"{chip} address 0x{chip_addr:02x} is not one the chip answers at; allowed: "
                + ", ".join(f"0x{x:02x}" for x in allowed)
            )
    return {"bus_id": int(bus_part) if bus_part.isdigit() else bus_part, "chips": tuple(parts)}


def _chip_params(chips) -> dict:
    """Driver keyword -> converter of the chip(s) named (the LIS3MDL's under its URI names)."""
    names = [n for n, _ in chips]
    if names == ["lsm6dsox", "lis3mdl"]:
        return {**LSM6DSOX.uri_params, **{k: conv for k, (_, conv) in LIS3MDL_PARAMS.items()}}
    return dict(DRIVERS[names[0]].uri_params)


def _params(target_kwargs: dict) -> dict[str, Param]:
    return {
        "rate": Param(number),
        "retries": Param(integer),
        **{k: Param(conv) for k, conv in _chip_params(target_kwargs["chips"]).items()},
    }


def i2c_source(
    bus_id: int | str = 1,
    chips=(("mpu6050", None),),
    *,
    rate: float | None = None,
    retries: int | None = None,
    bus=None,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
    **options,
) -> I2CSource:
    """Build the (unopened) :class:`I2CSource` for a chip on an I2C bus.

    Parameters
    ----------
    bus_id : int or str
        Linux bus number (``/dev/i2c-N``) or device path.
    chips : sequence of (str, int or None)
        ``((name, address), ...)``: one of :data:`DRIVERS`, or ``lsm6dsox`` then
        ``lis3mdl``; address None for the chip's default.
    rate : float or None
        Polling rate, Hz (also the chip's output rate unless ``rate_hz`` is given; the
        BNO055 keeps its own); default the chip's configured rate.
    retries : int or None
        Attempts per read (default :class:`RetryPolicy`'s).
    bus : smbus2.SMBus-like or None
        Use this bus (e.g. a ``FakeSMBus``) instead of opening ``/dev/i2c-BUS`` on open.
    clock, sleep
        Time source and sleep function (a virtual clock's in tests).
    **options
        The driver's keywords (``accel_range_g``, ``mode``, ...; for the LIS3MDL of
        ``lsm6dsox+lis3mdl``: ``mag_range_gauss``, ``mag_rate_hz``).

    Raises
    ------
    ConfigError
        An option the chip does not take.
    """
    names = [n for n, _ in chips]
    allowed = _chip_params(chips)
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise ConfigError(
            f"i2c chip {'+'.join(names)}: unknown parameter {unknown[0]!r}; "
            f"known: {', '.join(sorted(allowed))}"
        )
    if rate is not None and "rate_hz" not in options and names[0] != "bno055":
        options = {**options, "rate_hz": rate}  # the poll rate also sets the chip's rate
    if names == ["lsm6dsox", "lis3mdl"]:
        mag_kw = {LIS3MDL_PARAMS[k][0]: options.pop(k) for k in list(options) if k in LIS3MDL_PARAMS}
        (_, lsm_addr), (_, mag_addr) = chips

        def make(b, **kw):
            return LSM6DSOX(b, lsm_addr, magnetometer=LIS3MDL(b, mag_addr, **mag_kw), **options, **kw)
    else:
        cls, addr = DRIVERS[names[0]], chips[0][1]

        def make(b, **kw):
            return cls(b, addr, **options, **kw)

    label = str(bus_id)
    retry = RetryPolicy(attempts=RetryPolicy().attempts if retries is None else retries)

    def build(b):
        return make(b, sleep=sleep, retry=retry, bus_label=label)

    if bus is not None:
        return I2CSource(build(bus), rate_hz=rate, clock=clock, sleep=sleep)
    return I2CSource(build, rate_hz=rate, open_bus=lambda: open_smbus(bus_id), clock=clock, sleep=sleep)


register_scheme(Scheme("i2c", "source", i2c_source, read_target, _params, inject=("bus", "clock", "sleep")))

__all__ = ["DRIVERS", "I2CSource", "LIS3MDL_PARAMS", "i2c_source", "open_smbus", "read_target"]
