"""Consistent Overhead Byte Stuffing (COBS).

Cheshire & Baker, "Consistent Overhead Byte Stuffing", IEEE/ACM Trans. Networking 7(2),
1999. The encoding replaces every 0x00 by the distance to the next one, in blocks of at
most 254 data bytes each led by a code byte, so the output holds no 0x00 and 0x00 can
delimit frames. Overhead is one byte per started 254-byte block (one byte for the bridge
protocol's bodies, which are at most 32 bytes).

These functions work on one frame body; the 0x00 delimiter is added and stripped by the
caller (see :mod:`gimbalkit.devices.bridge.protocol`).
"""

from __future__ import annotations

from gimbalkit.errors import ProtocolError


class COBSDecodeError(ProtocolError):
    """Bytes that are not a valid COBS encoding (a zero byte, or a code past the end)."""


def cobs_encode(data: bytes | bytearray | memoryview) -> bytes:
    """COBS-encode ``data`` (without the trailing 0x00 delimiter).

    Parameters
    ----------
    data : bytes-like
        Any bytes, including 0x00.

    Returns
    -------
    bytes
        The encoding: no 0x00 in it, ``len(data) + 1`` bytes for ``len(data) <= 254``.
    """
    data = bytes(data)
    out = bytearray()
    block_start = 0  # index in data of the current block's first byte
    code_pos = 0  # index in out of the current block's code byte
    out.append(0)  # the first code byte, written once its run of non-zero bytes ends
    for i, b in enumerate(data):
        if b == 0:
            out[code_pos] = i - block_start + 1
            code_pos = len(out)
            out.append(0)
            block_start = i + 1
        else:
            out.append(b)
            if i - block_start + 1 == 254:
                # A full block (code 0xFF) carries no implied zero; start a new block,
                # unless the data ends exactly here (Cheshire & Baker §3: no trailing
                # empty block is needed after a final 254-byte run).
                out[code_pos] = 0xFF
                block_start = i + 1
                if block_start < len(data):
                    code_pos = len(out)
                    out.append(0)
                else:
                    code_pos = -1
    if code_pos >= 0:
        out[code_pos] = len(data) - block_start + 1
    return bytes(out)


def cobs_decode(data: bytes | bytearray | memoryview) -> bytes:
    """Decode one COBS-encoded frame (without its 0x00 delimiter).

    Parameters
    ----------
    data : bytes-like
        The encoded bytes.

    Returns
    -------
    bytes
        The original data.

    Raises
    ------
    COBSDecodeError
        If ``data`` is empty, contains 0x00, or a code byte points past the end.
    """
    data = bytes(data)
    n = len(data)
    if n == 0:
        raise COBSDecodeError("empty COBS frame")
    out = bytearray()
    i = 0
    while i < n:
        code = data[i]
        if code == 0:
            raise COBSDecodeError(f"zero byte at offset {i} inside a COBS frame")
        end = i + code
        if end > n:
            raise COBSDecodeError(
                f"COBS code 0x{code:02x} at offset {i} runs past the end of the {n}-byte frame"
            )
        block = data[i + 1 : end]
        if 0 in block:
            raise COBSDecodeError(f"zero byte at offset {i + 1 + block.index(0)} inside a COBS frame")
        out += block
        i = end
        # Every block except a full one (0xFF) and the last stands for a trailing zero.
        if code != 0xFF and i < n:
            out.append(0)
    return bytes(out)
