"""Terminal key bytes to key names, and key names to manual commands. No I/O.

A terminal sends the arrow keys as escape sequences: ``ESC [ A`` .. ``ESC [ D`` (ECMA-48
CSI with final bytes A up, B down, C right, D left; a modifier such as Shift arrives as
parameters, ``ESC [ 1 ; 2 C``) or, in the application cursor-key mode, ``ESC O A`` ..
``ESC O D`` (DEC VT100 SS3). A read may split a sequence anywhere, so
:class:`KeyDecoder` keeps an unfinished one until the rest arrives.

A terminal sends no key-release, only the key again at its auto-repeat rate while it is
held: an arrow therefore *latches* a rate on its axis (:class:`KeyboardMap`), auto-repeat
keeps it alive, and the dead-man rule stops it once the key has been released for the
timeout (or at once with space).
"""

from __future__ import annotations

import math

from gimbalkit.control.manual_input.actions import Command

ARROWS = {"A": "up", "B": "down", "C": "right", "D": "left"}

#: The keyboard's bindings: key name -> action (arrows move; see the manual-mode guide).
KEY_ACTIONS = {
    " ": "hold",
    "m": "manual",
    "s": "stabilise",
    "c": "centre",
    "p": "park",
    "+": "faster",
    "=": "faster",
    "-": "slower",
    "_": "slower",
    "q": "quit",
}

#: One line of help for the terminal, printed when keyboard input starts.
KEY_HELP = (
    "manual (keyboard): arrows move, space hold, m manual, s stabilise, c centre, p park, "
    "+/- faster/slower, q quit, Ctrl-C stop"
)

_ESC = 0x1B


class KeyDecoder:
    """Turns the bytes a terminal sends into key names, across any split of the stream.

    Names: ``"up"``, ``"down"``, ``"left"``, ``"right"`` for the arrows, the character
    itself (lower-cased) for a printable key, ``"other"`` for any other escape sequence or
    control byte.
    """

    def __init__(self):
        self._pending = bytearray()

    def feed(self, data: bytes) -> list[str]:
        """The keys completed by ``data`` (bytes just read from the terminal)."""
        buf = self._pending + bytes(data)
        keys: list[str] = []
        i = 0
        n = len(buf)
        while i < n:
            b = buf[i]
            if b != _ESC:
                keys.append(chr(b).lower() if 0x20 <= b < 0x7F else "other")
                i += 1
                continue
            if i + 1 >= n:
                break  # a lone ESC so far: wait for the rest
            intro = buf[i + 1]
            if intro == ord("O"):  # SS3: one final byte
                if i + 2 >= n:
                    break
                keys.append(ARROWS.get(chr(buf[i + 2]), "other"))
                i += 3
                continue
            if intro != ord("["):
                # ESC followed by something else (Alt+key, or a lone ESC press): drop the ESC.
                keys.append("other")
                i += 1
                continue
            # CSI: parameter bytes 0x30-0x3F, intermediates 0x20-0x2F, one final 0x40-0x7E.
            j = i + 2
            while j < n and 0x20 <= buf[j] <= 0x3F:
                j += 1
            if j >= n:
                break
            final = buf[j]
            keys.append(ARROWS.get(chr(final), "other") if 0x40 <= final <= 0x7E else "other")
            i = j + 1
        self._pending = bytearray(buf[i:])
        return keys

    @property
    def pending(self) -> bytes:
        """Bytes of an unfinished escape sequence held for the next :meth:`feed`."""
        return bytes(self._pending)


class KeyboardMap:
    """Key names to :class:`~gimbalkit.control.manual_input.actions.Command` values.

    Parameters
    ----------
    rate : float
        The rate an arrow latches, rad/s (> 0).
    max_rate : float
        The most ``faster`` may raise it to, rad/s (>= ``rate``).

    Attributes
    ----------
    rate : float
        The present arrow rate, rad/s (``faster`` doubles it, ``slower`` halves it, between
        ``rate / 8`` and ``max_rate``).
    """

    def __init__(self, rate: float, max_rate: float):
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"key rate must be > 0 rad/s, got {rate!r}")
        if not (math.isfinite(max_rate) and max_rate >= rate):
            raise ValueError(f"max rate must be >= the key rate {rate!r}, got {max_rate!r}")
        self.rate = float(rate)
        self.min_rate = self.rate / 8.0
        self.max_rate = float(max_rate)

    def command(self, key: str) -> Command | None:
        """The command for one key, or None for a key with no binding."""
        r = self.rate
        if key == "right":
            return Command("rate", right=r, detail=key)
        if key == "left":
            return Command("rate", right=-r, detail=key)
        if key == "up":
            return Command("rate", up=r, detail=key)
        if key == "down":
            return Command("rate", up=-r, detail=key)
        action = KEY_ACTIONS.get(key)
        if action is None:
            return None
        if action == "faster":
            self.rate = min(self.max_rate, 2.0 * self.rate)
        elif action == "slower":
            self.rate = max(self.min_rate, 0.5 * self.rate)
        return Command(action, detail=repr(key))


__all__ = ["ARROWS", "KEY_ACTIONS", "KEY_HELP", "KeyDecoder", "KeyboardMap"]
