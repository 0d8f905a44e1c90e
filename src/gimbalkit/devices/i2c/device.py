"""What every I2C IMU driver shares: identity check, bounded retry with re-init, axis maps.

A driver subclass declares its register map (see :mod:`gimbalkit.devices.i2c.registers`) and
implements three steps: :meth:`I2CImu.identify` (WHO_AM_I), :meth:`I2CImu.configure`
(the init sequence) and :meth:`I2CImu.read_raw` (one sample in SI units, sensor frame).
The base class wraps them in the error policy the hardware notes ask for: transient bus
errors are retried with a bounded, doubling back-off and counted; after several failures
in a row the device is presumed reset or wedged, so WHO_AM_I is re-checked and the init
sequence re-run before trying again.
"""

from __future__ import annotations

import math
import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np

from gimbalkit.devices.i2c.registers import RegisterAccessor
from gimbalkit.devices.sample import Sample
from gimbalkit.errors import DeviceError

#: Standard gravity, m/s² per g (the unit accelerometer datasheets quote LSB/g in).
STANDARD_GRAVITY = 9.80665
DEG = math.pi / 180.0

#: Linux errnos an I2C transfer raises that are worth retrying (smbus2 raises OSError):
#: 121 EREMOTEIO no ACK, 5 EIO bus fault / clock-stretch timeout, 110 ETIMEDOUT,
#: 16 EBUSY adapter busy. Literal numbers because smbus2 only exists on Linux.
RETRY_ERRNOS = {
    121: "no ACK (check wiring, address and power)",
    5: "bus fault or clock-stretch timeout",
    110: "timeout",
    16: "adapter busy",
}

#: WHO_AM_I values of parts people confuse with each other, for error hints.
KNOWN_IDS = {
    0x68: "MPU-6050",
    0x70: "MPU-6500",
    0x71: "MPU-9250",
    0x73: "MPU-9255",
    0xEA: "ICM-20948",
    0xA0: "BNO055",
    0x6C: "LSM6DSOX",
    0x69: "LSM6DS3/LSM6DS33",
    0x6A: "LSM6DSL",
    0x3D: "LIS3MDL",
    0x48: "AK8963",
    0x09: "AK09916",
}


class I2CDeviceError(DeviceError, RuntimeError):
    """A device answered, but not as the driver expects."""


class WhoAmIError(I2CDeviceError):
    """The identity register holds the wrong value: wrong chip, wrong address, or a clone."""

    def __init__(
        self, chip: str, address: int, reg: int, found: int, expected: Iterable[int], bus: str | None = None
    ) -> None:
        expected = tuple(expected)
        where = f"address 0x{address:02X}" + (f" on bus {bus}" if bus is not None else "")
        want = " or ".join(f"0x{e:02X}" for e in expected)
        hint = f" (0x{found:02X} is the ID of {KNOWN_IDS[found]})" if found in KNOWN_IDS else ""
        super().__init__(
            f"{chip}: identity register 0x{reg:02X} at {where} reads 0x{found:02X}, expected {want}{hint}"
        )
        self.chip, self.address, self.reg, self.found, self.expected = (chip, address, reg, found, expected)


class I2CBusError(DeviceError, OSError):
    """A transfer still failed after the bounded retries (carries the last errno)."""


@dataclass(frozen=True)
class RetryPolicy:
    """How hard a driver tries before giving up on one operation.

    Attributes
    ----------
    attempts : int
        Tries per operation (first try included).
    backoff_s : float
        Wait before the first retry, s; doubled on each further retry.
    max_backoff_s : float
        Upper bound of one wait, s.
    reinit_after : int
        Consecutive failures after which WHO_AM_I is re-checked and init re-run.
    """

    attempts: int = 5
    backoff_s: float = 0.001
    max_backoff_s: float = 0.016
    reinit_after: int = 3


class AxisMap:
    """A fixed signed permutation from a chip's native axes into the sensor frame.

    ``v_sensor = M @ v_native`` with ``M`` a signed permutation matrix (a proper or
    improper rotation by multiples of 90°). Written as the native axis each sensor axis
    reads, e.g. ``AxisMap("+y +x -z")`` means sensor x = native y, sensor y = native x,
    sensor z = −native z (the AK8963 inside an MPU-9250).

    Parameters
    ----------
    spec : str
        Three space-separated signed axis names.
    """

    _AXES = {"x": 0, "y": 1, "z": 2}

    def __init__(self, spec: str) -> None:
        parts = spec.split()
        if len(parts) != 3:
            raise ValueError(f"axis map {spec!r} needs three signed axes like '+y +x -z'")
        self._terms = []
        for p in parts:
            sign = -1.0 if p[0] == "-" else 1.0
            name = p.lstrip("+-").lower()
            if name not in self._AXES or len(p.lstrip("+-")) != 1:
                raise ValueError(f"axis map {spec!r}: {p!r} is not one of ±x, ±y, ±z")
            self._terms.append((self._AXES[name], sign))
        if sorted(i for i, _ in self._terms) != [0, 1, 2]:
            raise ValueError(f"axis map {spec!r} must use each of x, y, z once")
        self.spec = " ".join(("-" if s < 0 else "+") + "xyz"[i] for i, s in self._terms)

    @property
    def matrix(self) -> np.ndarray:
        """The signed permutation matrix ``M`` (3, 3), float64."""
        m = np.zeros((3, 3))
        for row, (i, s) in enumerate(self._terms):
            m[row, i] = s
        return m

    def apply(self, native) -> np.ndarray:
        """Map a native-axes vector (3,) into the sensor frame."""
        return np.array([s * float(native[i]) for i, s in self._terms])

    def inverse(self) -> AxisMap:
        """The map from sensor frame back to native axes (``M.T``)."""
        terms = [""] * 3
        for row, (i, s) in enumerate(self._terms):
            terms[i] = ("-" if s < 0 else "+") + "xyz"[row]
        return AxisMap(" ".join(terms))

    def __repr__(self) -> str:
        return f"AxisMap({self.spec!r})"

    def __eq__(self, other) -> bool:
        return isinstance(other, AxisMap) and self.spec == other.spec


IDENTITY_AXES = AxisMap("+x +y +z")


class RetryingDevice:
    """Bounded retry with recovery for any register device (IMUs, the PCA9685).

    Subclasses set :attr:`chip`, :attr:`address`, :attr:`regs`, :attr:`sleep`,
    :attr:`retry`, :attr:`bus_label` and implement :meth:`_bring_up` (identify + init).
    """

    chip: str = "unknown"
    address: int
    bus_label: str | None
    regs: RegisterAccessor
    sleep: Callable[[float], None]
    retry: RetryPolicy

    def _init_counters(self) -> None:
        self.bus_errors = 0
        self.reinits = 0
        self._failures_in_a_row = 0
        self._needs_init = False

    def _bring_up(self) -> None:  # pragma: no cover - abstract
        raise NotImplementedError

    def _where(self, address: int | None = None) -> str:
        addr = self.address if address is None else address
        return f"0x{addr:02X}" + (f" on bus {self.bus_label}" if self.bus_label else "")

    def _retrying(self, op, what: str, recover: bool):
        """Run ``op()``; retry retryable OSErrors with doubling back-off. With ``recover``,
        after :attr:`RetryPolicy.reinit_after` failures in a row the device is marked for
        re-initialisation, and every later attempt first re-checks its identity and re-runs
        init; the mark is cleared only by an init that completed, so a half-finished
        recovery (chip reset but not yet configured) is never mistaken for a working one."""
        last: OSError | None = None
        wait = self.retry.backoff_s
        for attempt in range(self.retry.attempts):
            try:
                if recover and self._needs_init:
                    self._bring_up()
                    self._needs_init = False
                    self.reinits += 1
                result = op()
            except OSError as exc:
                if exc.errno not in RETRY_ERRNOS or isinstance(exc, I2CBusError):
                    raise  # not transient, or a nested give-up already
                last = exc
                self.bus_errors += 1
                self._failures_in_a_row += 1
                self.regs.forget_bank()
                if recover and self._failures_in_a_row >= self.retry.reinit_after:
                    self._needs_init = True
                if attempt + 1 == self.retry.attempts:
                    break
                self.sleep(wait)
                wait = min(2 * wait, self.retry.max_backoff_s)
                continue
            self._failures_in_a_row = 0
            return result
        assert last is not None  # attempts >= 1, and every failed attempt set it
        raise I2CBusError(
            last.errno,
            f"{self.chip} at {self._where(getattr(last, 'i2c_address', None))}: {what} failed "
            f"{self.retry.attempts} times; last error errno {last.errno} "
            f"({RETRY_ERRNOS.get(last.errno or 0, 'unknown')})",
        )


class I2CImu(RetryingDevice, ABC):
    """Base class of the I2C IMU drivers.

    Parameters
    ----------
    bus : smbus2.SMBus-like
        The bus object (injected: a real ``smbus2.SMBus`` or ``gimbalsim.smbus.FakeSMBus``).
    address : int or None
        7-bit address; None for the chip's default.
    sleep : callable
        ``sleep(seconds)``; injected so tests on a virtual clock run instantly.
    retry : RetryPolicy
        Error policy for transient bus errors.
    bus_label : str or None
        How to name the bus in error messages (e.g. ``"1"`` for /dev/i2c-1).

    Attributes
    ----------
    bus_errors : int
        Every retryable OSError seen (also those during recovery).
    reinits : int
        Completed recoveries (WHO_AM_I re-checked and init re-run).
    """

    #: Human-readable chip name, e.g. "MPU-6050".
    chip: str = "unknown"
    #: Address used when none is given.
    default_address: int = 0
    #: Extra ``__init__`` keywords an ``i2c:`` URI may set: name -> converter of the text
    #: (:mod:`gimbalkit.devices.uri`), declared to the scheme registry by the I2C source.
    uri_params: dict[str, Callable[[str], object]] = {}

    def __init__(
        self,
        bus,
        address: int | None = None,
        *,
        sleep: Callable[[float], None] = time.sleep,
        retry: RetryPolicy = RetryPolicy(),
        bus_label: str | None = None,
        **accessor_options,
    ) -> None:
        self.address = self.default_address if address is None else int(address)
        self.regs = RegisterAccessor(bus, self.address, **accessor_options)
        self.sleep = sleep
        self.retry = retry
        self.bus_label = bus_label
        self._init_counters()

    # ---- what a chip implements -------------------------------------------------------
    @abstractmethod
    def identify(self) -> None:
        """Read the identity register(s); raise :class:`WhoAmIError` on a mismatch."""

    @abstractmethod
    def configure(self) -> None:
        """Run the init sequence: reset, wake, ranges, data rate."""

    @abstractmethod
    def read_raw(self, t: float) -> Sample:
        """Read one sample, SI units in the sensor frame, stamped ``t`` (no retry)."""

    @property
    @abstractmethod
    def rate_hz(self) -> float:
        """The configured output data rate, Hz."""

    @property
    @abstractmethod
    def ranges(self) -> dict:
        """Full-scale ranges in SI: ``{"gyr": rad/s, "acc": m/s², "mag": µT}``."""

    # ---- shared machinery ---------------------------------------------------------------
    @property
    def bus(self):
        """The injected bus object."""
        return self.regs.bus

    def check_id(
        self,
        reg: int,
        found: int,
        expected: Iterable[int],
        chip: str | None = None,
        address: int | None = None,
    ) -> None:
        """Raise :class:`WhoAmIError` unless ``found`` is one of ``expected``."""
        expected = tuple(expected)
        if found not in expected:
            raise WhoAmIError(
                chip or self.chip,
                self.address if address is None else address,
                reg,
                found,
                expected,
                self.bus_label,
            )

    def begin(self) -> I2CImu:
        """Identify the chip and run its init sequence, retrying transient bus errors."""
        self._retrying(self._bring_up, "bring-up", recover=False)
        return self

    def read_sample(self, t: float) -> Sample:
        """Read one sample stamped ``t`` (s), retrying and recovering on bus errors.

        Raises
        ------
        I2CBusError
            When every attempt of :attr:`retry` failed.
        WhoAmIError
            When a recovery finds a different chip at the address.
        """
        return self._retrying(lambda: self.read_raw(t), "sample read", recover=True)

    def _bring_up(self) -> None:
        self.regs.forget_bank()
        self.identify()
        self.configure()
