"""Base class of the register models the fake SMBus dispatches to.

A model holds the chip's register file (one 256-byte page per bank), applies the chip's
write semantics (resets, mode changes, read-only registers), refreshes its data registers
from a truth callable at the chip's output data rate, and records two things tests read:

- :attr:`RegisterModel.writes`: every register write as the chip applied it, in order,
  with the time and bank (the init sequence a driver ran);
- :attr:`RegisterModel.violations`: every datasheet rule the client broke (a write during a
  reset wait, PRE_SCALE written while awake, a mode change without power-down...).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gimbalsim.smbus.truth import Truth, TruthSample, as_truth_sample, still


@dataclass(frozen=True)
class RegWrite:
    """One applied register write."""

    t: float
    bank: int
    reg: int
    value: int


def counts(value: float, lsb_per_unit: float, lo: int = -32768, hi: int = 32767) -> int:
    """Quantise ``value`` to the nearest count and saturate like the ADC does."""
    return int(min(hi, max(lo, round(value * lsb_per_unit))))


def put_i16(mem: bytearray, reg: int, value: int, big_endian: bool) -> None:
    """Store a signed 16-bit value at ``reg`` (high byte first when ``big_endian``)."""
    raw = int(value).to_bytes(2, "big" if big_endian else "little", signed=True)
    mem[reg : reg + 2] = raw


class RegisterModel:
    """A chip on the fake bus.

    Parameters
    ----------
    address : int or None
        Bus address; the chip's default when None.
    truth : callable or None
        ``truth(t) -> TruthSample | (gyr, acc, mag[, q])`` in the sensor frame gimbalkit
        reports; a flat, still sensor when None (see :mod:`gimbalsim.smbus.truth`).
    """

    name = "device"
    default_address = 0x00

    def __init__(self, address: int | None = None, truth: Truth | None = None) -> None:
        self.address = self.default_address if address is None else address
        self.truth = truth if truth is not None else still()
        self.bus = None
        self.banks: dict[int, bytearray] = {0: bytearray(256)}
        self.bank = 0
        self.writes: list[RegWrite] = []
        self.violations: list[str] = []
        self.reset_registers()

    # ---- wiring -----------------------------------------------------------------------------
    def attach(self, bus) -> None:
        """Called by :meth:`FakeSMBus.attach`; models with companions attach them here."""
        self.bus = bus

    def now(self) -> float:
        """Bus time, s (0 while detached)."""
        return self.bus.clock.now() if self.bus is not None else 0.0

    def check_alive(self) -> None:
        """Raise ``OSError`` (errno 121) when the chip would not ACK right now."""

    # ---- register file ------------------------------------------------------------------------
    @property
    def mem(self) -> bytearray:
        """The register page of the current bank."""
        return self.banks[self.bank]

    def reset_registers(self) -> None:
        """Load power-on values (subclasses set theirs)."""
        for page in self.banks.values():
            page[:] = bytes(256)
        self.bank = 0

    def next_reg(self, start: int, i: int) -> int:
        """Register the ``i``-th byte of a burst starting at ``start`` goes to."""
        return (start + i) & 0xFF

    def read(self, reg: int, n: int) -> bytes:
        """Bus-facing burst read."""
        self.update()
        self.begin_read(reg, n)
        return bytes(self.read_reg(self.next_reg(reg, i)) & 0xFF for i in range(n))

    def write(self, reg: int, data: bytes) -> None:
        """Bus-facing burst write."""
        self.update()
        for i, value in enumerate(data):
            r = self.next_reg(reg, i)
            self.writes.append(RegWrite(self.now(), self.bank, r, value))
            self.write_reg(r, value)

    def begin_read(self, reg: int, n: int) -> None:
        """Hook before a burst read (e.g. to latch a consistent sample)."""

    def read_reg(self, reg: int) -> int:
        """Value of one register read (override for read side effects)."""
        return self.mem[reg]

    def write_reg(self, reg: int, value: int) -> None:
        """Apply one register write (override for write semantics)."""
        self.mem[reg] = value

    def update(self) -> None:
        """Hook before every access: advance internal state to :meth:`now`."""

    # ---- helpers for subclasses --------------------------------------------------------------
    def sample_truth(self, t: float) -> TruthSample:
        """The truth at ``t`` as a :class:`TruthSample`."""
        return as_truth_sample(self.truth(t))

    def violation(self, message: str) -> None:
        """Record a broken datasheet rule."""
        self.violations.append(f"t={self.now():.6f}s {self.name}@0x{self.address:02X}: {message}")

    def written(self, bank: int | None = None) -> list[tuple[int, int]]:
        """The applied writes as ``(reg, value)`` pairs (optionally of one bank)."""
        return [(w.reg, w.value) for w in self.writes if bank is None or w.bank == bank]

    def written_with_banks(self) -> list[tuple[int, int, int]]:
        """The applied writes as ``(bank, reg, value)`` triples."""
        return [(w.bank, w.reg, w.value) for w in self.writes]


class SampleTimer:
    """Tells a model when its next output sample is due at a given output data rate."""

    def __init__(self) -> None:
        self.index: int | None = None

    def due(self, now: float, rate_hz: float) -> float | None:
        """Time of the newest sample period boundary if one started since last call, else None."""
        k = math.floor(now * rate_hz + 1e-9)
        if k == self.index:
            return None
        self.index = k
        return k / rate_hz

    def reset(self) -> None:
        """Forget the last sample (after a reset or a rate change)."""
        self.index = None
