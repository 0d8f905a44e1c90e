"""``gimbalkit run --config rig.toml``: drive a real rig (IMU → filter → servos) at a fixed rate."""

from __future__ import annotations

import json
import sys


def register(sub) -> None:
    """Add the ``run`` subcommand."""
    p = sub.add_parser("run", help="drive a pan-tilt rig from its config (real hardware)",
                       description="Open the IMU source and servo sink named in rig.toml and "
                                   "run the control loop until Ctrl-C (or --duration). The "
                                   "servos are left in the configured safe state.")
    p.add_argument("--config", required=True, metavar="rig.toml", help="rig config file")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help="stop after S seconds (default: run until Ctrl-C)")
    p.add_argument("--log", metavar="FILE.mcap", help="record to MCAP (overrides log.path)")
    p.add_argument("--report", metavar="FILE.json", help="write the run's figures as JSON")
    p.add_argument("--no-live", action="store_true", help="one status line per line")
    p.add_argument("--realtime", action="store_true",
                   help="run the loop thread at SCHED_FIFO priority (needs privileges)")
    p.add_argument("--cpu", type=int, default=None, metavar="N",
                   help="pin the loop thread to CPU N")
    p.set_defaults(func=run)


def run(args) -> int:
    """Entry point of ``gimbalkit run``."""
    from gimbalkit.config import ConfigError, load_config
    from gimbalkit.control.loop import LoopSettings
    from gimbalkit.control.session import StatusPrinter, build_sink, make_loop
    from gimbalkit.devices.source import open_source

    try:
        cfg = load_config(args.config)
    except ConfigError as exc:
        print(f"gimbalkit run: {exc}", file=sys.stderr)
        return 2
    if args.duration is not None and not args.duration > 0:
        print(f"gimbalkit run: --duration must be > 0 s, got {args.duration}", file=sys.stderr)
        return 2
    source = sink = recorder = None
    printer = StatusPrinter(live=not args.no_live)
    try:
        try:
            source = open_source(cfg.source_uri)
        except ValueError as exc:
            print(f"gimbalkit run: {args.config}: source.uri: {exc}", file=sys.stderr)
            return 2
        source.open()
        try:
            sink = build_sink(cfg, source)
        except ConfigError as exc:
            print(f"gimbalkit run: {args.config}: {exc}", file=sys.stderr)
            return 2
        sink.open()
        log_path = args.log or cfg.log_path
        if log_path:
            from gimbalkit.logs.mcap_log import McapRecorder
            recorder = McapRecorder(log_path, metadata={
                "source": cfg.source_uri, "filter": cfg.filter_name,
                "rate_hz": source.info.rate_hz, "config": args.config})
        settings = LoopSettings(rate_hz=cfg.rate_hz, stale_timeout=cfg.stale_timeout,
                                status_every=cfg.status_every, realtime=args.realtime,
                                cpu=args.cpu)
        loop = make_loop(cfg, source, sink, recorder=recorder, status=printer,
                         settings=settings)
        loop.run(duration=args.duration)
        printer.finish()
        report = loop.report()
        for key in ("cycles", "rate_hz", "deadline_misses", "servo_errors", "imu_dropped",
                    "stale_events", "ik_clamped_cycles", "compute_median_us", "compute_p99_us",
                    "end_reason", "safe_state_ok"):
            print(f"  {key:20s} {report[key]}")
        if args.report:
            with open(args.report, "w") as fh:
                json.dump(report, fh, indent=2)
        if report["end_reason"] == "interrupted":
            return 130
        return 0 if report["safe_state_ok"] and report["end_reason"] != "servo failure" else 1
    finally:
        close_rig(printer, recorder, sink, source, "gimbalkit run: closing the servos")


def close_rig(printer, recorder, sink, source, sink_error: str) -> None:
    """Shut a rig session down: status line, then recorder, servos, IMU source.

    The recorder is closed first so the log keeps everything up to the end; a servo sink
    that fails to close (its safe state not confirmed) is reported on stderr rather than
    raised, so the IMU source is still released.

    Parameters
    ----------
    printer : StatusPrinter
        Live status line to end.
    recorder, sink, source : object or None
        What was opened so far (None: not opened).
    sink_error : str
        Prefix of the stderr line naming a sink close failure, e.g.
        ``"gimbalkit run: closing the servos"``.
    """
    printer.finish()
    if recorder is not None:
        recorder.close()
    if sink is not None:
        try:
            sink.close()
        except Exception as exc:
            print(f"{sink_error}: {exc}", file=sys.stderr)
    if source is not None:
        source.close()
