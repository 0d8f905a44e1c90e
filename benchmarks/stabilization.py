"""Stabilisation figures the way gimbal makers quote them, on simulated servo physics.

Per scenario (handheld walk = the demo's motion, vehicle vibration 5–30 Hz, fast target
sweep), servo preset and controller (ours; ours without feed-forward and latency
compensation; the naive Euler baseline; on Dynamixel X, ours on the factory gains):

* RMS pointing error, **angular vibration range** (± half the peak-to-peak signed
  residual after the warm-up), worst error, deg;
* rejection of base motion versus frequency: the base circles 2° at 0.5–15 Hz,
  residual RMS / 2°, and the −3 dB bandwidth (the lowest frequency at which the residual
  reaches 0.707 of the disturbance);
* maximum controllable pan and tilt speed: the fastest constant-rate sweep (90–360 °/s)
  the camera follows with a trailing error under 1° RMS over the middle of the sweep.

Everything runs in simulated time in one process (:mod:`gimbalsim.stabilization`: the
real filter, controller and loop; Dynamixels through the control-table twin and
:mod:`gimbalsim.actuators`; hobby servos through the real PCA9685 driver on the fake
SMBus), so the figures do not depend on the host's load. ``gimbalkit demo`` runs the
same chain against the pty twins in real time.

Usage (from the repository root)::

    .venv/bin/python benchmarks/stabilization.py                 # xl430 and mg996r
    .venv/bin/python benchmarks/stabilization.py --presets all \\
        --plot docs/guides/img/stabilization_rejection.png
    .venv/bin/python benchmarks/stabilization.py --quick         # the CI's short version

Writes ``benchmarks/results/stabilization.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
DEFAULT_JSON = REPO / "benchmarks" / "results" / "stabilization.json"
FREQS = (0.5, 1.0, 2.0, 5.0, 10.0, 15.0)
SPEEDS_DPS = (90.0, 180.0, 360.0)
SWEEP_AMPLITUDE_DEG = 2.0
SPEED_ERROR_DEG = 1.0


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def table(presets, controllers, scenarios, duration: float, seed: int) -> list[dict]:
    """RMS / vibration range / worst per scenario, preset and controller."""
    from gimbalsim.stabilization import FACTORY_LEAD, run

    rows = []
    for scen in scenarios:
        for preset in presets:
            for ctrl in controllers:
                if ctrl == "ours-factory" and preset not in FACTORY_LEAD:
                    continue  # no PID gains to tune: the same as ours
                r = run(duration=duration, scenario=scen, preset=preset, controller=ctrl, seed=seed)
                rows.append(
                    {
                        "scenario": scen,
                        "preset": preset,
                        "controller": ctrl,
                        "rms_deg": r["pointing_error_rms_deg"],
                        "vibration_range_deg": r["vibration_range_deg"],
                        "worst_deg": r["pointing_error_max_deg"],
                    }
                )
                print(_row(rows[-1]), flush=True)
    return rows


def _row(r: dict) -> str:
    return (
        f"{r['scenario']:10s} {r['preset']:11s} {r['controller']:13s} "
        f"{r['rms_deg']:7.3f} {'±':>2s}{r['vibration_range_deg']:6.3f} {r['worst_deg']:7.3f}"
    )


def rejection(preset: str, controller: str, freqs, seed: int, measure: float = 2.5) -> dict:
    """Residual / disturbance per base frequency, and the −3 dB bandwidth, Hz."""
    from gimbalsim.stabilization import SineMotion, bandwidth, run

    ratios = []
    for f in freqs:
        # Warm-up 3 s (2 s rest, 0.5 s fade-in, 0.5 s settling), then ≥ 2.5 s or 2 periods.
        dur = 3.0 + max(measure, 2.0 / f)
        r = run(
            duration=dur,
            preset=preset,
            controller=controller,
            seed=seed,
            motion=SineMotion(f, math.radians(SWEEP_AMPLITUDE_DEG)),
        )
        ratios.append(r["pointing_error_rms_deg"] / SWEEP_AMPLITUDE_DEG)
    return {"freqs_hz": list(freqs), "ratio": ratios, "bandwidth_hz": bandwidth(freqs, ratios)}


def max_speed(preset: str, controller: str, axis: str, speeds, seed: int) -> float | None:
    """Fastest sweep rate (°/s) followed with < 1° RMS trailing error mid-sweep."""
    import numpy as np

    from gimbalkit.control.compensation import Compensation
    from gimbalsim.rig import HandheldMotion
    from gimbalsim.stabilization import RateSweep, build

    best = None
    span = math.radians(90.0)
    for v in speeds:
        rate = math.radians(v)
        t_start = 3.2
        dur = t_start + span / rate + 0.3
        comp = None if controller == "ours" else Compensation()
        b = build(
            preset=preset,
            controller=controller,
            seed=seed,
            motion=HandheldMotion(seed=seed, scale=0.0),
            mode=lambda t0, a=axis, r=rate: RateSweep(t0 + t_start, a, r, span),
            max_rate=math.radians(720.0),
            max_accel=math.radians(7200.0),
            compensation=comp,
        )
        b.loop.run(duration=dur)
        t = np.asarray(b.meter.times)
        e = np.asarray(b.meter.errors)
        mid = (t >= t_start + 0.25 * span / rate) & (t <= t_start + 0.75 * span / rate)
        if not mid.any():
            break
        err = float(np.sqrt(np.mean(e[mid] ** 2)))
        if err > SPEED_ERROR_DEG:
            break
        best = v
    return best


def plot(path: Path, rejections: dict) -> None:
    """Rejection (dB) versus frequency, one line per preset and controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for key, r in rejections.items():
        db = [20 * math.log10(max(x, 1e-6)) for x in r["ratio"]]
        ax.semilogx(r["freqs_hz"], db, marker="o", ms=3, label=key)
    ax.axhline(-3.0, color="grey", ls="--", lw=0.8)
    ax.set_xlabel("base frequency (Hz)")
    ax.set_ylabel("residual / base motion (dB)")
    ax.set_title("Rejection of base motion (2° circle), simulated servos")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv=None) -> int:
    """Run the benchmark; prints the tables and writes the JSON."""
    from gimbalsim.stabilization import CONTROLLERS, PRESETS, SCENARIOS

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--presets", default="xl430,mg996r", help="comma list or 'all' (default xl430,mg996r)")
    ap.add_argument("--duration", type=float, default=15.0, help="s per table run (simulated; default 15)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--quick", action="store_true", help="handheld table only, 8 s runs (the CI's version)")
    ap.add_argument("--no-sweeps", action="store_true", help="skip the rejection and max-speed sweeps")
    ap.add_argument("--sweeps-only", action="store_true", help="only the rejection and max-speed sweeps")
    ap.add_argument("--scenarios", default=None, help="comma list of table scenarios (default all)")
    ap.add_argument("--no-rejection", action="store_true", help="skip the rejection sweep")
    ap.add_argument("--plot", type=Path, default=None, metavar="FILE.png", help="rejection-vs-frequency plot")
    ap.add_argument("--json", type=Path, default=DEFAULT_JSON)
    args = ap.parse_args(argv)
    presets = (
        list(PRESETS) if args.presets == "all" else [p.strip() for p in args.presets.split(",") if p.strip()]
    )
    bad = [p for p in presets if p not in PRESETS]
    if bad:
        print(f"unknown preset(s) {bad}; known: {', '.join(PRESETS)}", file=sys.stderr)
        return 2
    scenarios = ("handheld",) if args.quick else SCENARIOS
    if args.scenarios:
        scenarios = tuple(x.strip() for x in args.scenarios.split(",") if x.strip())
    duration = 8.0 if args.quick else args.duration
    t0 = time.perf_counter()
    print(f"{'scenario':10s} {'preset':11s} {'controller':13s} {'RMS°':>7s} {'vib°':>8s} {'worst°':>7s}")
    rows = [] if args.sweeps_only else table(presets, CONTROLLERS, scenarios, duration, args.seed)
    rejections: dict = {}
    speeds: list = []
    if not (args.quick or args.no_sweeps):
        print("\nrejection (residual / 2° base circle) and -3 dB bandwidth")
        print(f"{'preset':11s} {'controller':13s} " + " ".join(f"{f:>6g}Hz" for f in FREQS) + "   bw Hz")
        for preset in presets if not args.no_rejection else ():
            for ctrl in CONTROLLERS[:3]:
                r = rejection(preset, ctrl, FREQS, args.seed)
                rejections[f"{preset} {ctrl}"] = r
                bw = "> 15" if r["bandwidth_hz"] is None else f"{r['bandwidth_hz']:.1f}"
                print(
                    f"{preset:11s} {ctrl:13s} " + " ".join(f"{x:8.3f}" for x in r["ratio"]) + f"   {bw}",
                    flush=True,
                )
        print(
            f"\nmax controllable speed (°/s; trailing error < {SPEED_ERROR_DEG:g}° RMS; tested {SPEEDS_DPS})"
        )
        for preset in presets:
            for ctrl in CONTROLLERS[:3]:
                pan = max_speed(preset, ctrl, "pan", SPEEDS_DPS, args.seed)
                tilt = max_speed(preset, ctrl, "tilt", SPEEDS_DPS, args.seed)
                speeds.append({"preset": preset, "controller": ctrl, "pan_dps": pan, "tilt_dps": tilt})
                print(f"{preset:11s} {ctrl:13s} pan {pan!s:>6} tilt {tilt!s:>6}", flush=True)
        if args.plot is not None and rejections:
            plot(args.plot, rejections)
            print(f"plot written to {args.plot}")
    elapsed = time.perf_counter() - t0
    cpu = _cpu()
    print(f"\n{elapsed:.0f} s on {cpu} ({os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f})")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(
        json.dumps(
            {
                "benchmark": "stabilization",
                "command": " ".join(
                    ["benchmarks/stabilization.py", *(argv if argv is not None else sys.argv[1:])]
                ),
                "cpu": cpu,
                "cpus": os.cpu_count(),
                "seed": args.seed,
                "duration_s": duration,
                "table": rows,
                "rejection": rejections,
                "max_speed": speeds,
                "elapsed_s": elapsed,
            },
            indent=2,
        )
    )
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
