"""Serial bridge link: decode cost, and the real pyserial against the pty board process.

Three tables:

* ``decode``   host cost per sample of FrameDecoder + SI scaling + clock mapping on an
               in-memory stream (no I/O), and the sample rate that leaves;
* ``stream``   the simulator in its own process (``python -m gimbalsim serial-imu``, as
               a board would be) streaming at RATE for SECONDS into ``BridgeSource``:
               samples sent (from the simulator's exit tally) vs received, seq gaps,
               spacing of the mapped sample times, clean and with 16 ms bursts;
* ``faults``   the same with corrupted and dropped frames: injected (the simulator's
               tally) vs counted (the source's counters).

Usage (from the repository root)::

    .venv/bin/python benchmarks/serial_bridge.py                 # 1000 Hz, 10 s each
    .venv/bin/python benchmarks/serial_bridge.py --rate 500 --seconds 5

Writes ``benchmarks/results/serial_bridge.json``.
"""

from __future__ import annotations

import argparse
import json
import platform
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from gimbalkit.devices.bridge.clock import ClockUnwrapper, DeviceClockMapper
from gimbalkit.devices.bridge.protocol import FrameDecoder, Info, Sample6, encode_frame
from gimbalkit.devices.bridge.source import BridgeSource, sample_from_frame, scales_from_info

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "results" / "serial_bridge.json"


def bench_decode(n: int = 50_000) -> dict:
    info = Info(acc_lsb_per_g=4096, gyr_lsb_per_dps_x10=164)
    scales = scales_from_info(info)
    stream = b"".join(
        encode_frame(
            Sample6(seq=i & 0xFFFF, t_us=1000 * i, acc=(i % 50, -3, 4096), temp=-1200, gyr=(1, -2, i % 7))
        )
        for i in range(n)
    )
    dec, unwrap, cm = FrameDecoder(), ClockUnwrapper(), DeviceClockMapper()
    t0 = time.perf_counter()
    out = 0
    for k in range(0, len(stream), 4096):
        host = 100.0 + k / 26 / 1000.0
        for f in dec.feed(stream[k : k + 4096]):
            t = cm.map(unwrap.unwrap(f.t_us) * 1e-6, host)
            sample_from_frame(f, scales, t, f.seq)
            out += 1
    dt = time.perf_counter() - t0
    return {"samples": out, "us_per_sample": dt / out * 1e6, "max_rate_hz": out / dt}


def run_stream(rate: float, seconds: float, extra: list[str]) -> dict:
    cmd = [sys.executable, "-m", "gimbalsim", "serial-imu", "--rate", str(rate), *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = proc.stdout.readline().strip()
        with BridgeSource(port) as src:
            samples = []
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                samples += src.read(0.1)
            proc.send_signal(signal.SIGUSR1)  # the board stops sampling; drain the link
            while batch := src.read(0.3):
                samples += batch
            counters = src.counters
            dec = src.decoder.counters
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    line = next(x for x in err.splitlines() if "since last boot" in x)  # this connection
    tally = {
        k: int(re.search(pat, line).group(1))
        for k, pat in (
            ("frames", r"(\d+) frames"),
            ("samples", r"\((\d+) samples"),
            ("corrupted", r"corrupted (\d+)"),
            ("dropped", r"dropped (\d+)"),
            ("late", r"late (\d+)"),
        )
    }
    t = np.array([s.t for s in samples])
    seq = np.array([s.seq for s in samples])
    keep = np.diff(seq) == 1  # consecutive samples only (not across a lost frame)
    keep[: len(keep) // 5] = False  # after the clock estimate settles
    dt = np.diff(t)[keep]
    return {
        "received": len(samples),
        "sent_samples": tally["samples"],
        "sent_frames": tally["frames"],
        "injected_corrupted": tally.get("corrupted", 0),
        "injected_dropped": tally.get("dropped", 0),
        "late": tally["late"],
        "crc_errors": counters.crc_errors,
        "dropped": counters.dropped,
        "seq_gaps": dec.seq_gaps,
        "valid_frames": dec.frames,
        "dt_mean_us": float(dt.mean() * 1e6),
        "dt_std_us": float(dt.std() * 1e6),
        "dt_max_us": float(dt.max() * 1e6),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rate", type=float, default=1000.0)
    p.add_argument("--seconds", type=float, default=10.0)
    args = p.parse_args(argv)
    results = {
        "machine": platform.platform(),
        "python": platform.python_version(),
        "rate_hz": args.rate,
        "seconds": args.seconds,
    }
    d = bench_decode()
    results["decode"] = d
    print(f"decode: {d['us_per_sample']:.1f} µs/sample → {d['max_rate_hz']:.0f} samples/s on one core")
    rows = {
        "clean": [],
        "burst 16 ms": ["--burst", "16"],
        "faults 2%+2%": ["--corrupt-rate", "0.02", "--drop-rate", "0.02", "--seed", "5"],
    }
    print(
        f"\n{'case':<14}{'received':>9}{'sent':>7}{'frames sent':>12}{'corrupt inj/cnt':>17}"
        f"{'lost inj/cnt':>14}{'dt mean µs':>12}{'dt std µs':>11}{'dt max µs':>11}"
    )
    results["stream"] = {}
    for name, extra in rows.items():
        r = run_stream(args.rate, args.seconds, extra)
        results["stream"][name] = r
        lost_inj = r["injected_dropped"] + r["injected_corrupted"]
        print(
            f"{name:<14}{r['received']:>9}{r['sent_samples']:>7}{r['sent_frames']:>12}"
            f"{r['injected_corrupted']:>8}/{r['crc_errors']:<8}{lost_inj:>6}/{r['dropped']:<7}"
            f"{r['dt_mean_us']:>12.1f}{r['dt_std_us']:>11.2f}{r['dt_max_us']:>11.1f}"
        )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(results, indent=2))
    print(f"\nwrote {OUT.relative_to(REPO)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
