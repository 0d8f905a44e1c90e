"""``gimbalkit record --source URI --out FILE.mcap``: record an IMU stream (and its estimate).

A recording never lies by silence: a source that delivers no valid sample within
``--first-sample-timeout`` is an error that says what the port did deliver (bytes, bad
frames, which protocol they look like); a rate the device clamped is announced; an
existing output file is kept unless ``--force``.
"""

from __future__ import annotations

import sys
import time

#: Seconds to wait for the first valid sample before giving up (default).
FIRST_SAMPLE_TIMEOUT = 3.0


def register(sub) -> None:
    """Add the ``record`` subcommand."""
    from gimbalkit.commands.view_cmd import add_view_option

    p = sub.add_parser(
        "record",
        help="record an IMU source to MCAP (or CSV)",
        description="Read samples from a source URI and write them to an MCAP "
        "log with ROS 2 message types (or CSV, by the file's "
        "suffix), with the filter's orientation estimate. Exits 1 when no valid "
        "sample arrives, 130 on Ctrl-C (the samples so far are kept).",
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
        help="stop after S seconds, S > 0 (default: until Ctrl-C or the source ends)",
    )
    p.add_argument(
        "--filter",
        default=None,
        metavar="NAME",
        help="filter whose estimate is recorded (default: the flagship); 'none' records samples only",
    )
    p.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    add_view_option(p)
    p.add_argument(
        "--fsync",
        action="store_true",
        help="fsync the file at every flush (once a second), so the log survives a power "
        "loss up to the last second, not only a crash",
    )
    p.add_argument(
        "--rotate-s",
        type=float,
        default=None,
        metavar="S",
        help="MCAP: start a new file (NAME.0001.mcap, ...) every S seconds",
    )
    p.add_argument(
        "--rotate-mb",
        type=float,
        default=None,
        metavar="MB",
        help="MCAP: start a new file once the current one reaches MB megabytes (10^6 bytes)",
    )
    p.add_argument(
        "--first-sample-timeout",
        type=float,
        default=FIRST_SAMPLE_TIMEOUT,
        metavar="S",
        help=f"fail when no valid sample arrives within S seconds (default {FIRST_SAMPLE_TIMEOUT:g})",
    )
    p.set_defaults(func=run)


def check_output(path, force: bool, option: str = "--out"):
    """Refuse an output file whose folder does not exist, or that exists without ``force``.

    Parameters
    ----------
    path : str or os.PathLike
    force : bool
        Overwrite an existing file.
    option : str
        The option named in the message.

    Raises
    ------
    UsageError
        Naming the option and the file.
    """
    from pathlib import Path

    from gimbalkit.commands.failure import UsageError

    path = Path(path)
    folder = path.parent
    if not folder.is_dir():
        raise UsageError(f"{option} {path}: the folder {folder} does not exist (create it first)")
    if path.exists() and not force:
        raise UsageError(f"{option} {path}: the file exists; add --force to overwrite it")
    return path


def _silent_source_error(uri: str, spec, source, waited: float):
    """A DeviceError saying that ``source`` gave no valid sample, and what it did see."""
    from gimbalkit.commands.stream_probe import NAMES, SCHEMES, probe
    from gimbalkit.errors import DeviceError

    seen = []
    c = source.counters if source is not None else None
    if c is not None and (c.crc_errors or c.dropped or c.bus_errors):
        seen.append(f"{c.crc_errors} bad frames, {c.bus_errors} bus errors")
    port = spec.kwargs.get("port")
    fix = ""
    if spec.scheme in SCHEMES.values() and port:
        try:
            guess = probe(port, int(spec.kwargs.get("baud") or 115200))
        except OSError as exc:
            seen.append(f"the port could not be read again ({exc})")
        else:
            seen.append(guess.describe())
            p = guess.protocol
            if p is not None and SCHEMES[p] != spec.scheme:
                fix = f"the device speaks {NAMES[p]}: use {SCHEMES[p]}:{port}"
    err = DeviceError(
        f"--source {uri}: no valid sample within {waited:g} s" + (f"; {'; '.join(seen)}" if seen else "")
    )
    err.fix = fix or "check that the URI's scheme matches the device and its baud rate"  # type: ignore[attr-defined]
    return err


def run(args) -> int:
    """Entry point of ``gimbalkit record``."""
    from gimbalkit import filters
    from gimbalkit.commands.failure import EXIT_INTERRUPTED, UsageError
    from gimbalkit.commands.view_cmd import open_view
    from gimbalkit.devices import build, resolve
    from gimbalkit.errors import DeviceError

    if args.duration is not None and not args.duration > 0:
        raise UsageError(f"--duration {args.duration:g}: must be > 0 s (leave it out to record until Ctrl-C)")
    if not args.first_sample_timeout > 0:
        raise UsageError(f"--first-sample-timeout {args.first_sample_timeout:g}: must be > 0 s")
    out = check_output(args.out, args.force)
    if out.suffix.lower() not in (".mcap", ".csv"):
        raise UsageError(f"--out {out}: the suffix must be .mcap or .csv")
    for option, value in (("--rotate-s", args.rotate_s), ("--rotate-mb", args.rotate_mb)):
        if value is None:
            continue
        if not value > 0:
            raise UsageError(f"{option} {value:g}: must be > 0")
        if out.suffix.lower() != ".mcap":
            raise UsageError(f"{option}: rotation applies to MCAP logs only (--out {out})")
    name = args.filter or filters.DEFAULT
    if name != "none" and name not in filters.names():
        raise UsageError(f"--filter {name!r}: allowed: none, {', '.join(filters.names())}")
    spec = resolve(args.source, "source")
    source = build(spec, "source")
    try:
        source.open()
    except DeviceError as exc:
        if "no INFO frame" in str(exc):
            raise _silent_source_error(args.source, spec, None, getattr(source, "info_timeout", 0)) from exc
        raise
    with source, open_view(args, log_path=out) as view:  # --view: the samples and estimate, live
        return _record(
            args, out, name, spec, source, EXIT_INTERRUPTED, None if view is None else view.sample_feed()
        )


def _record(args, out, name, spec, source, exit_interrupted: int, view_feed=None) -> int:
    from gimbalkit import filters

    rate = source.info.rate_hz or 100.0
    requested = getattr(source, "rate_hz", None)
    if requested and source.info.rate_hz and abs(float(requested) - source.info.rate_hz) > 0.5:
        print(
            f"gimbalkit record: note: asked for rate={requested:g} Hz, the device runs at "
            f"{source.info.rate_hz:g} Hz (its limit); recording at {source.info.rate_hz:g} Hz",
            file=sys.stderr,
        )
    filt = None if name == "none" else filters.create(name, rate)
    rec = None
    n = 0
    t0 = time.monotonic()
    last_t = None
    ended = "duration"
    print(f"recording {args.source} at {rate:g} Hz to {out} (Ctrl-C stops)", file=sys.stderr, flush=True)
    try:
        try:
            while args.duration is None or time.monotonic() - t0 < args.duration:
                if n == 0 and time.monotonic() - t0 > args.first_sample_timeout:
                    raise _silent_source_error(args.source, spec, source, args.first_sample_timeout)
                try:
                    batch = source.read(timeout=0.2)
                except EOFError:
                    ended = "source ended"
                    break
                for s in batch:
                    dt: float | None = None if last_t is None or not 0 < s.t - last_t < 0.25 else s.t - last_t
                    last_t = s.t
                    q = None if filt is None else filt.update(s.gyr, s.acc, s.mag, dt)
                    if rec is None:
                        rec = _recorder(args, out, rate, name, source.info.ranges)
                    if out.suffix.lower() == ".mcap":
                        rec.record_sample(s)
                        if q is not None:
                            rec.record_orientation(
                                s.t, q, filt.covariance if filt is not None and filt.has_covariance else None
                            )
                    else:
                        rec.record_sample(s, None if q is None else tuple(q))
                    if view_feed is not None:
                        view_feed(s, q, filt)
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
        if n == 0 and ended == "source ended":
            raise _silent_source_error(args.source, spec, source, time.monotonic() - t0)
    finally:
        if rec is not None:
            rec.close()
    sys.stderr.write("\n")
    print(
        f"recorded {n} samples to {out} ({ended}, {time.monotonic() - t0:.1f} s); dropped "
        f"{source.counters.dropped}, crc errors {source.counters.crc_errors}"
    )
    return exit_interrupted if ended == "interrupted" else 0


def _recorder(args, out, rate: float, filter_name: str, ranges: dict | None):
    """The streaming recorder for ``out``: MCAP or CSV by its suffix, created with the
    first sample (so a source that never delivers leaves no file).

    Parameters
    ----------
    args : argparse.Namespace
        ``record``'s arguments (source, fsync, rotation).
    out : Path
        Output file.
    rate : float
        The source's rate, Hz.
    filter_name : str
        The filter whose estimate is recorded, or ``"none"``.
    ranges : dict or None
        The sensor's full-scale ranges (``{"gyr": rad/s, "acc": m/s²}``), recorded for
        the saturation check of a replay.

    Returns
    -------
    McapRecorder or CsvRecorder
    """
    ranges = {k: float(v) for k, v in (ranges or {}).items() if k in ("gyr", "acc") and v}
    if out.suffix.lower() == ".mcap":
        from gimbalkit.logs.mcap_log import McapRecorder

        meta = {"source": args.source, "rate_hz": rate, "filter": filter_name}
        meta.update({f"{k}_range": f"{v:.17g}" for k, v in ranges.items()})
        rotate_bytes = None if args.rotate_mb is None else int(args.rotate_mb * 1e6)
        return McapRecorder(
            out, metadata=meta, rotate_s=args.rotate_s, rotate_bytes=rotate_bytes, fsync=args.fsync
        )
    from gimbalkit.logs.csv_log import CsvRecorder

    return CsvRecorder(
        out,
        rate=rate,
        comment=f"gimbalkit record {args.source}",
        mag=True,
        estimates=filter_name != "none",
        ranges=ranges,
        fsync=args.fsync,
    )
