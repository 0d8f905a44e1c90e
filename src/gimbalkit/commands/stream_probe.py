"""What a serial stream that gives no samples looks like: bytes, and which protocol.

When ``gimbalkit record`` gets nothing valid from a serial source, it reads the port for
a moment and runs both decoders over the bytes: the firmware bridge's COBS frames
(``firmware_bridge/PROTOCOL.md``: ``0x00``-delimited, CRC-16/CCITT-FALSE) and WitMotion's
11-byte packets (WitMotion WT901 manual: header ``0x55``, type ``0x51``-``0x5F``, 8-bit
sum). Whichever finds valid frames names the URI scheme the device needs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

#: URI scheme of each protocol the probe recognises.
SCHEMES = {"bridge": "serial", "wit": "wit"}
#: What each protocol is called in a message.
NAMES = {"bridge": "gimbalkit bridge frames", "wit": "WitMotion 0x55 packets"}


@dataclass(frozen=True)
class StreamGuess:
    """What the probe saw on a port.

    Attributes
    ----------
    nbytes : int
        Bytes read.
    valid : dict
        Protocol (``"bridge"``, ``"wit"``) -> valid frames/packets found in the bytes.
    """

    nbytes: int
    valid: dict

    @property
    def protocol(self) -> str | None:
        """The protocol with the most valid frames, or None when neither decodes."""
        best = max(self.valid, key=lambda k: self.valid[k])
        return best if self.valid[best] > 0 else None

    def describe(self) -> str:
        """One sentence: the byte count and which protocol the bytes look like."""
        if self.nbytes == 0:
            return "no bytes at all arrived (is the device powered and streaming, at this baud?)"
        p = self.protocol
        if p is None:
            return (
                f"{self.nbytes} bytes arrived, with no valid bridge frame or WitMotion packet "
                "(a wrong baud rate reads as noise)"
            )
        return f"{self.nbytes} bytes arrived; they look like {NAMES[p]} ({self.valid[p]} valid)"


def classify(data: bytes) -> StreamGuess:
    """Run the bridge and WitMotion decoders over ``data`` and count valid frames of each.

    Parameters
    ----------
    data : bytes
        Raw bytes read from a port.

    Returns
    -------
    StreamGuess
    """
    from gimbalkit.devices.bridge.protocol import FrameDecoder
    from gimbalkit.devices.witmotion import WitDecoder

    bridge = FrameDecoder(synced=False)
    bridge.feed(data)
    wit = WitDecoder()
    wit.feed(data)
    return StreamGuess(len(data), {"bridge": bridge.counters.frames, "wit": wit.counters.packets})


def probe(port: str, baud: int, seconds: float = 0.5) -> StreamGuess:
    """Read ``port`` at ``baud`` for ``seconds`` (real pyserial) and :func:`classify` the bytes.

    Raises
    ------
    OSError
        The port cannot be opened (pyserial's SerialException is one).
    """
    import serial

    data = bytearray()
    with serial.Serial(port, baud, timeout=0.05) as ser:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            data += ser.read(4096)
    return classify(bytes(data))


__all__ = ["NAMES", "SCHEMES", "StreamGuess", "classify", "probe"]
