"""WitMotion 0x55 packets: scaling, checksum, resync, grouping, and the source over a pty."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalkit.devices import open_source
from gimbalkit.devices.witmotion import (
    ACC,
    ANGLE,
    GYR,
    MAG,
    QUAT,
    WitAssembler,
    WitDecoder,
    WitPacket,
    acc_from_words,
    angle_from_words,
    checksum,
    encode_packet,
    gyr_from_words,
    quat_from_words,
)
from gimbalsim.serial_imu import WIT_SIM_MAG_UT_PER_LSB, Faults


def test_checksum_by_hand():
    # 55 51 | 00 00 00 00 00 08 | 00 00 → sum 0x55 + 0x51 + 0x08 = 0xae (low byte of the sum).
    pkt = encode_packet(ACC, (0, 0, 2048, 0))
    assert pkt == bytes.fromhex("55510000000000080000ae")
    assert checksum(pkt[:10]) == pkt[10] == 0xAE


def test_scales_follow_the_documented_full_scales():
    g = 9.80665
    np.testing.assert_allclose(
        acc_from_words((2048, -2048, 32767, 0)), [g, -g, 16 * g * 32767 / 32768]
    )  # /32768 · 16 g
    np.testing.assert_allclose(
        gyr_from_words((16384, 0, -32768, 0)), np.deg2rad([1000, 0, -2000])
    )  # /32768 · 2000 °/s
    np.testing.assert_allclose(
        angle_from_words((16384, -8192, 0, 0)), np.deg2rad([90, -45, 0])
    )  # /32768 · 180°
    np.testing.assert_allclose(quat_from_words((32767, 0, 0, 0)), [1, 0, 0, 0])


def group(i):
    return [
        encode_packet(ACC, (i, -i, 2048, 2500)),
        encode_packet(GYR, (3 * i, 0, -i, 0)),
        encode_packet(ANGLE, (0, 0, i, 0)),
        encode_packet(MAG, (100, -200, 300, 0)),
        encode_packet(QUAT, (32767, 0, 0, 0)),
    ]


@settings(max_examples=200)
@given(st.binary(max_size=1500), st.integers(1, 50))
def test_random_bytes_never_raise(data, chunk):
    dec = WitDecoder()
    for i in range(0, len(data), chunk):
        dec.feed(data[i : i + chunk])
    assert len(dec._buf) < 2 * 11 + 1


@settings(max_examples=200)
@given(st.data())
def test_each_damaged_packet_is_counted_once_and_the_rest_decoded(data):
    packets = [p for i in range(12) for p in group(i)]
    hit = sorted(set(data.draw(st.lists(st.integers(1, len(packets) - 2), max_size=8))))
    stream = bytearray()
    for k, p in enumerate(packets):
        p = bytearray(p)
        if k in hit:
            j = data.draw(st.integers(2, 9))  # a data byte: only the checksum can tell
            p[j] ^= data.draw(st.integers(1, 255))
        stream += p
    dec = WitDecoder()
    out = dec.feed(bytes(stream)) + dec.feed(b"")
    want = [
        WitPacket(p[1], tuple(np.frombuffer(p[2:10], "<i2").tolist()))
        for k, p in enumerate(packets)
        if k not in hit
    ]
    # A false header inside damaged bytes can (1 in 256) pass its checksum: allow extras,
    # but every intact packet must come out, in order.
    it = iter(out)
    assert all(any(o == w for o in it) for w in want)
    assert dec.counters.checksum_errors == len(hit) or len(out) > len(want)


def test_assembler_groups_and_emits_on_the_last_type():
    asm = WitAssembler(mag_ut_per_lsb=0.5)
    dec = WitDecoder()
    times = []
    for i in range(4):
        for p in dec.feed(b"".join(group(i))):
            s = asm.add(p, float(i))
            if s is not None:
                times.append((s.t, s.acc[0]))
    # Group 0 is closed by the first packet of group 1; after that the closing type
    # (0x59) is known and each group comes out as soon as it is complete.
    assert [t for t, _ in times] == [1.0, 1.0, 2.0, 3.0]
    s_acc = [a for _, a in times]
    np.testing.assert_allclose(s_acc, np.arange(4) * 16 * 9.80665 / 32768)
    assert asm.incomplete == 0


def test_wit_source_over_a_pty(make_sim, read_for, stop_faults_and_settle):
    sim = make_sim(
        rate_hz=200,
        protocol="wit",
        motion="still",
        noise=False,
        faults=Faults(corrupt_rate=0.03, drop_rate=0.01),
        seed=3,
    )
    with open_source(f"wit:{sim.port}?baud=115200&mag_scale={WIT_SIM_MAG_UT_PER_LSB}") as src:
        got = read_for(src, 1.5)
        injected, more = stop_faults_and_settle(sim, src)
        got += more
    assert injected.corrupted > 5
    assert src.counters.crc_errors == injected.corrupted
    s = got[-1]
    np.testing.assert_allclose(s.acc, [0, 0, 9.80665], atol=16 * 9.80665 / 32768)
    np.testing.assert_allclose(s.gyr, [0, 0, 0])
    np.testing.assert_allclose(s.mag, [0, 20, -44], atol=0.1)
    assert s.temp == pytest.approx(25.0)
    np.testing.assert_allclose(src.assembler.quaternion, [1, 0, 0, 0], atol=1e-4)
    assert len(got) > 200


def test_wit_uri_options():
    with pytest.raises(ValueError, match="unknown parameter 'speed'"):
        open_source("wit:/dev/ttyUSB0?speed=9600")
    src = open_source("wit:/dev/ttyUSB0?baud=9600&mag_scale=0.15")
    assert (src.baud, src.assembler.mag_ut_per_lsb) == (9600, 0.15)
