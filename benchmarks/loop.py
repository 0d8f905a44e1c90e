"""Control-loop benchmark: per-cycle compute time, and the highest rate the loop sustains.

Part 1 — per-cycle compute (paced at the loop rate; only the work is timed): for each
filter, one cycle is the filter updates
for the samples that arrive per cycle (IMU rate / loop rate), the controller step
(target, slerp, inverse kinematics) and the servo packet (one ``GroupSyncWrite`` built and
written by the real dynamixel-sdk to the simulated bus on a pty). The quaternion
controller and the naive Euler baseline are timed side by side.

Part 2 — sustainable rate: the real demo chain (IMU twin and Dynamixel twin in child
processes, pyserial, dynamixel-sdk, the loop with its clock and sleeps) at increasing
loop rates; a rate is sustained when the loop achieves ≥ 99 % of it with ≤ 0.1 % deadline
misses.

    .venv/bin/python benchmarks/loop.py                 # both parts
    .venv/bin/python benchmarks/loop.py --cycles 5000 --rates 200,400,800 --seconds 5

Prints tables and writes ``benchmarks/results/loop.json``. Timing depends on the machine
and its load, which is recorded with the results.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"


def _stats(a) -> dict:
    a = np.asarray(a) * 1e6
    return {"median_us": float(np.median(a)), "p99_us": float(np.percentile(a, 99)), "max_us": float(a.max())}


def compute_per_cycle(cycles: int, loop_rate: float, imu_rate: float, realtime: bool = True) -> list[dict]:
    """Time filter + controller + servo packet per cycle for every filter and controller."""
    from gimbalkit import filters
    from gimbalkit.control.modes import PointingController, Stabilise
    from gimbalkit.control.rig import servo_limits
    from gimbalkit.control.trajectory import SlerpTrajectory
    from gimbalkit.devices.dynamixel import DynamixelBus, DynamixelJoints, JointSpec
    from gimbalkit.devices.sink import JointLimits
    from gimbalsim.rig import DynamixelSimProcess, EulerBaselineController, RigTruth, build_scenario

    scen = build_scenario("handheld")
    rig = scen.rig
    truth = RigTruth(rig, scen.motion, lambda: (0.0, 0.0))
    per = imu_rate / loop_rate
    n_samples = int(math.ceil(cycles * per)) + 1
    t_s = 2.0 + np.arange(n_samples) / imu_rate  # start after the rest: the rig moves
    imu = [truth.imu(t) for t in t_s]
    rows = []
    (plo, phi), (tlo, thi) = servo_limits(rig)
    with DynamixelSimProcess(ids=(1, 2), model="xl430") as bus_sim:
        bus = DynamixelBus(bus_sim.port, baud=1_000_000)
        joints = DynamixelJoints(
            bus,
            [
                JointSpec("pan", 1, limits=JointLimits(plo, phi)),
                JointSpec("tilt", 2, limits=JointLimits(tlo, thi)),
            ],
            model="xl430",
        )
        joints.open()
        from gimbalkit.control.loop import release_realtime, request_realtime

        sched = request_realtime() if realtime else "normal"
        try:
            combos = [(f, "quaternion") for f in filters.names()] + [(filters.DEFAULT, "euler")]
            for fname, ctl_name in combos:
                f = filters.create(fname, imu_rate)
                mode = Stabilise()
                ctl = (
                    PointingController(rig, mode, SlerpTrajectory(math.pi, 4 * math.pi))
                    if ctl_name == "quaternion"
                    else EulerBaselineController(rig, mode)
                )
                tf, tc, tw, tt = [], [], [], []
                k = 0
                q = None
                next_slot = time.monotonic()
                for c in range(cycles):
                    # Paced at the loop rate, as in the loop: back to back, the servo
                    # writes would outrun the simulated bus and block on the full pty.
                    next_slot += 1.0 / loop_rate
                    time.sleep(max(0.0, next_slot - time.monotonic()))
                    # Samples due in this cycle (fractional rates spread evenly).
                    k_end = int((c + 1) * per)
                    t0 = time.perf_counter()
                    while k < k_end:
                        g, a, _ = imu[k]
                        q = f.update(g, a, None, 1.0 / imu_rate)
                        k += 1
                    t1 = time.perf_counter()
                    out = ctl.step(float(t_s[min(k, n_samples - 1)]), 1.0 / loop_rate, q)
                    t2 = time.perf_counter()
                    joints.write(out.servo)
                    t3 = time.perf_counter()
                    tf.append(t1 - t0)
                    tc.append(t2 - t1)
                    tw.append(t3 - t2)
                    tt.append(t3 - t0)
                rows.append(
                    {
                        "filter": fname,
                        "controller": ctl_name,
                        "cycles": cycles,
                        "scheduling": sched,
                        "samples_per_cycle": per,
                        "filter_us": _stats(tf),
                        "control_us": _stats(tc),
                        "servo_packet_us": _stats(tw),
                        "total_us": _stats(tt),
                    }
                )
        finally:
            if sched.startswith("SCHED_FIFO"):
                release_realtime()  # before the SDK busy-waits for replies again
            try:
                joints.close()
            except Exception as exc:  # a loaded machine can miss the SDK's reply timeout
                print(f"  (closing the servos: {exc})")
    return rows


def sustainable_rate(rates, seconds: float, imu_rate: int, realtime: bool = True) -> list[dict]:
    """Run the demo chain at each loop rate; report achieved rate and misses."""
    from gimbalkit.commands import demo

    rows = []
    for rate in rates:
        p = argparse.ArgumentParser()
        demo.register(p.add_subparsers())
        args = p.parse_args(
            [
                "demo",
                "--duration",
                str(seconds),
                "--no-live",
                "--rate",
                str(rate),
                "--imu-rate",
                str(imu_rate),
            ]
            + ([] if realtime else ["--no-realtime"])
        )
        devnull = open(os.devnull, "w")
        old, sys.stderr = sys.stderr, devnull
        try:
            rep = demo.run_demo(args)
        except Exception as exc:  # a twin that failed to come up: say so, go on
            sys.stderr = old
            print(f"  {rate:7.0f} Hz: did not run ({exc})", flush=True)
            rows.append({"rate_setting_hz": rate, "error": str(exc), "sustained": False})
            continue
        finally:
            sys.stderr = old
            devnull.close()
        ok = rep["rate_hz"] >= 0.99 * rate and rep["deadline_misses"] <= 0.001 * rep["cycles"]
        rows.append(
            {
                "rate_setting_hz": rate,
                "rate_hz": rep["rate_hz"],
                "cycles": rep["cycles"],
                "deadline_misses": rep["deadline_misses"],
                "compute_median_us": rep["compute_median_us"],
                "compute_p99_us": rep["compute_p99_us"],
                "pointing_error_rms_deg": rep["pointing_error_rms_deg"],
                "scheduling": rep["scheduling"],
                "sustained": bool(ok),
            }
        )
        print(
            f"  {rate:7.0f} Hz: achieved {rep['rate_hz']:8.1f} Hz, misses "
            f"{rep['deadline_misses']:5d}/{rep['cycles']}, p99 {rep['compute_p99_us']:.0f} µs, "
            f"{'sustained' if ok else 'NOT sustained'}",
            flush=True,
        )
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--cycles", type=int, default=1000, help="cycles per filter in part 1 (paced at --loop-rate)"
    )
    ap.add_argument("--loop-rate", type=float, default=200.0, help="loop rate for part 1, Hz")
    ap.add_argument("--imu-rate", type=int, default=500, help="IMU rate, Hz")
    ap.add_argument(
        "--rates",
        default="200,400,600,800,1000,1500",
        help="loop rates for part 2, Hz (comma separated; empty: skip)",
    )
    ap.add_argument("--seconds", type=float, default=5.0, help="seconds per rate in part 2")
    ap.add_argument("--out", default=str(RESULTS / "loop.json"))
    ap.add_argument(
        "--no-realtime", action="store_true", help="do not ask for SCHED_FIFO for the timed thread / the loop"
    )
    args = ap.parse_args(argv)

    load_before = os.getloadavg()
    print(
        f"Part 1: per-cycle compute at {args.loop_rate:g} Hz loop, {args.imu_rate} Hz IMU "
        f"({args.cycles} cycles each); µs"
    )
    rows = compute_per_cycle(args.cycles, args.loop_rate, args.imu_rate, not args.no_realtime)
    hdr = (
        f"  {'filter':14s} {'controller':10s} {'filter med':>10s} {'control med':>11s} "
        f"{'servo med':>9s} {'total med':>9s} {'total p99':>9s} {'total max':>9s}"
    )
    print(hdr)
    for r in rows:
        print(
            f"  {r['filter']:14s} {r['controller']:10s} {r['filter_us']['median_us']:10.1f} "
            f"{r['control_us']['median_us']:11.1f} {r['servo_packet_us']['median_us']:9.1f} "
            f"{r['total_us']['median_us']:9.1f} {r['total_us']['p99_us']:9.1f} "
            f"{r['total_us']['max_us']:9.1f}"
        )
    rate_rows = []
    rates = [float(x) for x in args.rates.split(",") if x.strip()]
    if rates:
        print(f"Part 2: the demo chain (twins in child processes) for {args.seconds:g} s per rate")
        rate_rows = sustainable_rate(rates, args.seconds, args.imu_rate, not args.no_realtime)
        ok = [r["rate_setting_hz"] for r in rate_rows if r["sustained"]]
        print(f"  highest sustained rate: {max(ok):g} Hz" if ok else "  no rate sustained")
    out = {
        "compute": rows,
        "rates": rate_rows,
        "highest_sustained_hz": max(
            [r["rate_setting_hz"] for r in rate_rows if r["sustained"]], default=None
        ),
        "machine": {"cpus": os.cpu_count(), "loadavg_before": load_before, "loadavg_after": os.getloadavg()},
        "command": "benchmarks/loop.py " + " ".join(argv if argv is not None else sys.argv[1:]),
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
