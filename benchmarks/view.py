"""Live-view benchmark: the demo's loop figures with 0, 1 and 3 connected Foxglove clients,
and the latency from a sample's time to its frame's arrival at a client.

Every case runs the real ``gimbalkit demo`` (twins in child processes, pyserial,
dynamixel-sdk, the loop at 200 Hz) in a subprocess, with a report; clients are separate
processes (as the Foxglove app would be) speaking the WebSocket protocol with the plain
``websockets`` library: they subscribe to every channel and note, per message, the arrival
time on the host's epoch clock against the message's log time (the sample's or cycle's
time on the same clock), so the latency includes the publisher thread, the SDK's queue
and the socket.

Cases: ``no view`` (no ``--view``), ``view, 0 clients``, ``view, 1 client``,
``view, 3 clients``; ``--client-nice`` runs the clients at a lower CPU priority, which
separates what the view costs the rig's processes from what the viewers' own CPU use
takes from the simulator twins on a small machine. Each case is repeated ``--repeat``
times, interleaved, because the machine's load (which is recorded) moves the deadline
figures more than anything else.

    .venv/bin/python benchmarks/view.py                      # 10 s per case, once
    .venv/bin/python benchmarks/view.py --seconds 20 --repeat 2

Prints a table and writes ``benchmarks/results/view.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
CASES = (("no view", None), ("view, 0 clients", 0), ("view, 1 client", 1), ("view, 3 clients", 3))


def client_main(url: str, out: str, give_up: float = 90.0) -> int:
    """A benchmark client: connect (retrying until the server is up), subscribe to every
    channel, record ``(topic, arrival_ns - log_time_ns)`` until the server goes away."""
    import websockets
    from websockets.sync.client import connect

    deadline = time.monotonic() + give_up
    ws = None
    while ws is None:
        try:
            ws = connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None, open_timeout=2)
        except (OSError, websockets.exceptions.InvalidHandshake, TimeoutError):
            if time.monotonic() > deadline:
                return 1
            time.sleep(0.05)
    lat: dict[str, list] = {}
    by_sub: dict[int, str] = {}
    with ws:
        ws.recv()  # serverInfo
        try:
            while True:
                frame = ws.recv()
                if isinstance(frame, str):
                    op = json.loads(frame)
                    if op.get("op") == "advertise":
                        subs = []
                        for c in op["channels"]:
                            sid = len(by_sub) + 1
                            by_sub[sid] = c["topic"]
                            subs.append({"id": sid, "channelId": c["id"]})
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                    continue
                now = time.time_ns()
                sub, log_time = struct.unpack_from("<IQ", frame, 1)
                lat.setdefault(by_sub[sub], []).append((now - log_time) / 1e6)
        except websockets.exceptions.ConnectionClosed:
            pass
    Path(out).write_text(json.dumps(lat))
    return 0


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_case(label: str, clients: int | None, seconds: float, workdir: Path, nice: int = 0) -> dict:
    """One demo run with ``clients`` clients (None: no view); returns its figures."""
    report = workdir / f"report-{time.monotonic_ns()}.json"
    cmd = [
        sys.executable,
        "-m",
        "gimbalkit",
        "demo",
        "--duration",
        str(seconds),
        "--no-live",
        "--report",
        str(report),
    ]
    procs = []
    if clients is not None:
        port = _free_port()
        cmd += ["--view", f"127.0.0.1:{port}"]
        for k in range(clients):
            out = workdir / f"client-{port}-{k}.json"
            procs.append(
                (
                    out,
                    subprocess.Popen(
                        [
                            sys.executable,
                            __file__,
                            "--client",
                            f"ws://127.0.0.1:{port}",
                            "--client-out",
                            str(out),
                        ]
                    ),
                )
            )
    load = os.getloadavg()
    demo = subprocess.run(cmd, capture_output=True, text=True, timeout=seconds + 180)
    for _, p in procs:
        p.wait(timeout=120)
    if not report.is_file():
        raise SystemExit(f"{label}: the demo wrote no report:\n{demo.stderr[-2000:]}")
    rep = json.loads(report.read_text())
    lat: dict[str, list] = {}
    for out, _ in procs:
        if out.is_file():
            for topic, values in json.loads(out.read_text()).items():
                lat.setdefault(topic, []).extend(values)
    row = {
        "case": label,
        "clients": clients,
        "cycles": rep["cycles"],
        "rate_hz": rep["rate_hz"],
        "deadline_misses": rep["deadline_misses"],
        "compute_median_us": rep.get("compute_median_us"),
        "compute_p99_us": rep.get("compute_p99_us"),
        "pointing_error_rms_deg": rep.get("pointing_error_rms_deg"),
        "pointing_error_max_deg": rep.get("pointing_error_max_deg"),
        "stale_cycles": rep.get("stale_cycles"),
        "compute_max_us": rep.get("compute_max_us"),
        "view_dropped": rep.get("view", {}).get("dropped"),
        "view_scheduling": rep.get("view", {}).get("scheduling"),
        "loadavg_1min_before": round(load[0], 2),
    }
    every = [v for vs in lat.values() for v in vs]
    if every:
        row["latency_p50_ms"] = float(np.percentile(every, 50))
        row["latency_p99_ms"] = float(np.percentile(every, 99))
        row["messages_received"] = len(every)
        row["latency_by_topic_ms"] = {
            t: {"p50": float(np.percentile(v, 50)), "p99": float(np.percentile(v, 99)), "n": len(v)}
            for t, v in sorted(lat.items())
        }
    return row


def _fmt(v, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="demo length per case, s (default 10)")
    ap.add_argument("--repeat", type=int, default=1, help="runs of every case, interleaved (default 1)")
    ap.add_argument(
        "--client-nice",
        type=int,
        default=0,
        metavar="N",
        help="run the client processes at nice N (default 0: competing for the CPUs like an app would)",
    )
    ap.add_argument("--out", default=str(RESULTS / "view.json"))
    ap.add_argument("--client", metavar="URL", help=argparse.SUPPRESS)
    ap.add_argument("--client-out", metavar="FILE", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.client:
        return client_main(args.client, args.client_out)
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if "model name" in line), "?")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeat):
            for label, clients in CASES:
                rows.append(run_case(label, clients, args.seconds, Path(tmp), args.client_nice))
                print(f"  done: {label}", file=sys.stderr, flush=True)
    head = (
        f"{'case':18s} {'cycles':>6s} {'misses':>6s} {'med µs':>7s} {'p99 µs':>7s} {'RMS °':>6s} "
        f"{'max °':>6s} {'drop':>5s} {'lat p50 ms':>10s} {'lat p99 ms':>10s} {'load':>5s}"
    )
    print(
        f"gimbalkit demo, {args.seconds:g} s per case, 200 Hz loop, "
        f"clients at nice {args.client_nice}; CPU: {cpu}"
    )
    print(head)
    for r in rows:
        print(
            f"{r['case']:18s} {r['cycles']:6d} {r['deadline_misses']:6d} "
            f"{_fmt(r['compute_median_us'], '7.0f')} {_fmt(r['compute_p99_us'], '7.0f')} "
            f"{_fmt(r['pointing_error_rms_deg'], '6.2f')} "
            f"{_fmt(r['pointing_error_max_deg'], '6.2f')} {_fmt(r['view_dropped'], '5d')} "
            f"{_fmt(r.get('latency_p50_ms'), '10.2f')} {_fmt(r.get('latency_p99_ms'), '10.2f')} "
            f"{r['loadavg_1min_before']:5.2f}"
        )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "benchmark": "view",
                "seconds": args.seconds,
                "repeat": args.repeat,
                "client_nice": args.client_nice,
                "cpu": cpu,
                "cpus": os.cpu_count(),
                "rows": rows,
            },
            indent=1,
        )
    )
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
