"""Declarative register maps over an injected SMBus.

A driver declares its chip's registers as class attributes::

    class MPU6050(I2CImu):
        who_am_i = UInt8(0x75, readonly=True)
        gyro_fs_sel = Bits(0x1B, lsb=3, width=2)
        motion = Struct(0x3B, ">7h")          # big-endian, 14 bytes

and reads or writes them as attributes (``self.gyro_fs_sel = 1``). Each descriptor talks
to the instance's :class:`RegisterAccessor` (attribute ``regs``), the one object that owns
the bus, so a fake bus tests the register map with no hardware.

The accessor splits reads and writes longer than the SMBus block limit (32 bytes,
``I2C_SMBUS_BLOCK_MAX`` in the Linux ``i2c-dev`` API that smbus2 wraps: it raises
ValueError above it) into consecutive chunks; that is only correct for registers that
auto-increment, which is the case for every multi-byte register this package declares.
"""

from __future__ import annotations

import struct
from typing import Any

#: Linux i2c-dev / smbus2 block transfer limit, bytes.
SMBUS_BLOCK_MAX = 32


class RegisterAccessor:
    """The owner of one device's bus traffic: address, optional register banks, chunking.

    Parameters
    ----------
    bus : smbus2.SMBus-like
        Anything with ``read_byte_data``, ``write_byte_data``, ``read_i2c_block_data`` and
        ``write_i2c_block_data`` (smbus2's signatures).
    address : int
        7-bit I2C address.
    bank_register : int or None
        Register that selects a register bank (written as ``bank << bank_shift``), present
        at the same address in every bank (ICM-20948: REG_BANK_SEL 0x7F, bank in bits 5:4).
    bank_shift : int
        Bit position of the bank number in ``bank_register``.
    auto_increment_flag : int
        OR-ed onto the register address of multi-byte transfers, for parts whose
        sub-address MSb requests auto-increment (ST's LIS3MDL: 0x80).
    """

    def __init__(
        self,
        bus,
        address: int,
        *,
        bank_register: int | None = None,
        bank_shift: int = 4,
        auto_increment_flag: int = 0,
    ) -> None:
        if not 0x03 <= address <= 0x77:
            raise ValueError(f"I2C address 0x{address:02X} is outside the 7-bit range 0x03-0x77")
        self.bus = bus
        self.address = address
        self.bank_register = bank_register
        self.bank_shift = bank_shift
        self.auto_increment_flag = auto_increment_flag
        self._bank: int | None = None  # unknown until first selected

    def _io(self, fn, *args):
        """Call a bus method; an OSError leaves with the address it happened at
        (``exc.i2c_address``), so a driver of two chips can say which one failed."""
        try:
            return fn(*args)
        except OSError as exc:
            if getattr(exc, "i2c_address", None) is None:
                exc.i2c_address = self.address
            raise

    def forget_bank(self) -> None:
        """Forget the cached bank (after a reset or a bus error the chip may be elsewhere)."""
        self._bank = None

    def select_bank(self, bank: int | None) -> None:
        """Switch register bank if ``bank`` differs from the cached one."""
        if bank is None or self.bank_register is None or bank == self._bank:
            return
        self._bank = None  # if the write fails, the bank is unknown
        self._io(self.bus.write_byte_data, self.address, self.bank_register, (bank << self.bank_shift) & 0xFF)
        self._bank = bank

    def read_u8(self, reg: int, bank: int | None = None) -> int:
        """Read one register byte."""
        self.select_bank(bank)
        return self._io(self.bus.read_byte_data, self.address, reg) & 0xFF

    def write_u8(self, reg: int, value: int, bank: int | None = None) -> None:
        """Write one register byte (0-255)."""
        if not 0 <= value <= 0xFF:
            raise ValueError(
                f"register 0x{reg:02X} of device 0x{self.address:02X}: value {value} does not fit a byte"
            )
        self.select_bank(bank)
        self._io(self.bus.write_byte_data, self.address, reg, value)
        if reg == self.bank_register:
            self._bank = (value >> self.bank_shift) & 0x0F

    def read(self, reg: int, n: int, bank: int | None = None) -> bytes:
        """Read ``n`` consecutive bytes from ``reg`` in chunks of at most 32."""
        self.select_bank(bank)
        if n == 1:
            return bytes([self._io(self.bus.read_byte_data, self.address, reg) & 0xFF])
        out = bytearray()
        while len(out) < n:
            k = min(SMBUS_BLOCK_MAX, n - len(out))
            sub = (reg + len(out)) | self.auto_increment_flag
            out += bytes(self._io(self.bus.read_i2c_block_data, self.address, sub, k))
        return bytes(out)

    def write(self, reg: int, data: bytes, bank: int | None = None) -> None:
        """Write consecutive bytes from ``reg`` in chunks of at most 32."""
        self.select_bank(bank)
        data = bytes(data)
        if len(data) == 1:
            self._io(self.bus.write_byte_data, self.address, reg, data[0])
            return
        for i in range(0, len(data), SMBUS_BLOCK_MAX):
            sub = (reg + i) | self.auto_increment_flag
            self._io(self.bus.write_i2c_block_data, self.address, sub, list(data[i : i + SMBUS_BLOCK_MAX]))


class _Register:
    """Common part of the descriptors: register address, bank, read-only flag."""

    def __init__(
        self, reg: int, *, bank: int | None = None, readonly: bool = False, accessor: str = "regs"
    ) -> None:
        self.reg = reg
        self.bank = bank
        self.readonly = readonly
        self.accessor = accessor
        self.name = f"0x{reg:02X}"

    def __set_name__(self, owner, name: str) -> None:
        self.name = name

    def _regs(self, obj) -> RegisterAccessor:
        return getattr(obj, self.accessor)

    def _check_writable(self) -> None:
        if self.readonly:
            raise AttributeError(f"register {self.name} (0x{self.reg:02X}) is read-only")

    def __get__(self, obj, objtype=None) -> Any:
        if obj is None:
            return self
        return self.get(self._regs(obj))

    def __set__(self, obj, value) -> None:
        self._check_writable()
        self.set(self._regs(obj), value)

    def get(self, regs: RegisterAccessor) -> Any:  # pragma: no cover - abstract
        raise NotImplementedError

    def set(self, regs: RegisterAccessor, value) -> None:  # pragma: no cover - abstract
        raise NotImplementedError


class UInt8(_Register):
    """A whole one-byte register, read and written as an int 0-255."""

    def get(self, regs):
        return regs.read_u8(self.reg, self.bank)

    def set(self, regs, value):
        regs.write_u8(self.reg, int(value), self.bank)


class Bits(_Register):
    """A bit field ``width`` bits wide starting at bit ``lsb`` of a one-byte register.

    Writing reads the register first and changes only the field (read-modify-write).
    """

    def __init__(self, reg: int, lsb: int, width: int = 1, **kw) -> None:
        super().__init__(reg, **kw)
        if not (0 <= lsb and width >= 1 and lsb + width <= 8):
            raise ValueError(f"bit field {lsb}+{width} does not fit in a byte")
        self.lsb = lsb
        self.width = width
        self.mask = ((1 << width) - 1) << lsb

    def get(self, regs):
        return (regs.read_u8(self.reg, self.bank) & self.mask) >> self.lsb

    def set(self, regs, value):
        value = int(value)
        if not 0 <= value < (1 << self.width):
            raise ValueError(f"field {self.name}: {value} does not fit in {self.width} bit(s)")
        old = regs.read_u8(self.reg, self.bank)
        regs.write_u8(self.reg, (old & ~self.mask & 0xFF) | (value << self.lsb), self.bank)


class Bit(Bits):
    """A single flag bit, read and written as a bool."""

    def __init__(self, reg: int, bit: int, **kw) -> None:
        super().__init__(reg, bit, 1, **kw)

    def get(self, regs):
        return bool(super().get(regs))

    def set(self, regs, value):
        super().set(regs, 1 if value else 0)


class Struct(_Register):
    """Consecutive registers unpacked with a :mod:`struct` format.

    The format's byte-order prefix carries the chip's endianness: ``">"`` for
    InvenSense (high byte first), ``"<"`` for Asahi Kasei, Bosch and ST (low byte first).
    Reads return a tuple of ints (a single value when the format has one field).
    """

    def __init__(self, reg: int, fmt: str, **kw) -> None:
        super().__init__(reg, **kw)
        if fmt[:1] not in "<>":
            raise ValueError(f"struct format {fmt!r} must start with '<' or '>' (chip endianness)")
        self.fmt = struct.Struct(fmt)

    @property
    def size(self) -> int:
        """Number of bytes the register group spans."""
        return self.fmt.size

    def get(self, regs):
        values = self.fmt.unpack(regs.read(self.reg, self.fmt.size, self.bank))
        return values[0] if len(values) == 1 else values

    def set(self, regs, value):
        values = value if isinstance(value, (tuple, list)) else (value,)
        regs.write(self.reg, self.fmt.pack(*values), self.bank)


class Block(_Register):
    """``n`` consecutive registers read and written as raw bytes (e.g. calibration blobs)."""

    def __init__(self, reg: int, n: int, **kw) -> None:
        super().__init__(reg, **kw)
        self.n = n

    def get(self, regs):
        return regs.read(self.reg, self.n, self.bank)

    def set(self, regs, value):
        value = bytes(value)
        if len(value) != self.n:
            raise ValueError(f"register block {self.name} takes {self.n} bytes, got {len(value)}")
        regs.write(self.reg, value, self.bank)


def code_for(table: dict, value, what: str) -> Any:
    """Look up a configuration code, with an error that lists the allowed values.

    Parameters
    ----------
    table : dict
        Allowed value -> register code.
    value
        The requested setting (e.g. a range in g).
    what : str
        What the setting is, for the error message (e.g. ``"MPU-6050 accel range (g)"``).
    """
    try:
        return table[value]
    except (KeyError, TypeError):
        allowed = ", ".join(str(k) for k in table)
        raise ValueError(f"{what}: {value!r} is not supported; choose one of {allowed}") from None
