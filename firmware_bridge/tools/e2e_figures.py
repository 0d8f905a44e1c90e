#!/usr/bin/env python3
"""Measure the bridge firmware's figures in simavr and print them as tables.

    .venv/bin/python firmware_bridge/tools/e2e_figures.py [--json OUT.json]

What it runs (the same paths as tests/firmware, but reporting numbers instead of
asserting bounds):

1. the size report of the production ELF (avr-size) against the 16 KiB / 1 KiB budgets;
2. the link budget of one SAMPLE6 frame at 115200, 500000 and 1000000 baud, with the
   16 MHz UART's baud error (U2X);
3. a scripted-motion run: the real BridgeSource reads the firmware's stream over the
   pty, Madgwick and the flagship filter run on it, and the orientation is compared with
   the script's truth; samples, CRC errors, drops, the data-ready rate and jitter;
4. servo pulse commands against the widths measured on PB1/PB2, and the safe-park
   latency after host silence;
5. the harness's cycle counts: worst-case and mean per interrupt handler, and the main
   loop's work per sample;
6. a NACK fault and a stuck-SDA fault: errors counted, recoveries, time until samples
   resume;
7. 1 kHz under commands: the harness feeds a command every 100.037 ms of simulated time
   (SET_RATE, SET_SERVOS, REQUEST_STATUS, REQUEST_INFO in turn) for ``--commanded`` s;
   dropped samples, seq gaps, the sensor's data-ready-to-read latency, and the longest
   main-loop pass with and without a command in it, against the 16 000-cycle period
   (``--commanded-only`` runs just this part).

Writes JSON to firmware_bridge/build/e2e_figures.json unless told otherwise.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
FW = HERE.parent
F_CPU = 16_000_000
SAMPLE6_WIRE_BYTES = 8 + 14 + 2 + 1 + 1   # header + payload + CRC, COBS +1, delimiter


def link_budget() -> list[dict]:
    """SAMPLE6 frames per second per baud rate, and the UART's rate error at 16 MHz."""
    rows = []
    for baud in (115200, 500000, 1000000):
        ubrr = round(F_CPU / (8 * baud)) - 1          # double speed (U2X0 = 1)
        actual = F_CPU / (8 * (ubrr + 1))
        frames = baud / (10 * SAMPLE6_WIRE_BYTES)      # 8N1: 10 bits a byte
        ceiling = min(1000, int(frames * 0.8))         # PROTOCOL.md: 80 % of the link
        rows.append({"baud": baud, "ubrr_u2x": ubrr, "actual_baud": round(actual, 1),
                     "error_pct": round(100 * (actual - baud) / baud, 2),
                     "bytes_per_frame": SAMPLE6_WIRE_BYTES,
                     "max_frames_per_s": round(frames, 1), "rate_ceiling_hz": ceiling})
    return rows


def size_report() -> dict:
    elf = FW / "build" / "firmware_bridge.elf"
    r = subprocess.run(["make", "-s", "-C", str(FW), "size"], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(r.stdout + r.stderr)
    m = re.search(r"budget: flash (\d+) / (\d+) bytes .*static RAM (\d+) / (\d+) bytes",
                  r.stdout)
    sections = subprocess.run(["avr-size", "-A", str(elf)], capture_output=True,
                              text=True).stdout
    return {"flash": int(m.group(1)), "flash_budget": int(m.group(2)),
            "ram": int(m.group(3)), "ram_budget": int(m.group(4)),
            "report": r.stdout.strip(), "sections": sections.strip()}


class Tap:
    """pyserial port whose bytes a second FrameDecoder also sees (device headers)."""

    def __init__(self, port, baud):
        import serial

        from gimbalkit.devices.bridge.protocol import FrameDecoder

        self.ser = serial.Serial(port, baud, timeout=0, write_timeout=1.0)
        self.dec = FrameDecoder(synced=False)
        self.frames = []

    def read(self, n=1):
        d = self.ser.read(n)
        self.frames.extend(self.dec.feed(d))
        return d

    def __getattr__(self, name):
        return getattr(self.ser, name)

    def reset_input_buffer(self):
        self.ser.reset_input_buffer()
        self.dec.resync()


def open_tapped(port):
    from gimbalkit.devices.bridge.source import BridgeSource

    taps = []

    def factory(p, baud):
        taps.append(Tap(p, baud))
        return taps[-1]

    src = BridgeSource(port, serial_factory=factory, info_timeout=30.0).open()
    return src, taps[-1]


def read_until(src, sim, t_sim):
    out = []
    while sim.sim_time < t_sim:
        out.extend(src.read(timeout=0.05))
    return out


def stream_run() -> dict:
    from gimbalkit import filters, quat
    from gimbalkit.devices.bridge.protocol import Sample6
    from gimbalsim.bridge_sim import BridgeSimulator
    from gimbalsim.motion import Rest, Turn, scripted_motion

    segments = [Rest(1.5), Turn((0, 0, 1), 1.2, 1.0), Turn((1, 0, 0), 0.6, 0.8),
                Turn((0, 1, 0), -0.5, 0.8), Turn((1, 1, 0), 0.8, 1.0), Rest(0.9)]
    truth = scripted_motion(segments, rate=1000.0)
    with BridgeSimulator(motion=truth, speed=1.0) as sim:
        src, tap = open_tapped(sim.port)
        samples = read_until(src, sim, 6.0)
        commanded, measured = [], []
        for p0, p1 in ((1000, 2000), (1200, 1800), (1500, 1500), (1800, 1200), (2000, 1000),
                       (1234, 1766)):
            ack = src.set_servos(p0, p1)
            t_cmd = ack.t_us * 1e-6 + sim.device_clock_origin
            read_until(src, sim, sim.sim_time + 0.15)
            for ch, p in ((0, p0), (1, p1)):
                w = [w for r, w in sim.pulses(ch) if t_cmd + 0.021 < r < t_cmd + 0.12]
                commanded.append(p)
                measured.append((float(np.mean(w)), float(np.min(w)), float(np.max(w)), len(w)))
        ack = src.set_servos(1300, 1700)
        t_last = ack.t_us * 1e-6 + sim.device_clock_origin
        read_until(src, sim, t_last + 0.8)
        parked = [r for r, w in sim.pulses(0) if r > t_last and abs(w - 1500) < 0.25]
        status = src.request_status()
        counters = src.counters
        crc = src.decoder.counters.rejected
        origin = sim.device_clock_origin
        src.close()
        stats = sim.stop()
    by_seq = {f.seq: f for f in tap.frames if isinstance(f, Sample6)}
    t_us = np.array([f.t_us for f in by_seq.values()], dtype=np.int64)
    d = np.diff(np.sort(t_us))
    res = {"samples_decoded": len(samples), "crc_errors": crc,
           "dropped": counters.dropped, "rate_hz_from_timestamps": 1e6 / d.mean(),
           "interval_us_min": int(d.min()), "interval_us_max": int(d.max()),
           "interval_exact_fraction": float(np.mean(d == 5000))}
    for name in ("madgwick", filters.DEFAULT):
        f = filters.create(name, rate=200.0)
        errs, prev = [], None
        for s in samples:
            t_dev = by_seq[s.seq].t_us * 1e-6
            q = f.update(s.gyr, s.acc, dt=None if prev is None else t_dev - prev)
            prev = t_dev
            t = t_dev + origin
            k = int(np.clip(np.searchsorted(truth.t, t) - 1, 0, len(truth.t) - 2))
            a = float(np.clip((t - truth.t[k]) / (truth.t[k + 1] - truth.t[k]), 0, 1))
            errs.append(math.degrees(float(quat.angle_between(q, quat.slerp(
                truth.quat[k], truth.quat[k + 1], a)))))
        e = np.array(errs)
        res[f"orientation_error_deg_{name}"] = {"max": float(e.max()),
                                                "rms": float(np.sqrt(np.mean(e ** 2))),
                                                "p95": float(np.percentile(e, 95))}
    res["pwm"] = [{"commanded_us": c, "mean_us": m[0], "min_us": m[1], "max_us": m[2],
                   "pulses": m[3]} for c, m in zip(commanded, measured)]
    res["park_latency_s"] = (parked[0] - t_last) if parked else None
    res["status_after_park"] = {"flags": status.flags, "servo_us": list(status.servo_us)}
    res["cycles"] = {"isr": stats.isr, "loop_per_sample": stats.loop}
    res["sim"] = stats.sim
    return res


def fault_run(kind: str) -> dict:
    from gimbalkit.devices.bridge.protocol import Sample6
    from gimbalsim.bridge_sim import BridgeSimulator

    with BridgeSimulator(speed=1.0) as sim:
        src, tap = open_tapped(sim.port)
        read_until(src, sim, sim.sim_time + 0.4)
        if kind == "nack":
            sim.inject_nack(0.3)
        else:
            sim.inject_stuck_sda(5)
        read_until(src, sim, sim.sim_time + 1.6)
        st = src.request_status()
        origin = sim.device_clock_origin
        events = sim.events
        src.close()
        stats = sim.stop()
    t_fault = next(t for n, t, _ in events if n.startswith("fault-"))
    fault_end = t_fault + (0.3 if kind == "nack" else
                           next(t for n, t, _ in events if n == "sda-released") - t_fault)
    times = [f.t_us * 1e-6 + origin for f in tap.frames if isinstance(f, Sample6)]
    resumed = min(t for t in times if t > fault_end)
    return {"fault": kind, "twi_errors": st.twi_errors, "twi_recoveries": st.twi_recoveries,
            "dropped_samples": st.dropped_samples, "mcu_resets": int(stats.sim["resets"]),
            "fault_end_to_first_sample_s": resumed - fault_end,
            "sensor_resets": sum(1 for n, _, _ in events if n == "sensor-reset")}


def commanded_run(seconds: float) -> dict:
    """1 kHz for ``seconds`` of device time with a command injected every 100.037 ms."""
    from gimbalkit.devices.bridge.protocol import Ack, Info, Sample6, Status, build_request_info, \
        build_request_status, build_set_rate, build_set_servos
    from gimbalsim.bridge_sim import BridgeSimulator

    commands = [build_set_rate(1, 1000), build_set_servos(2, 1200, 1800),
                build_request_status(3), build_request_info(4), build_set_rate(5, 1000),
                build_set_servos(6, 1500, 1500), build_request_status(7)]
    start = 0.5
    with BridgeSimulator(speed=0, host_frames=commands, host_frame_period=0.100037,
                         host_frame_start=start) as sim:
        frames = sim.collect_frames(start + 0.1 + seconds)
        stats = sim.stop()
    first = next(i for i, f in enumerate(frames) if isinstance(f, Info) and f.rate_hz == 1000)
    t_us = np.array([f.t_us for f in frames[first:] if isinstance(f, Sample6)], np.int64)
    status = [f for f in frames if isinstance(f, Status)]
    seqs = np.array([f.seq for f in frames])
    return {"device_seconds_at_1khz": float(t_us[-1] - t_us[0]) * 1e-6,
            "samples": int(len(t_us)), "commands": sum(isinstance(f, Ack) for f in frames),
            "seq_gaps": int(np.sum(np.diff(seqs) != 1)),
            "dropped_samples": status[-1].dropped_samples,
            "tx_overruns": status[-1].tx_overruns, "rx_errors": status[-1].rx_errors,
            "interval_us_min": int(np.diff(t_us)[1:].min()),
            "interval_us_max": int(np.diff(t_us)[1:].max()),
            "sensor_unread": stats.sensor["unread"],
            "read_latency_max_us": stats.sensor["read_latency_max_us"],
            "read_latency_mean_us": stats.sensor["read_latency_mean_us"],
            "pass": stats.passes, "pass_with_command": stats.passes_cmd,
            "loop_per_sample": stats.loop, "isr": stats.isr, "sim": stats.sim}


def print_commanded(c: dict) -> None:
    print(f"\n1 kHz with a command every 100 ms: {c['device_seconds_at_1khz']:.1f} s of device "
          f"time, {c['samples']} samples, {c['commands']} commands; {c['dropped_samples']} "
          f"dropped samples, {c['seq_gaps']} seq gaps, {c['tx_overruns']} TX overruns, "
          f"interval {c['interval_us_min']}..{c['interval_us_max']} µs")
    print(f"  data-ready to read: max {c['read_latency_max_us']:.1f} µs, mean "
          f"{c['read_latency_mean_us']:.1f} µs, {c['sensor_unread']} never read (period "
          f"1000 µs)")
    for name in ("pass", "pass_with_command", "loop_per_sample"):
        v = c[name]
        print(f"  {name:<18} max {v['max']:>6} cycles ({v['max'] / 16:.1f} µs), mean "
              f"{v['mean']:.1f}, count {v['count']}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=str(FW / "build" / "e2e_figures.json"))
    ap.add_argument("--commanded", type=float, default=30.0,
                    help="device seconds of the 1 kHz run under commands (default 30)")
    ap.add_argument("--commanded-only", action="store_true",
                    help="run only the 1 kHz run under commands")
    args = ap.parse_args()
    subprocess.run(["make", "-s", "-C", str(FW), "all", "build/bridge_sim"], check=True,
                   capture_output=True)
    t0 = time.monotonic()
    if args.commanded_only:
        out = {"commanded": commanded_run(args.commanded)}
        out["wall_s"] = time.monotonic() - t0
        print_commanded(out["commanded"])
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=1, default=float))
        print(f"\nwrote {args.json} ({out['wall_s']:.1f} s)")
        return 0
    out = {"size": size_report(), "link_budget": link_budget(), "stream": stream_run(),
           "faults": [fault_run("nack"), fault_run("stuck")],
           "commanded": commanded_run(args.commanded)}
    out["wall_s"] = time.monotonic() - t0
    s = out["size"]
    print(s["report"])
    print("\nlink budget (SAMPLE6 = %d wire bytes, 8N1)" % SAMPLE6_WIRE_BYTES)
    print(f"{'baud':>8} {'UBRR':>5} {'actual':>10} {'error %':>8} {'frames/s':>9} {'ceiling Hz':>10}")
    for r in out["link_budget"]:
        print(f"{r['baud']:>8} {r['ubrr_u2x']:>5} {r['actual_baud']:>10} {r['error_pct']:>8} "
              f"{r['max_frames_per_s']:>9} {r['rate_ceiling_hz']:>10}")
    st = out["stream"]
    print(f"\nstream: {st['samples_decoded']} samples, {st['crc_errors']} CRC/framing errors, "
          f"{st['dropped']} dropped, rate {st['rate_hz_from_timestamps']:.4f} Hz, interval "
          f"{st['interval_us_min']}..{st['interval_us_max']} µs "
          f"({100 * st['interval_exact_fraction']:.1f} % exactly 5000)")
    for k, v in st.items():
        if k.startswith("orientation_error"):
            print(f"  {k}: max {v['max']:.3f}, rms {v['rms']:.3f}, p95 {v['p95']:.3f}")
    print("pwm: commanded -> measured mean [min, max] µs")
    for p in st["pwm"]:
        print(f"  {p['commanded_us']:>5} -> {p['mean_us']:.4f} [{p['min_us']:.4f}, "
              f"{p['max_us']:.4f}] over {p['pulses']} pulses")
    print(f"park latency after the last host frame: {st['park_latency_s']:.4f} s; "
          f"STATUS then {st['status_after_park']}")
    print("cycles per interrupt handler (max / mean / count):")
    for name, v in st["cycles"]["isr"].items():
        print(f"  {name:<12} {v['max']:>6} {v['mean']:>8.1f} {v['count']:>7}")
    lp = st["cycles"]["loop_per_sample"]
    print(f"  main loop per sample: max {lp['max']}, mean {lp['mean']:.1f} cycles "
          f"({lp['max'] / 16:.1f} µs max)")
    for f in out["faults"]:
        print(f"fault {f['fault']}: {f['twi_errors']} TWI errors, {f['twi_recoveries']} "
              f"recoveries, {f['dropped_samples']} dropped samples, {f['mcu_resets']} MCU "
              f"resets, samples back {f['fault_end_to_first_sample_s'] * 1e3:.1f} ms after "
              f"the fault ended")
    print_commanded(out["commanded"])
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1, default=float))
    print(f"\nwrote {args.json} ({out['wall_s']:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
