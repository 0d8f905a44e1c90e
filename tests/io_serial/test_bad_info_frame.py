"""A checksum-valid INFO frame with unusable scales in the middle of a batch (before: the
whole batch was dropped silently, ``dropped`` staying 0)."""

from __future__ import annotations

import pytest

from gimbalkit.devices.bridge.protocol import Info, Sample6, encode_frame
from gimbalkit.devices.bridge.source import BridgeError, BridgeSource


def _frames(*frames) -> bytes:
    return b"\x00" + b"".join(encode_frame(f) for f in frames)  # a delimiter first: in sync


def test_a_bad_info_frame_is_counted_and_the_batch_kept():
    src = BridgeSource("/dev/null-bridge")
    good = Info(seq=7, t_us=1_000, acc_lsb_per_g=4096, gyr_lsb_per_dps_x10=164, rate_hz=1000)
    src._on_bytes(_frames(good), 0.0)
    bad = Info(seq=9, t_us=2_500, acc_lsb_per_g=0, gyr_lsb_per_dps_x10=164, rate_hz=1000)
    batch = [Sample6(seq=8, t_us=2_000, acc=(0, 0, 4096)), bad, Sample6(seq=10, t_us=3_000, acc=(0, 0, 4096))]
    src._on_bytes(_frames(*batch), 0.01)
    assert len(src._pending) == 2  # both samples delivered, scaled with the kept INFO
    assert src._pending[-1].acc[2] == pytest.approx(9.80665)
    assert src.bad_info_frames == 1 and "acc_lsb_per_g=0" in src.last_bad_info
    assert src.counters.dropped == 0  # nothing lost: every sample arrived


def test_a_bad_first_info_fails_open_with_its_reason():
    src = BridgeSource("/dev/null-bridge")
    src._on_bytes(_frames(Info(seq=0, t_us=1_000, acc_lsb_per_g=0, gyr_lsb_per_dps_x10=0)), 0.0)
    assert src.bad_info_frames == 1
    with pytest.raises(BridgeError, match="no usable sensor"):
        src._await_info(1.0)


def test_set_servos_checks_the_servo_pulse_range():
    """Before: only 0 … 65535 µs was checked, whatever servo hung on the output."""
    from gimbalkit.devices.bridge.servos import BridgeServo, BridgeServos

    src = BridgeSource("/dev/null-bridge")
    src._ser = object()  # pretend connected: the checks come before anything is sent
    BridgeServos(src, [BridgeServo(0, 1100.0, 1900.0), BridgeServo(1, 1000.0, 2000.0)]).open()
    assert src.servo_pulse_limits_us == [(1100.0, 1900.0), (1000.0, 2000.0)]
    with pytest.raises(
        ValueError, match=r"pulse0_us=2500 is outside output 0's servo pulse range 1100 … 1900"
    ):
        src.set_servos(2500, 1500)
    with pytest.raises(ValueError, match="outside output 1"):
        src.set_servos(1500, 900)
    with pytest.raises(ValueError, match="65535"):
        src.set_servos(70000, 1500)
