"""Streaming decoder: never raises, resynchronises within one frame, counts every fault."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalkit.devices.bridge.protocol import (
    MAX_WIRE_BEFORE_DELIMITER,
    FrameDecoder,
    Info,
    Sample6,
    Status,
    encode_frame,
)

int16 = st.integers(-32768, 32767)
sample6 = st.builds(
    lambda seq, t, a, g, temp: Sample6(seq=seq, t_us=t, acc=a, gyr=g, temp=temp),
    st.integers(0, 0xFFFF),
    st.integers(0, 0xFFFFFFFF),
    st.tuples(int16, int16, int16),
    st.tuples(int16, int16, int16),
    int16,
)


def stream_of(n: int, start_seq: int = 100) -> list[Sample6]:
    return [
        Sample6(
            seq=(start_seq + i) & 0xFFFF,
            t_us=1_000_000 + 1000 * i,
            acc=(i, -i, 4096),
            temp=i % 7,
            gyr=(0, i % 3, -i),
        )
        for i in range(n)
    ]


@settings(max_examples=300)
@given(st.binary(max_size=2000), st.integers(1, 64))
def test_random_bytes_never_raise(data, chunk):
    dec = FrameDecoder()
    for i in range(0, len(data), chunk):
        dec.feed(data[i : i + chunk])
    c = dec.counters
    assert c.bytes == len(data)
    # Every non-empty delimited chunk is either a frame or one rejection.
    assert c.frames + c.rejected <= data.count(0) + 1
    assert len(dec._buf) <= MAX_WIRE_BEFORE_DELIMITER


@given(st.lists(sample6, max_size=20), st.lists(st.integers(1, 40), min_size=1, max_size=10))
def test_chunking_does_not_matter(frames, cuts):
    wire = b"".join(encode_frame(f) for f in frames)
    dec = FrameDecoder()
    out, i, k = [], 0, 0
    while i < len(wire):
        n = cuts[k % len(cuts)]
        out += dec.feed(wire[i : i + n])
        i, k = i + n, k + 1
    assert out == frames
    assert dec.counters.rejected == 0


@settings(max_examples=200)
@given(st.data())
def test_corruption_costs_only_the_touched_frames(data):
    """Resync within one frame: a frame is decoded whenever its own bytes and the
    delimiter before it are intact, whatever happened to the other frames."""
    frames = stream_of(data.draw(st.integers(2, 25)))
    wires = [encode_frame(f) for f in frames]
    stream = bytearray(b"".join(wires))
    spans, pos = [], 0
    for w in wires:
        spans.append((pos, pos + len(w) - 1))  # inclusive; the last byte is the delimiter
        pos += len(w)
    hits = data.draw(st.lists(st.integers(0, len(stream) - 1), min_size=1, max_size=6))
    for h in hits:
        stream[h] = data.draw(st.integers(0, 255).filter(lambda b, h=h: b != stream[h]))
    dec = FrameDecoder()
    out = dec.feed(bytes(stream))
    intact = [f for f, (a, b) in zip(frames, spans) if not any(a - 1 <= h <= b for h in hits)]
    it = iter(out)
    assert all(any(g == f for g in it) for f in intact), "an intact frame was lost"
    # Frames lost between the first and the last decoded one are exactly the seq gaps.
    if out:
        missing = sum(1 for f in frames if out[0].seq < f.seq < out[-1].seq and f not in out)
        assert dec.counters.lost == missing


@given(st.lists(st.booleans(), min_size=3, max_size=200))
def test_seq_gaps_count_exactly_the_dropped_frames(keep):
    keep[0] = keep[-1] = True
    frames = stream_of(len(keep), start_seq=65500)  # crosses the 16-bit wrap
    dec = FrameDecoder()
    dec.feed(b"".join(encode_frame(f) for f, k in zip(frames, keep) if k))
    assert dec.counters.lost == keep.count(False)
    runs = sum(1 for i in range(1, len(keep)) if not keep[i] and keep[i - 1])
    assert dec.counters.seq_gaps == runs


def test_long_garbage_is_bounded_and_counted_once():
    dec = FrameDecoder()
    good = encode_frame(stream_of(1)[0])
    dec.feed(b"\x07" * 100_000)
    assert len(dec._buf) <= MAX_WIRE_BEFORE_DELIMITER
    out = dec.feed(b"\x00" + good)
    assert out == stream_of(1)
    assert dec.counters.long == 1 and dec.counters.rejected == 1


def test_unsynced_start_skips_the_partial_frame_silently():
    wires = b"".join(encode_frame(f) for f in stream_of(3))
    dec = FrameDecoder(synced=False)
    out = dec.feed(wires[5:])
    assert out == stream_of(3)[1:]
    assert (
        dec.counters.rejected == 0
        and dec.counters.skipped_bytes == len(encode_frame(stream_of(1)[0])) - 5 - 1
    )


def test_empty_frames_are_idle_fill():
    dec = FrameDecoder()
    assert dec.feed(b"\x00\x00\x00" + encode_frame(stream_of(1)[0]) + b"\x00") == stream_of(1)
    assert dec.counters.rejected == 0


def test_reset_by_boot_info_is_not_a_loss():
    dec = FrameDecoder()
    before = stream_of(5, start_seq=500)
    boot = Info(seq=0, t_us=80_000, acc_lsb_per_g=4096, gyr_lsb_per_dps_x10=164)
    after = [Sample6(seq=1, t_us=81_000), Sample6(seq=2, t_us=82_000)]
    rec = dec.feed_detailed(b"".join(encode_frame(f) for f in before + [boot] + after))
    assert [r.reset for r in rec] == [False] * 5 + [True, False, False]
    assert dec.counters.lost == 0 and dec.counters.resets == 1


def test_reset_without_boot_info_seen_by_the_clock_running_back():
    dec = FrameDecoder()
    before = stream_of(5, start_seq=500)  # t_us 1.000 … 1.004 s
    after = [Sample6(seq=3, t_us=90_000), Sample6(seq=4, t_us=91_000)]  # boot INFO lost
    rec = dec.feed_detailed(b"".join(encode_frame(f) for f in before + after))
    assert rec[5].reset and dec.counters.lost == 0


def test_small_clock_backstep_is_not_a_reset():
    # A STATUS stamped when sent may carry an earlier time than the sample queued before it.
    dec = FrameDecoder()
    frames = [Sample6(seq=1, t_us=5_000_000), Status(seq=2, t_us=4_999_600), Sample6(seq=3, t_us=5_001_000)]
    rec = dec.feed_detailed(b"".join(encode_frame(f) for f in frames))
    assert not any(r.reset for r in rec) and dec.counters.lost == 0
