"""Per-cycle time of the Dynamixel joint I/O against the pty simulator, real SDK.

One control cycle commands every servo and reads every servo back. Compared side by
side, for N servos:

* ``sync``   one GroupSyncWrite of goal positions + one GroupSyncRead (Protocol 2.0)
* ``bulk``   one GroupSyncWrite + one GroupBulkRead (Protocol 2.0)
* ``each``   N WRITE (with status) + N READ, one servo at a time (the naive loop)
* ``ax12``   Protocol 1.0: one SYNC_WRITE + N READ (the AX-12A has no SYNC/BULK_READ)

each with the servos' Return Delay Time at its default 250 (0.5 ms per reply) and at 0,
and optionally ``--wire`` adding the bytes' time on a real 1 Mbps line. The ratio column
is ``each`` over the row's time at the same N and delay. The pty has no wire time of
its own: the figures are host (Python + SDK) cost plus the simulated delays. The
simulator runs in its own process (``python -m gimbalsim dynamixel``), as a bus would.

Usage (from the repository root)::

    .venv/bin/python benchmarks/dynamixel_cycle.py              # N = 2, 4; 200 cycles
    .venv/bin/python benchmarks/dynamixel_cycle.py --servos 2,8 --cycles 500 --wire

Writes ``benchmarks/results/dynamixel_cycle.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import signal
import statistics
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

from gimbalkit.devices.dynamixel import DynamixelBus, DynamixelCommError

REPO = Path(__file__).resolve().parents[1]
DEFAULT_JSON = REPO / "benchmarks" / "results" / "dynamixel_cycle.json"
BAUD = 1_000_000


@contextmanager
def simulator(n: int, model: str, delay: int, wire: bool):
    """The simulator in its own process (as a real bus would be: no shared GIL)."""
    cmd = [
        sys.executable,
        "-m",
        "gimbalsim",
        "dynamixel",
        "--ids",
        ",".join(str(i) for i in range(1, n + 1)),
        "--model",
        model,
        "--baud",
        str(BAUD),
        "--return-delay",
        str(delay),
    ] + (["--wire-time"] if wire else [])
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        yield proc.stdout.readline().strip()
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()


def cycle_times(method: str, n: int, delay: int, cycles: int, wire: bool) -> tuple[list[float], int]:
    """Seconds per good cycle of ``method`` on ``n`` simulated servos, and the number of
    cycles that failed (a status timeout: the host or simulator was descheduled longer
    than the SDK's ~34 ms packet timeout)."""
    model = "ax12" if method == "ax12" else "xl430"
    ids = list(range(1, n + 1))
    with simulator(n, model, delay, wire) as port:
        protocol = 1.0 if method == "ax12" else 2.0
        read_method = {"sync": "sync", "bulk": "bulk"}.get(method, "each")
        with DynamixelBus(port, baud=BAUD, protocol=protocol, read_method=read_method) as bus:
            for sid in ids:
                bus.check_model(sid)
            bus.set_torque(ids, True)
            centre = 512 if method == "ax12" else 2048
            out, failed = [], 0
            for k in range(cycles + 10):
                goals = {sid: centre + (k % 20) for sid in ids}
                t0 = time.perf_counter()
                try:
                    if method == "each":
                        for sid, g in goals.items():
                            bus.write(sid, "goal_position", g)
                        for sid in ids:
                            bus.read(sid, "present_position")
                    else:
                        bus.write_positions(goals)
                        _, failures = bus.read_positions(ids)
                        if failures:
                            raise next(iter(failures.values()))
                except DynamixelCommError:
                    failed += k >= 10
                    continue
                if k >= 10:  # warm-up cycles excluded
                    out.append(time.perf_counter() - t0)
            return out, failed


def main(argv=None) -> int:
    """Run the comparison, print the table, write the JSON; returns 0."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--servos", default="2,4", help="comma-separated servo counts")
    ap.add_argument("--cycles", type=int, default=200)
    ap.add_argument("--wire", action="store_true", help="add 1 Mbps byte times to replies")
    ap.add_argument("--json", type=Path, default=DEFAULT_JSON)
    args = ap.parse_args(argv)
    counts = [int(x) for x in args.servos.split(",")]
    rows = []
    for n in counts:
        for delay in (250, 0):
            results = {}
            for method in ("sync", "bulk", "each", "ax12"):
                t, failed = cycle_times(method, n, delay, args.cycles, args.wire)
                results[method] = {
                    "median_ms": 1e3 * statistics.median(t),
                    "p95_ms": 1e3 * sorted(t)[int(0.95 * (len(t) - 1))],
                    "max_ms": 1e3 * max(t),
                    "failed_cycles": failed,
                }
            each = results["each"]["median_ms"]
            for method, r in results.items():
                rows.append(
                    {
                        "servos": n,
                        "return_delay_us": 2 * delay,
                        "method": method,
                        **r,
                        "each_over_this": each / r["median_ms"],
                    }
                )
    head = (
        f"{'N':>2} {'delay':>6} {'method':>6} {'median ms':>10} {'p95 ms':>8} {'max ms':>8} "
        f"{'each/this':>10} {'failed':>6}"
    )
    print(
        f"Dynamixel cycle (write all + read all), real dynamixel-sdk on the pty simulator, "
        f"{args.cycles} cycles{', 1 Mbps wire time' if args.wire else ''}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['servos']:>2} {r['return_delay_us']:>4}us {r['method']:>6} {r['median_ms']:>10.3f} "
            f"{r['p95_ms']:>8.3f} {r['max_ms']:>8.3f} {r['each_over_this']:>9.2f}x "
            f"{r['failed_cycles']:>6}"
        )
    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} CPUs")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(
        json.dumps(
            {
                "benchmark": "dynamixel_cycle",
                "cycles": args.cycles,
                "wire_time": args.wire,
                "baud": BAUD,
                "python": platform.python_version(),
                "machine": platform.machine(),
                "cpus": os.cpu_count(),
                "loadavg": list(os.getloadavg()),
                "rows": rows,
            },
            indent=2,
        )
    )
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
