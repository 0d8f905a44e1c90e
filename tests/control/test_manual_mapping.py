"""The pure part of manual input: axis normalisation, deadzone, expo, rates, the dead-man
rule and the key decoder, property by property (hypothesis)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalkit.control.manual_input.actions import Command
from gimbalkit.control.manual_input.deadman import DeadMan
from gimbalkit.control.manual_input.keys import KeyboardMap, KeyDecoder
from gimbalkit.control.manual_input.mapping import StickShape, camera_rate, deadzone, expo, normalise_axis

unit = st.floats(-1.0, 1.0)
widths = st.floats(0.0, 0.95)
amounts = st.floats(0.0, 1.0)


@given(x=unit, w=widths)
def test_deadzone_is_odd_bounded_and_zero_inside(x, w):
    y = deadzone(x, w)
    assert -1.0 <= y <= 1.0
    assert deadzone(-x, w) == -y
    if abs(x) <= w:
        assert y == 0.0
    else:
        assert math.copysign(1.0, y) == math.copysign(1.0, x)


@given(a=unit, b=unit, w=widths)
def test_deadzone_is_monotonic(a, b, w):
    lo, hi = sorted((a, b))
    assert deadzone(lo, w) <= deadzone(hi, w)


@given(w=widths, eps=st.floats(1e-9, 1e-6))
def test_deadzone_is_continuous_at_its_edge_and_reaches_full_scale(w, eps):
    # Just outside the edge the output is still about zero: no jump when the stick leaves the deadzone.
    assert deadzone(min(1.0, w + eps), w) <= eps / (1.0 - w) + 1e-12
    assert deadzone(1.0, w) == 1.0
    assert deadzone(-1.0, w) == -1.0


@given(x=unit, e=amounts)
def test_expo_is_odd_bounded_and_keeps_full_scale(x, e):
    y = expo(x, e)
    assert -1.0 <= y <= 1.0
    assert expo(-x, e) == -y
    assert expo(1.0, e) == pytest.approx(1.0, abs=1e-15)
    # Expo softens the centre: never more than linear.
    assert abs(y) <= abs(x) + 1e-15


@given(a=unit, b=unit, e=amounts)
def test_expo_is_monotonic(a, b, e):
    lo, hi = sorted((a, b))
    assert expo(lo, e) <= expo(hi, e) + 1e-15


@given(lo=st.integers(-40000, 0), span=st.integers(1, 80000), v=st.integers(-100000, 100000))
def test_axis_normalisation_spans_minus_one_to_one(lo, span, v):
    hi = lo + span
    x = normalise_axis(v, lo, hi)
    assert -1.0 <= x <= 1.0
    assert normalise_axis(lo, lo, hi) == -1.0
    assert normalise_axis(hi, lo, hi) == 1.0
    if lo <= v <= hi:
        assert x == pytest.approx(2.0 * (v - lo) / span - 1.0)


@given(x=unit, rate=st.floats(1e-3, 50.0), w=widths, e=amounts)
def test_stick_rate_is_bounded_by_the_full_stick_rate(x, rate, w, e):
    s = StickShape(rate, w, e)
    r = s.rate(x)
    assert abs(r) <= rate * (1 + 1e-12)
    assert s.rate(1.0) == pytest.approx(rate)
    assert s.rate(-x) == -r


def test_bad_mapping_values_are_refused():
    for call in (
        lambda: deadzone(0.5, 1.0),
        lambda: expo(0.5, 1.5),
        lambda: normalise_axis(0, 5, 5),
        lambda: StickShape(0.0),
        lambda: StickShape(1.0, deadzone=-0.1),
    ):
        with pytest.raises(ValueError):
            call()


@given(right=st.floats(-10, 10), up=st.floats(-10, 10))
def test_camera_rate_turns_right_about_minus_z_and_up_about_minus_y(right, up):
    wx, wy, wz = camera_rate(right, up)
    assert wx == 0.0  # a pan-tilt has no roll
    assert wz == -right and wy == -up


# -- the dead-man rule ----------------------------------------------------------------------

gaps = st.lists(st.floats(0.001, 3.0), min_size=1, max_size=40)


@settings(max_examples=200)
@given(timeout=st.floats(0.05, 2.0), gaps=gaps)
def test_deadman_trips_once_per_silence_longer_than_its_timeout(timeout, gaps):
    """Inputs at the given gaps, checked on a fine simulated time grid in between."""
    dm = DeadMan(timeout)
    t = 0.0
    dm.touch(t)
    expected = 0
    for gap in gaps:
        step = timeout / 7.0
        checks = [t + k * step for k in range(1, int(gap / step) + 2) if k * step < gap]
        tripped_here = 0
        for c in checks:
            if dm.check(c, moving=True):
                tripped_here += 1
                # It trips no earlier than the timeout after the last input.
                assert c - t >= timeout
        # ...and at the first check that is that late, if the silence lasts that long.
        assert tripped_here == (1 if any(c - t >= timeout for c in checks) else 0)
        expected += tripped_here
        t += gap
        dm.touch(t)
        assert not dm.tripped
    assert dm.trips == expected


@given(timeout=st.floats(0.05, 2.0), t=st.floats(0.0, 100.0))
def test_deadman_never_trips_a_still_camera(timeout, t):
    dm = DeadMan(timeout)
    dm.touch(0.0)
    assert not dm.check(t, moving=False)
    assert dm.trips == 0


def test_deadman_counts_from_the_first_check_without_input():
    dm = DeadMan(0.5)
    assert not dm.check(10.0, moving=True)
    assert not dm.check(10.4, moving=True)
    assert dm.check(10.5, moving=True)
    assert not dm.check(11.5, moving=True)  # once per silence
    with pytest.raises(ValueError):
        DeadMan(0.0)


# -- keys ---------------------------------------------------------------------------------

ARROW_BYTES = {
    "up": (b"\x1b[A", b"\x1bOA", b"\x1b[1;2A"),
    "down": (b"\x1b[B", b"\x1bOB"),
    "right": (b"\x1b[C", b"\x1bOC", b"\x1b[1;5C"),
    "left": (b"\x1b[D", b"\x1bOD"),
}
key_tokens = st.one_of(
    st.sampled_from([(name, seq) for name, seqs in ARROW_BYTES.items() for seq in seqs]),
    st.sampled_from([(c, c.encode()) for c in " mscpq+-x"]),
    st.just(("other", b"\x1b[5~")),  # Page Up: an escape sequence with no binding
)


@settings(max_examples=200)
@given(tokens=st.lists(key_tokens, max_size=30), cuts=st.lists(st.integers(0, 200), max_size=10))
def test_key_decoder_gives_the_same_keys_for_any_split_of_the_stream(tokens, cuts):
    stream = b"".join(seq for _, seq in tokens)
    want = [name for name, _ in tokens]
    bounds = sorted({min(c, len(stream)) for c in cuts} | {0, len(stream)})
    dec = KeyDecoder()
    got = []
    for a, b in zip(bounds, bounds[1:]):
        got += dec.feed(stream[a:b])
    assert got == want
    assert dec.pending == b""


def test_key_decoder_holds_an_unfinished_sequence():
    dec = KeyDecoder()
    assert dec.feed(b"\x1b") == [] and dec.pending == b"\x1b"
    assert dec.feed(b"[") == [] and dec.pending == b"\x1b["
    assert dec.feed(b"Cq") == ["right", "q"]
    assert dec.feed(b"\x1bx") == ["other", "x"]  # Alt+x: the ESC dropped


def test_keyboard_map_latches_one_axis_and_steps_its_rate():
    km = KeyboardMap(math.radians(20), math.radians(60))
    assert km.command("right") == Command("rate", right=math.radians(20), detail="right")
    assert km.command("down") == Command("rate", up=-math.radians(20), detail="down")
    assert km.command("x") is None
    assert km.command(" ").kind == "hold"
    km.command("+")
    assert km.rate == pytest.approx(math.radians(40))
    for _ in range(5):
        km.command("+")
    assert km.rate == pytest.approx(math.radians(60))  # never above the full-stick rate
    for _ in range(10):
        km.command("-")
    assert km.rate == pytest.approx(math.radians(20) / 8)
    assert km.command("left").right == pytest.approx(-math.radians(20) / 8)
    assert [km.command(k).kind for k in "mscpq"] == ["manual", "stabilise", "centre", "park", "quit"]
