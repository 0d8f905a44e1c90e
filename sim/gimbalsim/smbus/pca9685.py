"""Register model of the NXP PCA9685 16-channel PWM controller (hobby servos).

Modelled from the PCA9685 datasheet (NXP, rev. 4):

- MODE1 0x00 (RESTART 0x80, AI 0x20, SLEEP 0x10, ALLCALL 0x01; power-on 0x11), MODE2
  0x01 (power-on 0x04 OUTDRV); LEDn_ON_L/ON_H/OFF_L/OFF_H at 0x06 + 4n, bit 4 of ON_H full
  on, of OFF_H full off (full off wins); ALL_LED 0xFA-0xFD (write-only, applied to every
  channel); PRE_SCALE 0xFE (power-on 0x1E).
- Auto-increment only while MODE1.AI is set: without it a burst writes one register.
- PRE_SCALE is writable only while SLEEP is set (other writes are blocked and recorded
  as violations); after clearing SLEEP the oscillator needs 500 µs before RESTART.
- Output frequency = osc / (4096 · (PRE_SCALE + 1)); ``osc_hz`` is this chip's real
  oscillator, which the driver can only know as a calibration value.

:meth:`PCA9685Model.pulse_us` decodes what a channel outputs, for tests and rig models.
"""

from __future__ import annotations

from gimbalsim.smbus.model import RegisterModel

MODE1, MODE2, PRE_SCALE = 0x00, 0x01, 0xFE
RESTART, AI, SLEEP = 0x80, 0x20, 0x10
LED0 = 0x06
ALL_LED = 0xFA
WAKE_SETTLE_S = 500e-6


class PCA9685Model(RegisterModel):
    """PCA9685 on the fake bus.

    Parameters
    ----------
    address : int or None
        Default 0x40.
    osc_hz : float
        The chip's actual internal oscillator frequency (nominal 25 MHz; real parts
        differ by a few percent).
    """

    name = "PCA9685"
    default_address = 0x40

    def __init__(self, address=None, *, osc_hz: float = 25e6) -> None:
        self.osc_hz = float(osc_hz)
        self._woke_at: float | None = None
        self._restart_flag = False
        super().__init__(address, None)

    def reset_registers(self) -> None:
        super().reset_registers()
        self.mem[MODE1] = 0x11
        self.mem[MODE2] = 0x04
        self.mem[PRE_SCALE] = 0x1E
        for ch in range(16):
            self.mem[LED0 + 4 * ch + 3] = 0x10  # LEDn_OFF_H: full off at power-on
        self._woke_at = None
        self._restart_flag = False

    # ---- state -------------------------------------------------------------------------------
    @property
    def asleep(self) -> bool:
        """MODE1.SLEEP: oscillator off, no outputs."""
        return bool(self.mem[MODE1] & SLEEP)

    @property
    def prescale(self) -> int:
        """PRE_SCALE register."""
        return self.mem[PRE_SCALE]

    @property
    def frequency_hz(self) -> float:
        """PWM frequency the outputs actually run at, Hz."""
        return self.osc_hz / (4096.0 * (self.prescale + 1))

    def channel_counts(self, channel: int) -> tuple[int, int, bool, bool]:
        """(on count, off count, full on, full off) of a channel's registers."""
        if not 0 <= channel < 16:
            raise ValueError(f"PCA9685 channel {channel} is not 0-15")
        b = LED0 + 4 * channel
        on_l, on_h, off_l, off_h = self.mem[b : b + 4]
        return (
            on_l | ((on_h & 0x0F) << 8),
            off_l | ((off_h & 0x0F) << 8),
            bool(on_h & 0x10),
            bool(off_h & 0x10),
        )

    def pulse_us(self, channel: int) -> float | None:
        """High time of ``channel`` per period, µs; None when it outputs nothing (full off
        or the chip asleep)."""
        on, off, full_on, full_off = self.channel_counts(channel)
        if self.asleep or full_off:
            return None
        period_us = 1e6 / self.frequency_hz
        if full_on:
            return period_us
        return ((off - on) % 4096) * period_us / 4096.0

    # ---- registers ----------------------------------------------------------------------------
    def next_reg(self, start: int, i: int) -> int:
        return (start + i) & 0xFF if self.mem[MODE1] & AI else start

    def read_reg(self, reg: int) -> int:
        if ALL_LED <= reg <= 0xFD:
            return 0  # ALL_LED registers read as zero
        if reg == MODE1:
            return (self.mem[MODE1] & 0x7F) | (RESTART if self._restart_flag else 0)
        return self.mem[reg]

    def write_reg(self, reg: int, value: int) -> None:
        if reg == MODE1:
            self._write_mode1(value)
        elif reg == PRE_SCALE:
            if not self.asleep:
                self.violation(f"PRE_SCALE write {value} while awake (blocked: SLEEP must be set)")
                return
            if value < 3:
                value = 3  # the chip clamps PRE_SCALE to ≥ 3
            self.mem[reg] = value
        elif ALL_LED <= reg <= 0xFD:
            for ch in range(16):
                self.mem[LED0 + 4 * ch + (reg - ALL_LED)] = value
        else:
            self.mem[reg] = value

    def _write_mode1(self, value: int) -> None:
        now = self.now()
        was_asleep = self.asleep
        if value & RESTART:
            if self._woke_at is None or now - self._woke_at < WAKE_SETTLE_S - 1e-9:
                self.violation("RESTART set less than 500 µs after clearing SLEEP")
            self._restart_flag = False  # writing 1 clears RESTART
        if value & SLEEP and not was_asleep:
            self._restart_flag = any(self.pulse_us(ch) is not None for ch in range(16))
        self.mem[MODE1] = value & 0x7F
        if was_asleep and not value & SLEEP:
            self._woke_at = now
