"""Generate ``frames.txt``, the wire-protocol vectors shared by the Python and C codecs.

Usage::

    python firmware_bridge/vectors/make_vectors.py           # rewrite frames.txt
    python firmware_bridge/vectors/make_vectors.py --check   # exit 1 if it is stale

The file format is defined in ``firmware_bridge/PROTOCOL.md`` ("Vector file"). The
vectors are produced with gimbalkit's codec, so they are also checked independently in
``tests/io_serial/test_vectors.py`` (CRC against ``binascii.crc_hqx``, COBS against a
separate reference decoder and the published COBS examples).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from gimbalkit.devices.bridge.protocol import (
    MAGIC, Ack, Frame, Info, RequestInfo, RequestStatus, Sample6, Sample9, SetRate,
    SetServos, Status, encode_body, encode_frame,
)
from gimbalkit.devices.bridge.cobs import cobs_encode
from gimbalkit.devices.bridge.crc import crc16_ccitt_false

HERE = Path(__file__).resolve().parent
OUT = HERE / "frames.txt"

#: (name, frame, meaning) — the decoded meaning is written as a comment above each line.
FRAMES: list[tuple[str, Frame, str]] = [
    ("info_boot", Info(seq=0, t_us=152_000, chip_id=0x68, flags=0x02, rate_hz=1000,
                       acc_lsb_per_g=4096, gyr_lsb_per_dps_x10=164, mag_lsb_per_ut_x100=0,
                       fw_major=1, fw_minor=0, fw_patch=0, reset_cause=0x02,
                       baud_div100=10000),
     "boot INFO: MPU-6050 (0x68), servos, 1000 Hz, +-8 g (4096 LSB/g), +-2000 dps "
     "(16.4 LSB/dps), no mag, fw 1.0.0, external reset, 1 Mbaud"),
    ("sample6_rest", Sample6(seq=1, t_us=153_000, acc=(0, 0, 4096), temp=-1200,
                             gyr=(0, 0, 0)),
     "SAMPLE6 flat at rest: acc (0, 0, +1 g), temp -1200 (33.0 C), gyro 0"),
    ("sample6_signed", Sample6(seq=2, t_us=154_000, acc=(-4096, 2048, -1), temp=0,
                               gyr=(164, -164, 32767)),
     "SAMPLE6 signs: acc (-1 g, +0.5 g, -1 LSB), temp 0 (36.53 C), gyro (+10, -10, "
     "+1998 dps)"),
    ("sample6_extremes", Sample6(seq=3, t_us=155_000, acc=(-32768, 32767, 0),
                                 temp=-32768, gyr=(32767, -32768, 1)),
     "SAMPLE6 int16 extremes"),
    ("sample6_wrap", Sample6(seq=65535, t_us=4_294_967_295, acc=(1, 2, 3), temp=4,
                             gyr=(5, 6, 7)),
     "SAMPLE6 at seq 65535 and t_us 2^32-1 (both about to wrap)"),
    ("sample6_after_wrap", Sample6(seq=0, t_us=704, acc=(1, 2, 3), temp=4, gyr=(5, 6, 7)),
     "SAMPLE6 right after both wrapped: seq 0, t_us 704 (1000 us after 2^32-1 - 295)"),
    ("sample6_all_ff", Sample6(seq=0xFFFF, t_us=0xFFFFFFFF, acc=(-1, -1, -1), temp=-1,
                               gyr=(-1, -1, -1)),
     "SAMPLE6 with no zero byte before the CRC"),
    ("sample9", Sample9(seq=258, t_us=1_000_000, acc=(12, -34, 4100), temp=-2000,
                        gyr=(-3, 4, -5), mag=(300, -150, -600)),
     "SAMPLE9: acc, temp, gyro as SAMPLE6, then mag (300, -150, -600) counts"),
    ("status", Status(seq=1001, t_us=1_000_500, twi_errors=3, tx_overruns=0,
                      dropped_samples=17, rx_errors=2, servo_us=(1500, 0), flags=0x02,
                      twi_recoveries=1),
     "STATUS: 3 TWI errors, 0 TX overruns, 17 dropped samples, 2 RX errors, servo 0 at "
     "1500 us, servo 1 off, TWI recovered, 1 recovery"),
    ("ack_set_rate", Ack(seq=1002, t_us=1_001_000, cmd_type=0x20, result=0, cmd_seq=7),
     "ACK of SET_RATE seq 7: accepted"),
    ("ack_clamped", Ack(seq=1003, t_us=1_001_100, cmd_type=0x22, result=1, cmd_seq=8),
     "ACK of SET_SERVOS seq 8: accepted but clamped"),
    ("ack_unknown", Ack(seq=1004, t_us=1_001_200, cmd_type=0x7F, result=4, cmd_seq=9),
     "ACK of an unknown command type 0x7f, seq 9: unknown type"),
    ("set_rate", SetRate(seq=7, rate_hz=200), "host SET_RATE 200 Hz"),
    ("request_info", RequestInfo(seq=1), "host REQUEST_INFO (empty payload)"),
    ("set_servos", SetServos(seq=8, pulse_us=(1500, 2000)),
     "host SET_SERVOS 1500 us, 2000 us"),
    ("set_servos_off", SetServos(seq=9, pulse_us=(0, 0)), "host SET_SERVOS both off"),
    ("request_status", RequestStatus(seq=65535), "host REQUEST_STATUS at seq 65535"),
]


def _wire_of_body(body: bytes) -> bytes:
    return cobs_encode(body) + b"\x00"


def _body_with_crc(head_and_payload: bytes) -> bytes:
    return head_and_payload + crc16_ccitt_false(head_and_payload).to_bytes(2, "little")


def corrupt_vectors() -> list[tuple[str, str, bytes, str]]:
    """(name, error, wire, meaning) for every error kind, built from valid frames."""
    rest = encode_body(0x01, 1, 153_000, Sample6(acc=(0, 0, 4096), temp=-1200).payload())
    out = []
    flipped = bytearray(rest)
    flipped[10] ^= 0x04  # one bit of acc.y's low byte
    out.append(("crc_bitflip", "crc", _wire_of_body(bytes(flipped)),
                "sample6_rest with one payload bit flipped; COBS still valid"))
    bad_crc = bytearray(rest)
    bad_crc[-1] ^= 0xFF
    out.append(("crc_in_crc", "crc", _wire_of_body(bytes(bad_crc)),
                "sample6_rest with its CRC high byte inverted"))
    good = encode_frame(Sample6(seq=1, t_us=153_000, acc=(0, 0, 4096), temp=-1200))
    out.append(("cobs_truncated", "cobs", good[:-2] + b"\x00",
                "sample6_rest without its last byte: the last COBS code runs past the end"))
    bad_code = bytearray(good)
    bad_code[0] = 0x40
    out.append(("cobs_code_past_end", "cobs", bytes(bad_code),
                "sample6_rest with its first COBS code set to 0x40 (past the end)"))
    out.append(("short_empty", "short", b"\x01\x00", "COBS of an empty body"))
    out.append(("short_9", "short", _wire_of_body(rest[:9]),
                "the first 9 bytes of a body (under the 10-byte minimum)"))
    head = bytearray(rest[:-2])
    head[0] = 0xA2
    out.append(("magic_v2", "magic", _wire_of_body(_body_with_crc(bytes(head))),
                "sample6_rest with magic 0xa2 (version 2), CRC valid"))
    head[0] = 0x00
    out.append(("magic_zero", "magic", _wire_of_body(_body_with_crc(bytes(head))),
                "sample6_rest with magic 0x00, CRC valid"))
    out.append(("length_sample6_13", "length",
                _wire_of_body(_body_with_crc(rest[:-3])),
                "SAMPLE6 with a 13-byte payload, CRC valid"))
    out.append(("length_request_info_1", "length",
                _wire_of_body(_body_with_crc(bytes([MAGIC, 0x21, 2, 0, 0, 0, 0, 0, 0x55]))),
                "REQUEST_INFO with a 1-byte payload, CRC valid"))
    out.append(("length_over_max", "length",
                _wire_of_body(_body_with_crc(bytes([MAGIC, 0x7E, 3, 0, 0, 0, 0, 0])
                                             + bytes(range(1, 24)))),
                "unknown type 0x7e with a 23-byte payload (over the 22-byte maximum), "
                "CRC valid"))
    out.append(("long_65", "long", bytes([0x05]) * 65 + b"\x00",
                "65 non-zero bytes before the delimiter"))
    return out


def render() -> str:
    """The full text of ``frames.txt``."""
    lines = [
        "# gimbalkit bridge wire protocol v1 test vectors (format: PROTOCOL.md, Vector file)",
        "# Generated by make_vectors.py; do not edit by hand.",
        "# frame   NAME TYPE SEQ T_US PAYLOAD_HEX WIRE_HEX",
        "# corrupt NAME ERROR WIRE_HEX",
        "",
    ]
    for name, frame, meaning in FRAMES:
        payload = frame.payload().hex() or "-"
        lines.append(f"# {meaning}")
        lines.append(f"frame {name} {frame.type:02x} {frame.seq} {frame.t_us} {payload} "
                     f"{encode_frame(frame).hex()}")
    lines.append("")
    lines.append("# Corrupt frames: each must be rejected with ERROR, and the frame after it "
                 "decoded.")
    for name, error, wire, meaning in corrupt_vectors():
        lines.append(f"# {meaning}")
        lines.append(f"corrupt {name} {error} {wire.hex()}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check``, compare) ``frames.txt``; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="do not write; exit 1 if frames.txt differs from the generator")
    parser.add_argument("--out", type=Path, default=OUT, help="output path")
    args = parser.parse_args(argv)
    text = render()
    if args.check:
        current = args.out.read_text() if args.out.exists() else ""
        if current != text:
            print(f"{args.out} is stale; run {Path(__file__).name}", file=sys.stderr)
            return 1
        return 0
    args.out.write_text(text)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
