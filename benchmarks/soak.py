"""Soak: resident memory, open files, threads and CPU per minute of a long run.

Two children run side by side for ``--minutes`` (each in its own process, measured from
outside through ``/proc``):

``loop``
    The control loop at 200 Hz on the host clock over the in-process twins (the motion
    IMU at 1 kHz, two simulated XL430 servos behind the threaded servo writer, read back
    every 0.1 s), recording to MCAP, with faults: the IMU falls silent for 1.5 s every
    20 s (the loop holds, records failsafe events and resumes).
``record``
    The MCAP recorder fed 1 kHz samples (9-axis) plus orientations and joint states at
    200 Hz, as ``gimbalkit record`` and ``run --log`` do, with faults: a 0.5 s gap every
    15 s and a failsafe event each time.

Every ``--interval`` s (60 by default) the parent reads each child's VmRSS, open file
descriptors, threads and CPU time (user + system), and the child's recorder figures (the
messages waiting in its queue, written, dropped: each child reports them to a status file
every 5 s), then prints one row per child and minute and writes
``benchmarks/results/soak.json``. A queue that grows means the writer thread gets less
CPU than the stream needs (a loaded machine): RSS then grows with it, up to the queue's
bound (``max_queue``), and is not a leak. Growth is judged from the RSS slope
from the end of the second interval on (start-up allocations excluded).

Usage (from the repository root)::

    .venv/bin/python benchmarks/soak.py --minutes 3
    .venv/bin/python benchmarks/soak.py --minutes 60 --interval 300
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def _report_recorder(recorder, path: Path, every: float = 5.0) -> None:
    """Write the recorder's queue length and counters to ``path`` (JSON) every ``every`` s,
    from a daemon thread, for the parent to read."""
    import threading

    def run() -> None:
        while True:
            figures = {
                "queued": len(recorder._queue),
                "written": recorder.written,
                "dropped": recorder.dropped,
            }
            tmp = path.with_suffix(".tmp")
            tmp.write_text(json.dumps(figures))
            os.replace(tmp, path)
            time.sleep(every)

    threading.Thread(target=run, name="soak-status", daemon=True).start()


def _child_loop(out_dir: Path) -> None:
    from gimbalkit import filters
    from gimbalkit.control.kinematics import JointRange, RigModel
    from gimbalkit.control.loop import ControlLoop, LoopSettings, MonotonicClock
    from gimbalkit.control.modes import PointingController, Stabilise
    from gimbalkit.control.safety import SafetyPolicy
    from gimbalkit.control.trajectory import SlerpTrajectory
    from gimbalkit.logs.mcap_log import McapRecorder
    from gimbalsim.dynamixel_sim import SimServo
    from gimbalsim.rig import HandheldMotion, MotionImuSource, RigTruth, SimServoJoints, joint_limits

    clock = MonotonicClock()
    rig = RigModel(
        mount=(math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)),
        pan_range=JointRange(math.radians(-170), math.radians(170)),
        tilt_range=JointRange(math.radians(-80), math.radians(80)),
    )
    servos = [SimServo("xl430", 1), SimServo("xl430", 2)]
    truth = RigTruth(rig, HandheldMotion(seed=3), lambda: (servos[0].position_rad, servos[1].position_rad))
    truth.t0 = clock.now()
    source = MotionImuSource(truth, clock, rate=1000.0, seed=5).open()
    sink = SimServoJoints(servos, joint_limits(rig), safe="torque-off").open()
    recorder = McapRecorder(out_dir / "soak-loop.mcap", rotate_s=600.0)
    _report_recorder(recorder, out_dir / "loop.status.json")
    t0 = clock.now()

    def faults(loop, t, out):
        source.paused = (t - t0) % 20.0 >= 18.5  # 1.5 s of silence every 20 s

    loop = ControlLoop(
        source,
        filters.create(filters.DEFAULT, 1000.0),
        PointingController(rig, Stabilise(), SlerpTrajectory(math.radians(180), math.radians(720))),
        sink,
        clock,
        LoopSettings(
            rate_hz=200.0, read_every=0.1, safety=SafetyPolicy(imu_lost="park", failsafe_timeout=1.0)
        ),
        recorder=recorder,
        observers=[faults],
    )
    print("ready", flush=True)
    loop.run()


def _child_record(out_dir: Path) -> None:
    import numpy as np

    from gimbalkit.devices.sample import Sample
    from gimbalkit.logs.mcap_log import McapRecorder

    rec = McapRecorder(out_dir / "soak-record.mcap", rotate_s=600.0)
    _report_recorder(rec, out_dir / "record.status.json")
    rng = np.random.default_rng(1)
    t0 = time.monotonic()
    k = 0
    print("ready", flush=True)
    while True:
        t = t0 + k * 0.001
        delay = t - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        phase = (t - t0) % 15.0
        if phase >= 14.5:  # a 0.5 s gap of the source every 15 s
            if phase - 14.5 < 0.001:
                rec.record_event(t, "imu lost", "hold")
            k += 1
            continue
        g, a, m = rng.normal(0, 0.01, 3), rng.normal((0, 0, 9.81), 0.05), rng.normal((20, 0, -40), 0.5)
        rec.record_sample(Sample(t, g, a, m, seq=k))
        if k % 5 == 0:
            rec.record_orientation(t, (1.0, 0.0, 0.0, 0.0))
            rec.record_joints(t, ("pan", "tilt"), (0.1, -0.2))
        k += 1


def _proc_figures(pid: int) -> dict:
    status = Path(f"/proc/{pid}/status").read_text()
    fields = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
    stat = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    ticks = os.sysconf("SC_CLK_TCK")
    return {
        "rss_mb": int(fields["VmRSS"].split()[0]) / 1024.0,
        "fds": len(os.listdir(f"/proc/{pid}/fd")),
        "threads": int(fields["Threads"]),
        "cpu_s": (int(stat[11]) + int(stat[12])) / ticks,  # utime + stime
    }


def main(argv=None) -> int:
    """Run the soak (or, with ``--child``, one of its children)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--minutes", type=float, default=3.0, help="length of the soak (default 3)")
    ap.add_argument("--interval", type=float, default=60.0, help="s between measurements (default 60)")
    ap.add_argument("--child", choices=("loop", "record"), help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        (_child_loop if args.child == "loop" else _child_record)(Path(args.out))
        return 0

    with tempfile.TemporaryDirectory(prefix="gimbalkit-soak-") as tmp:
        children = {}
        for name in ("loop", "record"):
            children[name] = subprocess.Popen(
                [sys.executable, __file__, "--child", name, "--out", tmp], stdout=subprocess.PIPE, text=True
            )
        for name, p in children.items():
            if p.stdout.readline().strip() != "ready":
                raise SystemExit(f"soak: the {name} child did not start")
        t0 = time.monotonic()
        rows = []
        prev = {name: _proc_figures(p.pid) for name, p in children.items()}
        print(
            f"{'child':7s} {'min':>6s} {'RSS MB':>8s} {'fds':>4s} {'thr':>4s} {'CPU %':>6s} "
            f"{'queued':>7s} {'written':>9s} {'dropped':>7s}"
        )
        n = max(1, int(round(args.minutes * 60.0 / args.interval)))
        for k in range(1, n + 1):
            time.sleep(max(0.0, t0 + k * args.interval - time.monotonic()))
            for name, p in children.items():
                if p.poll() is not None:
                    raise SystemExit(f"soak: the {name} child exited with {p.returncode}")
                f = _proc_figures(p.pid)
                cpu = 100.0 * (f["cpu_s"] - prev[name]["cpu_s"]) / args.interval
                prev[name] = f
                try:
                    rec = json.loads((Path(tmp) / f"{name}.status.json").read_text())
                except (OSError, ValueError):
                    rec = {"queued": -1, "written": -1, "dropped": -1}
                row = {
                    "child": name,
                    "minute": round(k * args.interval / 60.0, 2),
                    **f,
                    "cpu_pct": round(cpu, 1),
                    **rec,
                }
                rows.append(row)
                print(
                    f"{name:7s} {row['minute']:6.2f} {f['rss_mb']:8.1f} {f['fds']:4d} "
                    f"{f['threads']:4d} {cpu:6.1f} {rec['queued']:7d} {rec['written']:9d} {rec['dropped']:7d}"
                )
        for p in children.values():
            p.terminate()
            p.wait(timeout=30)
            p.stdout.close()
    summary = {}
    for name in ("loop", "record"):
        r = [x for x in rows if x["child"] == name]
        r = r[1:] if len(r) >= 3 else r  # the first interval holds the start-up allocations
        if len(r) >= 2:
            slope = (r[-1]["rss_mb"] - r[0]["rss_mb"]) / ((r[-1]["minute"] - r[0]["minute"]) / 60.0)
            summary[name] = {"rss_growth_mb_per_h": round(slope, 2), "fds_change": r[-1]["fds"] - r[0]["fds"]}
    cpu_name = next(
        (
            line.split(":", 1)[1].strip()
            for line in Path("/proc/cpuinfo").read_text().splitlines()
            if "model name" in line
        ),
        platform.processor(),
    )
    result = {
        "minutes": args.minutes,
        "interval_s": args.interval,
        "cpu": cpu_name,
        "rows": rows,
        "summary": summary,
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "soak.json").write_text(json.dumps(result, indent=2))
    for name, s in summary.items():
        print(
            f"{name}: RSS growth {s['rss_growth_mb_per_h']:+.2f} MB/h from the second interval on, "
            f"fds {s['fds_change']:+d}"
        )
    print(f"CPU: {cpu_name}; written {RESULTS / 'soak.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
