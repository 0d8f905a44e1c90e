"""A fake SMBus with smbus2's method signatures, dispatching to register models by address.

Use it wherever code takes an ``smbus2.SMBus``::

    from gimbalsim.smbus import FakeSMBus, MPU6050Model
    bus = FakeSMBus()
    mpu = bus.attach(MPU6050Model())
    bus.read_byte_data(0x68, 0x75)          # -> 0x68

It keeps smbus2's limits and failure modes: block transfers above 32 bytes raise
ValueError (``I2C_SMBUS_BLOCK_MAX``), an address nobody answers raises ``OSError`` errno
121 (no ACK, as the Linux i2c-dev driver reports it), and errors can be injected by count
or probability (errno 121 no ACK, 5 bus fault, 110 timeout, 16 busy). Every transfer is
logged in :attr:`FakeSMBus.log`.
"""

from __future__ import annotations

import errno as _errno
import os
import random
from dataclasses import dataclass

from gimbalsim.smbus.clock import VirtualClock
from gimbalsim.smbus.model import RegisterModel

#: smbus2's I2C_SMBUS_BLOCK_MAX.
BLOCK_MAX = 32
#: i2c_msg flag of a read message (linux/i2c.h I2C_M_RD).
I2C_M_RD = 0x0001


@dataclass(frozen=True)
class Transfer:
    """One logged bus transaction."""

    t: float
    op: str  # "read" or "write"
    address: int
    register: int | None
    data: bytes


@dataclass
class Fault:
    """An injected error: raised on matching transfers ``count`` times or with ``probability``."""

    errno: int
    count: int | None = None
    probability: float = 0.0
    address: int | None = None
    ops: frozenset | None = None
    skip: int = 0  # let this many matching transfers through first
    raised: int = 0

    def matches(self, op: str, address: int) -> bool:
        return (self.address is None or self.address == address) and (self.ops is None or op in self.ops)


class i2c_msg:  # noqa: N801 - same name and shape as smbus2.i2c_msg
    """An ``smbus2.i2c_msg`` look-alike (``addr``, ``flags``, ``len``, ``buf``; iterable)."""

    def __init__(self, addr: int, flags: int, buf: bytearray) -> None:
        self.addr = addr
        self.flags = flags
        self.buf = buf
        self.len = len(buf)

    @staticmethod
    def read(address: int, length: int) -> i2c_msg:
        """A read of ``length`` bytes from ``address``."""
        return i2c_msg(address, I2C_M_RD, bytearray(length))

    @staticmethod
    def write(address: int, buf) -> i2c_msg:
        """A write of ``buf`` (bytes, list of ints or str) to ``address``."""
        data = bytes(map(ord, buf)) if isinstance(buf, str) else bytes(buf)
        return i2c_msg(address, 0, bytearray(data))

    def __iter__(self):
        return iter(bytes(self.buf[: self.len]))

    def __len__(self) -> int:
        return self.len

    def __bytes__(self) -> bytes:
        return bytes(self.buf[: self.len])

    def __repr__(self) -> str:
        return f"i2c_msg({self.addr},{self.flags},{bytes(self)!r})"


def _msg_bytes(msg) -> bytes:
    return bytes(msg)


def _fill_msg(msg, data: bytes) -> None:
    if isinstance(msg.buf, bytearray):
        msg.buf[: len(data)] = data
    else:  # a real smbus2.i2c_msg: buf is a ctypes char pointer
        import ctypes

        ctypes.memmove(msg.buf, data, len(data))


class FakeSMBus:
    """Stand-in for ``smbus2.SMBus`` backed by register models.

    Parameters
    ----------
    bus : int, str or None
        Accepted and ignored (smbus2's bus number or path), kept for the same signature.
    force : bool
        Accepted and ignored, as ``smbus2.SMBus(force=...)``.
    clock : VirtualClock-like or None
        Object with ``now()`` (and ``sleep()``) shared with the models; a fresh
        :class:`VirtualClock` when None.
    devices : iterable of register models
        Attached at construction (see :meth:`attach`).
    """

    def __init__(self, bus=None, force: bool = False, *, clock=None, devices=()) -> None:
        self.bus_id = bus
        self.force = force
        self.clock = clock if clock is not None else VirtualClock()
        self.devices: dict[int, RegisterModel] = {}
        self.log: list[Transfer] = []
        self.faults: list[Fault] = []
        self.closed = False
        self._rng = random.Random(0)
        self._pointer: dict[int, int] = {}
        for dev in devices:
            self.attach(dev)

    # ---- set-up ---------------------------------------------------------------------------
    def attach(self, model, address: int | None = None):
        """Put ``model`` on the bus at ``address`` (default: its own); returns the model."""
        addr = model.address if address is None else address
        if addr in self.devices and self.devices[addr] is not model:
            raise ValueError(f"address 0x{addr:02X} is already taken by {self.devices[addr]!r}")
        model.address = addr
        self.devices[addr] = model
        model.attach(self)
        return model

    def detach(self, address: int) -> None:
        """Remove the device at ``address`` (it stops answering: errno 121)."""
        self.devices.pop(address, None)

    def inject(
        self,
        errno: int,
        *,
        count: int | None = None,
        probability: float = 0.0,
        address: int | None = None,
        ops=None,
        skip: int = 0,
        seed: int | None = None,
    ) -> Fault:
        """Make matching transfers fail with ``OSError(errno)``.

        Parameters
        ----------
        errno : int
            121 no ACK, 5 bus fault, 110 timeout, 16 busy (any errno is accepted).
        count : int or None
            Fail the next ``count`` matching transfers; None with ``probability`` > 0 fails
            at random forever.
        probability : float
            Chance each matching transfer fails (when ``count`` is None).
        address : int or None
            Only transfers to this address (None: all).
        ops : iterable of {"read", "write"} or None
            Only these directions.
        skip : int
            Let this many matching transfers succeed first.
        seed : int or None
            Reseed the random source (for reproducible probabilistic faults).
        """
        if count is None and not probability > 0:
            raise ValueError("inject needs count=N or probability>0")
        if seed is not None:
            self._rng.seed(seed)
        fault = Fault(errno, count, probability, address, None if ops is None else frozenset(ops), skip)
        self.faults.append(fault)
        return fault

    def clear_faults(self) -> None:
        """Remove every injected fault."""
        self.faults.clear()

    # ---- smbus2 API ----------------------------------------------------------------------
    def open(self, bus) -> None:
        """Reopen (smbus2 signature)."""
        self.bus_id = bus
        self.closed = False

    def close(self) -> None:
        """Close; further transfers raise OSError EBADF like a closed file descriptor."""
        self.closed = True

    def __enter__(self) -> FakeSMBus:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def read_byte(self, i2c_addr: int, force=None) -> int:
        """Read one byte at the device's current register pointer."""
        dev = self._start("read", i2c_addr)
        reg = self._pointer.get(i2c_addr, 0)
        data = dev.read(reg, 1)
        self._log("read", i2c_addr, reg, data)
        return data[0]

    def write_byte(self, i2c_addr: int, value: int, force=None) -> None:
        """Send one byte: sets the device's register pointer."""
        self._start("write", i2c_addr)
        self._pointer[i2c_addr] = value & 0xFF
        self._log("write", i2c_addr, None, bytes([value & 0xFF]))

    def read_byte_data(self, i2c_addr: int, register: int, force=None) -> int:
        """Read one register."""
        return self._read(i2c_addr, register, 1)[0]

    def write_byte_data(self, i2c_addr: int, register: int, value: int, force=None) -> None:
        """Write one register."""
        self._write(i2c_addr, register, bytes([self._byte(value)]))

    def read_word_data(self, i2c_addr: int, register: int, force=None) -> int:
        """Read two registers as an SMBus word (low byte first)."""
        lo, hi = self._read(i2c_addr, register, 2)
        return lo | (hi << 8)

    def write_word_data(self, i2c_addr: int, register: int, value: int, force=None) -> None:
        """Write an SMBus word (low byte first)."""
        self._write(i2c_addr, register, bytes([value & 0xFF, (value >> 8) & 0xFF]))

    def read_i2c_block_data(self, i2c_addr: int, register: int, length: int, force=None) -> list:
        """Read ``length`` (≤ 32) bytes from ``register`` on; a list of ints like smbus2."""
        if length > BLOCK_MAX:
            raise ValueError(f"Desired block length over {BLOCK_MAX} bytes")
        return list(self._read(i2c_addr, register, length))

    def write_i2c_block_data(self, i2c_addr: int, register: int, data, force=None) -> None:
        """Write up to 32 bytes from ``register`` on."""
        data = bytes(self._byte(v) for v in data)
        if len(data) > BLOCK_MAX:
            raise ValueError(f"Data length cannot exceed {BLOCK_MAX} bytes")
        self._write(i2c_addr, register, data)

    def i2c_rdwr(self, *i2c_msgs) -> None:
        """Combined transfer: a write sets the register pointer (and writes any further
        bytes), a following read reads from it; no 32-byte limit (as in smbus2)."""
        for msg in i2c_msgs:
            addr = msg.addr
            if msg.flags & I2C_M_RD:
                dev = self._start("read", addr)
                reg = self._pointer.get(addr, 0)
                data = bytes(dev.read(reg, msg.len))
                _fill_msg(msg, data)
                self._log("read", addr, reg, data)
            else:
                payload = _msg_bytes(msg)
                if not payload:
                    self._start("write", addr)
                    continue
                reg = payload[0]
                self._pointer[addr] = reg
                if len(payload) > 1:
                    self._write(addr, reg, payload[1:])
                else:
                    self._start("write", addr)
                    self._log("write", addr, reg, b"")

    # ---- inspection -------------------------------------------------------------------------
    def transfers(self, address: int | None = None, op: str | None = None) -> list[Transfer]:
        """Logged transfers, filtered by address and direction."""
        return [
            x for x in self.log if (address is None or x.address == address) and (op is None or x.op == op)
        ]

    # ---- internals ----------------------------------------------------------------------------
    @staticmethod
    def _byte(value) -> int:
        value = int(value)
        if not 0 <= value <= 0xFF:
            raise ValueError(f"byte value {value} is outside 0-255")
        return value

    def _start(self, op: str, address: int):
        if self.closed:
            raise OSError(_errno.EBADF, "I2C bus is closed")
        for fault in list(self.faults):
            if not fault.matches(op, address):
                continue
            if fault.skip > 0:
                fault.skip -= 1
                continue
            if fault.count is not None:
                fault.count -= 1
                if fault.count <= 0:
                    self.faults.remove(fault)
                fault.raised += 1
                raise OSError(fault.errno, os.strerror(fault.errno))
            if self._rng.random() < fault.probability:
                fault.raised += 1
                raise OSError(fault.errno, os.strerror(fault.errno))
        dev = self.devices.get(address)
        if dev is None:
            raise OSError(121, os.strerror(121))  # nobody ACKed the address
        dev.check_alive()
        return dev

    def _read(self, address: int, register: int, n: int) -> bytes:
        dev = self._start("read", address)
        data = bytes(dev.read(register, n))
        self._pointer[address] = (register + n) & 0xFF
        self._log("read", address, register, data)
        return data

    def _write(self, address: int, register: int, data: bytes) -> None:
        dev = self._start("write", address)
        dev.write(register, data)
        self._pointer[address] = (register + len(data)) & 0xFF
        self._log("write", address, register, data)

    def _log(self, op, address, register, data) -> None:
        self.log.append(Transfer(self.clock.now(), op, address, register, bytes(data)))
