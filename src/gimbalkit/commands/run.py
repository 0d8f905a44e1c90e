"""``gimbalkit run --config rig.toml``: drive a real rig (IMU → filter → servos) at a fixed rate."""

from __future__ import annotations

import json
import sys


def register(sub) -> None:
    """Add the ``run`` subcommand."""
    import argparse

    from gimbalkit.commands.view_cmd import add_view_option
    from gimbalkit.control.status import LEGEND

    p = sub.add_parser(
        "run",
        epilog=LEGEND,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        help="drive a pan-tilt rig from its config (real hardware)",
        description="Open the IMU source and servo sink named in rig.toml and "
        "run the control loop until Ctrl-C (or --duration). The "
        "servos are left in the configured safe state.",
    )
    p.add_argument("--config", required=True, metavar="rig.toml", help="rig config file")
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="stop after S seconds (default: run until Ctrl-C)",
    )
    p.add_argument("--log", metavar="FILE.mcap", help="record to MCAP (overrides log.path)")
    p.add_argument("--force", action="store_true", help="overwrite the log file if it exists")
    p.add_argument("--report", metavar="FILE.json", help="write the run's figures as JSON")
    p.add_argument("--no-live", action="store_true", help="one status line per line")
    p.add_argument(
        "--realtime",
        action="store_true",
        help="run the loop thread at SCHED_FIFO priority (needs privileges)",
    )
    p.add_argument("--cpu", type=int, default=None, metavar="N", help="pin the loop thread to CPU N")
    add_view_option(p)
    p.add_argument(
        "--manual",
        metavar="INPUT",
        default=None,
        help="manual input: keyboard (this terminal) or gamepad[:/dev/input/eventN] "
        "(evdev; pip install 'gimbalkit[gamepad]'); overrides [manual] input",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    """Entry point of ``gimbalkit run``."""
    from gimbalkit.commands.config_cmd import offline_problems
    from gimbalkit.commands.failure import UsageError
    from gimbalkit.commands.record import check_output
    from gimbalkit.commands.view_cmd import attach_view, open_view
    from gimbalkit.config import ConfigError, ConfigProblems, load_config, manual_input
    from gimbalkit.control.loop import LoopSettings
    from gimbalkit.control.manual_input.session import open_manual_input
    from gimbalkit.control.rig import Rig
    from gimbalkit.control.status import StatusPrinter
    from gimbalkit.ros2.rig import rig_on_graph

    cfg = load_config(args.config)
    # The devices are built (not opened) first, so a config mistake is named before any
    # hardware is touched, as `gimbalkit config check` names it.
    problems = offline_problems(cfg, args.config)
    if problems:
        raise ConfigProblems(problems)
    if args.duration is not None and not args.duration > 0:
        raise UsageError(f"--duration {args.duration:g}: must be > 0 s (leave it out to run until Ctrl-C)")
    if args.log:
        check_output(args.log, args.force, "--log")
    elif cfg.log_path:
        check_output(cfg.log_path, args.force, f"{args.config}: log.path")
    if args.report:
        check_output(args.report, True, "--report")
    manual, manual_where = (args.manual, "--manual") if args.manual else (cfg.manual.input, "manual.input")
    if manual is not None:
        manual_input(manual, manual_where)  # named before any hardware is touched
    printer = StatusPrinter(live=not args.no_live)
    rig = Rig.from_config(cfg, log_path=args.log, metadata={"config": args.config})
    try:
        with (
            # --manual (None when off): opened first, so a missing gamepad is named before
            # the hardware is touched; closed (the terminal restored) after the servos are safe.
            open_manual_input(manual, cfg.manual, manual_where) as pilot,
            rig,
            # --view: the live view taps the rig's own source (raw and calibrated samples)
            open_view(
                args,
                rig=cfg.rig_model(),
                log_path=rig.log_path,
                calibration=getattr(rig.source, "calibration", None),
            ) as view,
            attach_view(view, rig) as view_observers,
            rig_on_graph(rig) as ros2_observers,  # [ros2] in rig.toml; none when off
        ):
            settings = LoopSettings(
                rate_hz=cfg.rate_hz,
                stale_timeout=cfg.stale_timeout,
                status_every=cfg.status_every,
                realtime=args.realtime,
                cpu=args.cpu,
            )
            observers = list(ros2_observers) + list(view_observers) + ([pilot] if pilot is not None else [])
            report = rig.run(duration=args.duration, status=printer, settings=settings, observers=observers)
            printer.finish()
            if pilot is not None:
                report["manual"] = pilot.summary()
    except ConfigError as exc:
        raise ConfigError(f"{args.config}: {exc}") from None
    finally:
        printer.finish()
        for problem in rig.close_errors:
            print(f"gimbalkit run: closing the {problem}", file=sys.stderr)
    for key in (
        "cycles",
        "rate_hz",
        "deadline_misses",
        "servo_errors",
        "imu_dropped",
        "stale_events",
        "ik_clamped_cycles",
        "compute_median_us",
        "compute_p99_us",
        "end_reason",
        "safe_state_ok",
    ):
        print(f"  {key:20s} {report[key]}")
    if "manual" in report:
        m = report["manual"]
        print(f"  {'manual':20s} {m['input']}: {m['state']}, dead-man trips {m['deadman_trips']}")
    if args.report:
        with open(args.report, "w") as fh:
            json.dump(report, fh, indent=2)
    if report["end_reason"] == "interrupted":
        return 130
    return 0 if report["safe_state_ok"] and report["end_reason"] != "servo failure" else 1
