"""CRC-16/CCITT-FALSE, the checksum of the bridge wire protocol (PROTOCOL.md, "Framing").

Parameters (Williams, "A painless guide to CRC error detection algorithms", 1993, and the
Greg Cook CRC catalogue entry CRC-16/IBM-3740, alias CCITT-FALSE): width 16, poly 0x1021,
init 0xFFFF, no input or output reflection, xorout 0. Check value of ASCII "123456789"
is 0x29B1.
"""

from __future__ import annotations

CRC16_POLY = 0x1021
CRC16_INIT = 0xFFFF


def _make_table() -> tuple[int, ...]:
    # One entry per leading byte: the remainder of (byte << 8) shifted through the poly
    # eight times (MSB first, since the algorithm is unreflected).
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ CRC16_POLY) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_TABLE = _make_table()


def crc16_ccitt_false(data: bytes | bytearray | memoryview, crc: int = CRC16_INIT) -> int:
    """CRC-16/CCITT-FALSE of ``data``.

    Parameters
    ----------
    data : bytes-like
        Bytes to checksum.
    crc : int
        Running value to continue from (default: the algorithm's init, 0xFFFF), so a
        message may be checksummed in pieces.

    Returns
    -------
    int
        The 16-bit CRC, 0 … 0xFFFF.
    """
    table = _TABLE
    for b in bytes(data):
        crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ b]
    return crc


def crc16_ccitt_false_bitwise(data: bytes | bytearray | memoryview, crc: int = CRC16_INIT) -> int:
    """Bit-at-a-time reference of :func:`crc16_ccitt_false` (slow; for tests and clarity).

    Parameters
    ----------
    data : bytes-like
        Bytes to checksum.
    crc : int
        Running value to continue from.

    Returns
    -------
    int
        The 16-bit CRC.
    """
    for b in bytes(data):
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ CRC16_POLY) if crc & 0x8000 else (crc << 1)
            crc &= 0xFFFF
    return crc
