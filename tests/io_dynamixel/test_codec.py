"""The simulator's packet codec against the real SDK's packets and the e-Manual's examples, byte for byte."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from gimbalsim.dynamixel_sim import (
    BROADCAST_ID,
    PING,
    READ,
    SYNC_READ,
    WRITE,
    PacketReader,
    checksum_v1,
    crc16_buypass,
    encode_packet_v1,
    encode_packet_v2,
    encode_status_v2,
    stuff,
    unstuff,
)

H = bytes.fromhex

# Protocol 2.0 packets as the SDK itself produces them (the e-Manual's examples).
V2 = {
    "ping1": (H("FF FF FD 00 01 03 00 01 19 4E"), (1, PING, b"")),
    "read132": (H("FF FF FD 00 01 07 00 02 84 00 04 00 1D 15"), (1, READ, H("84 00 04 00"))),
    "write64": (H("FF FF FD 00 01 06 00 03 40 00 01 DB 66"), (1, WRITE, H("40 00 01"))),
    "syncread": (
        H("FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA"),
        (BROADCAST_ID, SYNC_READ, H("84 00 04 00 01 02")),
    ),
}
# Protocol 1.0 packets (the e-Manual's examples).
V1 = {
    "ping1": (H("FF FF 01 02 01 FB"), (1, PING, b"")),
    "write30": (H("FF FF 01 05 03 1E 00 02 D6"), (1, WRITE, H("1E 00 02"))),
    "read36": (H("FF FF 01 04 02 24 02 D2"), (1, READ, H("24 02"))),
}


def test_crc16_buypass_check_value():
    # CRC-16/BUYPASS check value (ROBOTIS e-Manual): "123456789" -> 0xFEE8.
    assert crc16_buypass(b"123456789") == 0xFEE8


@pytest.mark.parametrize("name", sorted(V2))
def test_v2_vectors_encode_and_parse(name):
    wire, (sid, inst, params) = V2[name]
    assert encode_packet_v2(sid, inst, params) == wire
    (pkt,) = PacketReader(2.0).feed(wire)
    assert (pkt.servo_id, pkt.instruction, pkt.params, pkt.checksum_ok) == (sid, inst, params, True)


def test_v2_ping_status_vector():
    # Status to PING from model 1060 (XL430-W250), firmware 46 (ROBOTIS e-Manual).
    assert encode_status_v2(1, 0, bytes([1060 & 0xFF, 1060 >> 8, 46])) == H(
        "FF FF FD 00 01 07 00 55 00 24 04 2E FE DF"
    )


@pytest.mark.parametrize("name", sorted(V1))
def test_v1_vectors_encode_and_parse(name):
    wire, (sid, inst, params) = V1[name]
    assert encode_packet_v1(sid, inst, params) == wire
    assert checksum_v1(wire[2:-1]) == wire[-1]
    (pkt,) = PacketReader(1.0).feed(wire)
    assert (pkt.servo_id, pkt.instruction, pkt.params, pkt.checksum_ok) == (sid, inst, params, True)


def test_stuffing_inserts_fd_after_ff_ff_fd_and_counts_it_in_len():
    # e-Manual (Protocol 2.0 byte stuffing): after any FF FF FD in the body insert FD,
    # counted in LEN, in the CRC.
    assert stuff(H("55 00 FF FF FD 00")) == H("55 00 FF FF FD FD 00")
    pkt = encode_status_v2(1, 0, H("FF FF FD 00"))
    assert pkt[5] | (pkt[6] << 8) == 1 + 1 + 5 + 2  # INST + ERR + 4 data + 1 stuffed + CRC
    assert H("FF FF FD FD") in pkt[7:]
    assert crc16_buypass(pkt[:-2]) == pkt[-2] | (pkt[-1] << 8)
    (parsed,) = PacketReader(2.0).feed(pkt)
    assert parsed.params == H("00 FF FF FD 00")  # error byte, then the unstuffed data


@given(st.binary(max_size=64))
def test_stuff_unstuff_round_trip(data):
    stuffed = stuff(data)
    assert unstuff(stuffed) == data
    # No unescaped header can appear inside a stuffed body.
    i = stuffed.find(H("FF FF FD"))
    while i >= 0:
        assert stuffed[i + 3 : i + 4] == H("FD")
        i = stuffed.find(H("FF FF FD"), i + 4)


def test_reader_parses_by_length_not_by_header_search():
    # The SDK does not stuff what it sends (dynamixel-sdk's packet handler source): an
    # unstuffed FF FF FD 00 inside the parameters must not cut the packet short.
    params = H("74 00 FF FF FD 00")
    body = bytes([WRITE]) + params
    length = len(body) + 2
    head = bytes([0xFF, 0xFF, 0xFD, 0x00, 1, length, 0])
    crc = crc16_buypass(head + body)
    wire = head + body + bytes([crc & 0xFF, crc >> 8])
    (pkt,) = PacketReader(2.0).feed(wire)
    assert pkt.checksum_ok and pkt.params == params


def test_reader_resyncs_after_garbage_and_split_feeds():
    reader = PacketReader(2.0)
    stream = H("00 13 FF 37") + V2["ping1"][0] + H("FF FF") + V2["read132"][0]
    got = []
    for b in stream:  # one byte at a time
        got += reader.feed(bytes([b]))
    assert [p.instruction for p in got] == [PING, READ]
    assert reader.garbage_bytes == 6
    assert reader.bad_checksums == 0


def test_reader_flags_bad_crc_and_checksum():
    bad2 = bytearray(V2["ping1"][0])
    bad2[-1] ^= 1
    (p2,) = PacketReader(2.0).feed(bytes(bad2))
    assert not p2.checksum_ok
    bad1 = bytearray(V1["ping1"][0])
    bad1[-1] ^= 1
    r1 = PacketReader(1.0)
    (p1,) = r1.feed(bytes(bad1))
    assert not p1.checksum_ok and r1.bad_checksums == 1


@given(st.binary(max_size=200))
def test_reader_never_raises_and_recovers_after_a_gap(data):
    for proto in (1.0, 2.0):
        reader = PacketReader(proto)
        pkts = reader.feed(data)
        assert reader.garbage_bytes + reader.pending + sum(len(p.raw) for p in pkts) == len(data)
        # A corrupted length field can hold a partial packet; the simulator drops it
        # after a silent gap (flush), and the next packet parses.
        reader.flush()
        wire = V2["ping1"][0] if proto == 2.0 else V1["ping1"][0]
        (pkt,) = reader.feed(wire)
        assert pkt.checksum_ok and pkt.instruction == PING
