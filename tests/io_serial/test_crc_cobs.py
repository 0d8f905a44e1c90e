"""CRC-16/CCITT-FALSE and COBS against published check values and examples."""

from __future__ import annotations

import binascii

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gimbalkit.devices.bridge.cobs import COBSDecodeError, cobs_decode, cobs_encode
from gimbalkit.devices.bridge.crc import crc16_ccitt_false, crc16_ccitt_false_bitwise


def test_crc_check_value():
    # Catalogue check value of CRC-16/CCITT-FALSE (PROTOCOL.md, Framing).
    assert crc16_ccitt_false(b"123456789") == 0x29B1
    assert crc16_ccitt_false_bitwise(b"123456789") == 0x29B1


def test_crc_empty_is_init():
    assert crc16_ccitt_false(b"") == 0xFFFF


@given(st.binary(max_size=80))
def test_crc_table_matches_bitwise_and_stdlib(data):
    # binascii.crc_hqx is CRC-CCITT (poly 0x1021, unreflected) with a given initial value:
    # an oracle independent of our table.
    want = binascii.crc_hqx(data, 0xFFFF)
    assert crc16_ccitt_false(data) == want
    assert crc16_ccitt_false_bitwise(data) == want


@given(st.binary(max_size=60), st.binary(max_size=60))
def test_crc_incremental(a, b):
    assert crc16_ccitt_false(b, crc16_ccitt_false(a)) == crc16_ccitt_false(a + b)


def _seq(a, b):
    return bytes(range(a, b + 1))


# Standard COBS examples (Cheshire & Baker 1999 scheme; the table in Wikipedia's
# "Consistent Overhead Byte Stuffing" article), delimiter not included.
COBS_EXAMPLES = [
    (b"\x00", b"\x01\x01"),
    (b"\x00\x00", b"\x01\x01\x01"),
    (b"\x00\x11\x00", b"\x01\x02\x11\x01"),
    (b"\x11\x22\x00\x33", b"\x03\x11\x22\x02\x33"),
    (b"\x11\x22\x33\x44", b"\x05\x11\x22\x33\x44"),
    (b"\x11\x00\x00\x00", b"\x02\x11\x01\x01\x01"),
    (_seq(0x01, 0xFE), b"\xff" + _seq(0x01, 0xFE)),
    (b"\x00" + _seq(0x01, 0xFE), b"\x01\xff" + _seq(0x01, 0xFE)),
    (_seq(0x01, 0xFF), b"\xff" + _seq(0x01, 0xFE) + b"\x02\xff"),
    (_seq(0x02, 0xFF) + b"\x00", b"\xff" + _seq(0x02, 0xFF) + b"\x01\x01"),
    (_seq(0x03, 0xFF) + b"\x00\x01", b"\xfe" + _seq(0x03, 0xFF) + b"\x02\x01"),
]


@pytest.mark.parametrize("raw, encoded", COBS_EXAMPLES, ids=[f"ex{i + 1}" for i in range(len(COBS_EXAMPLES))])
def test_cobs_published_examples(raw, encoded):
    assert cobs_encode(raw) == encoded
    assert cobs_decode(encoded) == raw


def test_cobs_empty():
    assert cobs_encode(b"") == b"\x01"
    assert cobs_decode(b"\x01") == b""


@given(st.binary(max_size=600))
def test_cobs_roundtrip_no_zero(data):
    enc = cobs_encode(data)
    assert 0 not in enc
    assert cobs_decode(enc) == data
    # Overhead: one code byte per started 254-byte block (at least one).
    assert len(enc) <= len(data) + max(1, -(-len(data) // 254))
    if len(data) <= 254:
        assert len(enc) == len(data) + 1


@pytest.mark.parametrize(
    "bad, where",
    [
        (b"", "empty"),
        (b"\x05\x11\x22", "past the end"),
        (b"\x03\x11\x00", "zero byte"),
        (b"\x02\x11\x00\x01", "zero byte"),
    ],
)
def test_cobs_decode_errors_name_the_problem(bad, where):
    with pytest.raises(COBSDecodeError, match=where):
        cobs_decode(bad)
