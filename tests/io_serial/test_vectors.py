"""The Python codec against the shared vector file, which is also checked independently."""

from __future__ import annotations

import binascii
import struct
import subprocess
import sys
from pathlib import Path

import pytest

from gimbalkit.devices.bridge.protocol import (
    ERROR_KINDS,
    FRAME_CLASSES,
    FrameDecoder,
    FrameError,
    FrameType,
    decode_frame,
    encode_frame,
    encode_raw,
)


def reference_cobs_decode(enc: bytes) -> bytes:
    """Textbook COBS decode, written separately from gimbalkit.devices.bridge.cobs (no error checks)."""
    out = bytearray()
    i = 0
    while i < len(enc):
        code = enc[i]
        out += enc[i + 1 : i + code]
        i += code
        if code < 0xFF and i < len(enc):
            out.append(0)
    return bytes(out)


def test_file_covers_every_type_and_error(vectors):
    frames, corrupt = vectors
    assert {v.type for v in frames} == {int(t) for t in FrameType}
    assert {v.error for v in corrupt} == set(ERROR_KINDS)
    assert len({v.name for v in frames} | {v.name for v in corrupt}) == len(frames) + len(corrupt)


def test_vectors_are_self_consistent_by_independent_reference(vectors):
    """Every WIRE_HEX is COBS(header|payload|crc) 00 with the line's fields and a CRC the
    standard library computes: the file does not just echo our own encoder."""
    frames, _ = vectors
    for v in frames:
        assert v.wire.endswith(b"\x00") and 0 not in v.wire[:-1], v.name
        body = reference_cobs_decode(v.wire[:-1])
        magic, ftype, seq, t_us = struct.unpack_from("<BBHI", body)
        assert (magic, ftype, seq, t_us) == (0xA1, v.type, v.seq, v.t_us), v.name
        assert body[8:-2] == v.payload, v.name
        crc = binascii.crc_hqx(body[:-2], 0xFFFF)
        assert body[-2:] == bytes([crc & 0xFF, crc >> 8]), v.name


def test_one_vector_by_hand():
    # REQUEST_INFO seq 1, t_us 0. Body: a1 21 01 00 00 00 00 00 + CRC (2 non-zero bytes).
    # COBS by hand: code 04 for "a1 21 01" + the zero at offset 3, code 01 for each of the
    # zeros at offsets 4..7, code 03 for the final CRC pair, then the delimiter.
    crc = binascii.crc_hqx(bytes.fromhex("a121010000000000"), 0xFFFF)
    lo, hi = crc & 0xFF, crc >> 8
    assert 0 not in (lo, hi)
    expected = bytes([0x04, 0xA1, 0x21, 0x01, 0x01, 0x01, 0x01, 0x01, 0x03, lo, hi, 0x00])
    assert encode_raw(0x21, 1, 0, b"") == expected


def test_encoder_reproduces_every_frame(vectors):
    frames, _ = vectors
    for v in frames:
        assert encode_raw(v.type, v.seq, v.t_us, v.payload) == v.wire, v.name


def test_decoder_returns_every_frames_fields(vectors):
    frames, _ = vectors
    for v in frames:
        f = decode_frame(v.wire)
        assert isinstance(f, FRAME_CLASSES[v.type]), v.name
        assert (f.type, f.seq, f.t_us, f.payload()) == (v.type, v.seq, v.t_us, v.payload)
        assert encode_frame(f) == v.wire, v.name


def test_corrupt_vectors_rejected_with_their_error(vectors):
    _, corrupt = vectors
    for v in corrupt:
        with pytest.raises(FrameError) as info:
            decode_frame(v.wire)
        assert info.value.kind == v.error, (v.name, str(info.value))


def test_stream_rejects_each_corrupt_and_decodes_the_next(vectors):
    frames, corrupt = vectors
    good = frames[1]
    for v in corrupt:
        dec = FrameDecoder()
        out = dec.feed(v.wire + good.wire)
        assert [f.payload() for f in out] == [good.payload], v.name
        assert getattr(dec.counters, v.error) == 1, v.name
        assert dec.counters.rejected == 1, v.name


def test_whole_file_as_one_stream(vectors):
    frames, corrupt = vectors
    stream = b"".join(v.wire for v in corrupt) + b"".join(v.wire for v in frames)
    dec = FrameDecoder()
    out = []
    for i in range(0, len(stream), 7):  # arbitrary chunking
        out += dec.feed(stream[i : i + 7])
    assert [(f.type, f.seq, f.t_us, f.payload()) for f in out] == [
        (v.type, v.seq, v.t_us, v.payload) for v in frames
    ]
    for kind in ERROR_KINDS:
        assert getattr(dec.counters, kind) == sum(v.error == kind for v in corrupt), kind


def test_committed_file_matches_its_generator():
    script = Path(__file__).resolve().parents[2] / "firmware_bridge/vectors/make_vectors.py"
    r = subprocess.run([sys.executable, str(script), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
