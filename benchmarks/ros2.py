"""ROS 2 publishing: end-to-end latency and loss, against plain Zenoh of the same payload.

For each rate (200 Hz and 1 kHz by default) and SECONDS, the main process runs a Zenoh
router on 127.0.0.1 (a free port; it stands in for ``rmw_zenohd``) and publishes paced
IMU samples two ways, one after the other:

* ``publish``    each sample through :class:`gimbalkit.ros2.topics.SamplePublisher` inline,
                 as ``gimbalkit publish`` does (CDR encoding of ``sensor_msgs/Imu``, the
                 rmw_zenoh attachment, the put), timed from the sample's arrival (just
                 before ``publish``);
* ``rig``        the same through an :class:`~gimbalkit.ros2.topics.Outbox` thread, as a
                 rig run publishes (off the control loop's thread);
* ``floor``      a plain ``zenoh`` ``put`` (same reliability and congestion control) of the same
                 CDR bytes and a 33-byte attachment
                 encoded beforehand, timed just before ``put``.

A subscriber in a separate process (a plain Zenoh client session of the router) stamps
each message on arrival; both clocks are this host's ``time.time_ns``. Latency = delivery
- arrival; loss = sent - received (matched by sequence number). The table prints p50, p99
and max latency (µs) and the loss; the target is p99 within 2 ms of the floor and no loss.

Usage (from the repository root)::

    .venv/bin/python benchmarks/ros2.py                   # 200 and 1000 Hz, 5 s each
    .venv/bin/python benchmarks/ros2.py --rates 1000 --seconds 10

Writes ``benchmarks/results/ros2.json``.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import platform
import socket
import struct
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
OUT = REPO / "benchmarks" / "results" / "ros2.json"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _subscriber(endpoint: str, key: str, ready, stop, out) -> None:
    """Child process: stamp every message on arrival, send (seq, ns) back at the end."""
    import zenoh

    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"client"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("connect/endpoints", json.dumps([endpoint]))
    session = zenoh.open(cfg)
    got: list = []

    def on_sample(sample) -> None:
        now = time.time_ns()
        got.append((struct.unpack_from("<q", sample.attachment.to_bytes(), 0)[0], now))

    sub = session.declare_subscriber(key, on_sample)
    ready.set()
    stop.wait()
    time.sleep(0.5)  # the last messages in flight
    sub.undeclare()
    session.close()
    out.put(got)


def _paced(n: int, rate: float, send) -> dict:
    """Call ``send(i)`` at ``rate`` Hz; returns seq -> arrival ns."""
    t0 = time.monotonic()
    sent = {}
    for i in range(n):
        delay = t0 + i / rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        sent[i + 1] = send(i)
    return sent


def _stats(sent: dict, got: list) -> dict:
    recv = {seq: ns for seq, ns in got if seq in sent}
    lat = np.array([recv[s] - sent[s] for s in recv], dtype=np.float64) / 1e3
    return {
        "sent": len(sent),
        "received": len(recv),
        "lost": len(sent) - len(recv),
        "p50_us": float(np.percentile(lat, 50)) if lat.size else None,
        "p99_us": float(np.percentile(lat, 99)) if lat.size else None,
        "max_us": float(lat.max()) if lat.size else None,
    }


def run_case(rate: float, seconds: float, kind: str) -> dict:
    """One rate and method: router, publisher here, subscriber in another process."""
    from gimbalkit.devices.sample import Sample
    from gimbalkit.ros2 import cdr, graph
    from gimbalkit.ros2.node import Node, SessionSettings, import_zenoh, router_session
    from gimbalkit.ros2.topics import Outbox, SamplePublisher

    zenoh = import_zenoh()
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    router = router_session([endpoint])
    ctx = mp.get_context("spawn")
    ready, stop, out = ctx.Event(), ctx.Event(), ctx.Queue()
    key = graph.data_key(0, "/gimbal/imu/data_raw", graph.IMU)
    child = ctx.Process(target=_subscriber, args=(endpoint, key, ready, stop, out), daemon=True)
    child.start()
    try:
        if not ready.wait(30):
            raise RuntimeError("subscriber did not start")
        settings = SessionSettings(connect=(endpoint,), listen=("tcp/127.0.0.1:0",))
        n = int(rate * seconds)
        rng = np.random.default_rng(1)
        gyr, acc = rng.normal(size=(n, 3)), rng.normal(size=(n, 3))
        t0 = time.monotonic()
        with Node("bench", settings) as node:
            time.sleep(1.0)  # routes settle (the same wait for both methods)
            if kind in ("publish", "rig"):
                # "rig": as a rig run publishes, off the loop's thread; "publish": inline, as
                # gimbalkit publish does
                outbox = Outbox() if kind == "rig" else None
                pub = SamplePublisher(node, outbox=outbox)
                time.sleep(0.5)
                samples = [Sample(t0 + i / rate, gyr[i], acc[i]) for i in range(n)]

                def send(i):
                    now = time.time_ns()
                    pub.publish(samples[i])
                    return now

            else:
                # the QoS the gimbalkit publisher declares (reliable, drop on congestion)
                zpub = node.session.declare_publisher(
                    key,
                    congestion_control=zenoh.CongestionControl.DROP,
                    reliability=zenoh.Reliability.RELIABLE,
                )
                time.sleep(0.5)
                payloads = [
                    cdr.encode_imu(
                        cdr.Imu(
                            0,
                            "imu_link",
                            (0, 0, 0, 1),
                            cdr.UNKNOWN_COVARIANCE,
                            tuple(gyr[i]),
                            cdr.ZERO_COVARIANCE,
                            tuple(acc[i]),
                            cdr.ZERO_COVARIANCE,
                        )
                    )
                    for i in range(n)
                ]
                atts = [graph.attachment(i + 1, 0, bytes(16)) for i in range(n)]

                def send(i):
                    now = time.time_ns()
                    zpub.put(payloads[i], attachment=atts[i])
                    return now

            sent = _paced(n, rate, send)
            if kind == "rig":
                outbox.close()
            stop.set()
            got = out.get(timeout=60)
    finally:
        stop.set()
        child.join(timeout=10)
        router.close()
    return _stats(sent, got)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rates", type=float, nargs="+", default=[200.0, 1000.0], help="Hz")
    p.add_argument("--seconds", type=float, default=5.0, help="per case")
    args = p.parse_args(argv)
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if "model name" in line), "?")
    results: dict = {"cpu": cpu, "python": platform.python_version(), "seconds": args.seconds, "cases": {}}
    print(f"CPU: {cpu}")
    print(f"load average {open('/proc/loadavg').read().split()[0]}")
    print(f"{'rate':>6} {'method':>10} {'sent':>7} {'lost':>5} {'p50 µs':>8} {'p99 µs':>8} {'max µs':>9}")
    for rate in args.rates:
        for kind in ("floor", "publish", "rig"):
            r = run_case(rate, args.seconds, kind)
            results["cases"][f"{rate:g}Hz/{kind}"] = r
            print(
                f"{rate:6g} {kind:>10} {r['sent']:7d} {r['lost']:5d} {r['p50_us']:8.0f} {r['p99_us']:8.0f} "
                f"{r['max_us']:9.0f}"
            )
        f = results["cases"][f"{rate:g}Hz/floor"]
        for kind in ("publish", "rig"):
            g = results["cases"][f"{rate:g}Hz/{kind}"]
            over = g["p99_us"] - f["p99_us"]
            ok = over <= 2000 and g["lost"] == 0
            results["cases"][f"{rate:g}Hz/{kind}/verdict"] = {"p99_over_floor_us": over, "target_met": ok}
            print(
                f"{rate:6g} {kind:>10}: p99 over the floor {over:+.0f} µs, loss {g['lost']}: "
                f"target {'met' if ok else 'MISSED'}"
            )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(results, indent=2))
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
