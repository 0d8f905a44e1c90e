"""Differential test: the firmware's C frame codec against gimbalkit's Python codec.

The vector file pins both to the same examples; here hypothesis generates frames and
arbitrary damaged wire bytes, and the two implementations must agree byte for byte on
every encoding and on every decode result (the fields, or the error kind).
"""

from __future__ import annotations

import subprocess

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gimbalkit.devices.bridge.protocol import (
    FRAME_CLASSES,
    FrameError,
    UnknownFrame,
    decode_frame,
    encode_raw,
)

KNOWN = {t: cls.payload_size() for t, cls in FRAME_CLASSES.items()}


@pytest.fixture(scope="module")
def frame_tool(make_firmware_module):
    r = make_firmware_module("build/frame_tool")
    assert r.returncode == 0, r.stdout + r.stderr
    from gimbalsim.bridge_sim import FIRMWARE_DIR

    proc = subprocess.Popen(
        [str(FIRMWARE_DIR / "build" / "frame_tool")],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        bufsize=1,
    )

    def ask(line: str) -> str:
        proc.stdin.write(line + "\n")
        proc.stdin.flush()
        return proc.stdout.readline().strip()

    yield ask
    proc.stdin.close()
    assert proc.wait(timeout=10) == 0  # ASan/UBSan abort with a non-zero status


def _hex(b: bytes) -> str:
    return b.hex() if b else "-"


frames = st.one_of(
    st.sampled_from(sorted(KNOWN)).flatmap(
        lambda t: st.tuples(st.just(t), st.binary(min_size=KNOWN[t], max_size=KNOWN[t]))
    ),
    st.tuples(st.integers(0, 255).filter(lambda t: t not in KNOWN), st.binary(max_size=22)),
)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(frame=frames, seq=st.integers(0, 0xFFFF), t_us=st.integers(0, 0xFFFFFFFF))
def test_c_and_python_encode_identically_and_decode_each_other(frame_tool, frame, seq, t_us):
    ftype, payload = frame
    wire = encode_raw(ftype, seq, t_us, payload)
    assert frame_tool(f"e {ftype:02x} {seq} {t_us} {_hex(payload)}") == wire.hex()
    assert frame_tool(f"d {wire[:-1].hex()}") == f"ok {ftype:02x} {seq} {t_us} {_hex(payload)}"


def _python_decode(wire: bytes) -> str:
    try:
        f = decode_frame(wire)
    except FrameError as exc:
        return f"err {exc.kind}"
    data = f.data if isinstance(f, UnknownFrame) else f.payload()
    return f"ok {f.type:02x} {f.seq} {f.t_us} {_hex(data)}"


damaged = st.one_of(
    # valid frames with bytes changed, dropped or appended (zeros excluded: they delimit)
    st.tuples(
        frames,
        st.integers(0, 0xFFFF),
        st.lists(st.tuples(st.integers(0, 40), st.integers(1, 255)), max_size=3),
        st.integers(0, 3),
    ).map(lambda a: _damage(encode_raw(a[0][0], a[1], 0, a[0][1])[:-1], a[2], a[3])),
    st.binary(min_size=1, max_size=80).map(lambda b: bytes(x or 1 for x in b)),
)


def _damage(wire: bytes, edits, cut: int) -> bytes:
    b = bytearray(wire)
    for pos, val in edits:
        if pos < len(b):
            b[pos] = val
        else:
            b.append(val)
    if cut and len(b) > cut:
        del b[-cut:]
    return bytes(b) or b"\x01"


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(wire=damaged)
def test_c_and_python_reject_damaged_frames_with_the_same_error(frame_tool, wire):
    assert frame_tool(f"d {wire.hex()}") == _python_decode(wire)
