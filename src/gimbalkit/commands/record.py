"""``gimbalkit record --source URI --out FILE.mcap``: record an IMU stream (and its estimate)."""

from __future__ import annotations

import sys
import time


def register(sub) -> None:
    """Add the ``record`` subcommand."""
    p = sub.add_parser(
        "record",
        help="record an IMU source to MCAP (or CSV)",
        description="Read samples from a source URI and write them to an MCAP "
        "log with ROS 2 message types (or CSV, by the file's "
        "suffix), with the filter's orientation estimate.",
    )
    p.add_argument(
        "--source",
        required=True,
        metavar="URI",
        help="e.g. serial:/dev/ttyUSB0?baud=1000000, i2c:1/mpu6050@0x68",
    )
    p.add_argument(
        "--out",
        required=True,
        metavar="FILE",
        help="output .mcap (ROS 2 types) or .csv (gimbalkit column layout)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="stop after S seconds (default: until Ctrl-C or the source ends)",
    )
    p.add_argument(
        "--filter",
        default=None,
        metavar="NAME",
        help="filter whose estimate is recorded (default: the flagship); 'none' records samples only",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    """Entry point of ``gimbalkit record``."""
    from pathlib import Path

    from gimbalkit import filters
    from gimbalkit.devices import open_source

    out = Path(args.out)
    if out.suffix.lower() not in (".mcap", ".csv"):
        print(f"gimbalkit record: --out {out}: the suffix must be .mcap or .csv", file=sys.stderr)
        return 2
    try:
        source = open_source(args.source)
    except ValueError as exc:
        print(f"gimbalkit record: --source: {exc}", file=sys.stderr)
        return 2
    name = args.filter or filters.DEFAULT
    with source:
        rate = source.info.rate_hz or 100.0
        try:
            filt = None if name == "none" else filters.create(name, rate)
        except ValueError as exc:
            print(f"gimbalkit record: --filter: {exc}", file=sys.stderr)
            return 2
        rec = None
        rows = []
        if out.suffix.lower() == ".mcap":
            from gimbalkit.logs.mcap_log import McapRecorder

            rec = McapRecorder(out, metadata={"source": args.source, "rate_hz": rate, "filter": name})
        n = 0
        t0 = time.monotonic()
        last_t = None
        ended = "duration"
        try:
            while args.duration is None or time.monotonic() - t0 < args.duration:
                try:
                    batch = source.read(timeout=0.2)
                except EOFError:
                    ended = "source ended"
                    break
                for s in batch:
                    dt = None if last_t is None or not 0 < s.t - last_t < 0.25 else s.t - last_t
                    last_t = s.t
                    q = None if filt is None else filt.update(s.gyr, s.acc, s.mag, dt)
                    if rec is not None:
                        rec.record_sample(s)
                        if q is not None:
                            rec.record_orientation(s.t, q)
                    else:
                        rows.append((s, None if q is None else tuple(q)))
                    n += 1
                if n and n % 200 < len(batch):
                    sys.stderr.write(
                        f"\r{n} samples, {time.monotonic() - t0:.1f} s, "
                        f"dropped {source.counters.dropped}, "
                        f"crc {source.counters.crc_errors}"
                    )
                    sys.stderr.flush()
        except KeyboardInterrupt:
            ended = "interrupted"
        finally:
            if rec is not None:
                rec.close()
            elif rows:
                _write_csv(out, rows, rate, args.source)
        sys.stderr.write("\n")
        print(
            f"recorded {n} samples to {out} ({ended}); dropped {source.counters.dropped}, "
            f"crc errors {source.counters.crc_errors}"
        )
    return 130 if ended == "interrupted" else 0


def _write_csv(path, rows, rate, source) -> None:
    import numpy as np

    from gimbalkit.logs.csv_log import write_csv

    t = np.array([s.t for s, _ in rows])
    gyr = np.array([s.gyr for s, _ in rows])
    acc = np.array([s.acc for s, _ in rows])
    mags = [s.mag for s, _ in rows]
    mag = None
    if any(m is not None for m in mags):
        mag = np.array([m if m is not None else (np.nan,) * 3 for m in mags])
    est = None
    if rows[0][1] is not None:
        est = np.array([q for _, q in rows])
    write_csv(path, t, gyr, acc, mag, est_quat=est, rate=rate, comment=f"gimbalkit record {source}")
