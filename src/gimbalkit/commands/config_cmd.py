"""``gimbalkit config check rig.toml``: validate a rig config without touching hardware."""

from __future__ import annotations

import math
import sys


def register(sub) -> None:
    """Add the ``config`` subcommand (``config check FILE...``)."""
    p = sub.add_parser(
        "config",
        help="check a rig config",
        description="Validate rig.toml files: every key, value and URI, with "
        "errors naming the dotted key and the allowed values.",
    )
    csub = p.add_subparsers(dest="config_command", metavar="ACTION")
    c = csub.add_parser("check", help="validate one or more rig.toml files")
    c.add_argument("files", nargs="+", metavar="rig.toml")
    c.set_defaults(func=check)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _summary(cfg) -> list[str]:
    d = math.degrees
    return [
        f"source   {cfg.source_uri} (stale after {cfg.stale_timeout * 1e3:g} ms)",
        f"filter   {cfg.filter_name} {cfg.filter_params or ''}".rstrip(),
        f"servos   {cfg.sink.describe()} safe state {cfg.safe_state.value}",
        f"pan      {d(cfg.pan.lower):g}..{d(cfg.pan.upper):g}° offset {d(cfg.pan.zero_offset):g}° "
        f"direction {cfg.pan.direction:+d}",
        f"tilt     {d(cfg.tilt.lower):g}..{d(cfg.tilt.upper):g}° offset "
        f"{d(cfg.tilt.zero_offset):g}° direction {cfg.tilt.direction:+d}",
        f"mode     {cfg.mode} {cfg.mode_params}",
        f"motion   max {d(cfg.max_rate):g}°/s, {d(cfg.max_accel):g}°/s²; loop {cfg.rate_hz:g} Hz",
    ]


def check(args) -> int:
    """Validate each file; exit 0 if all are valid, 1 otherwise."""
    from gimbalkit.config import ConfigError, load_config

    bad = 0
    for path in args.files:
        try:
            cfg = load_config(path)  # parses both URIs by the device registry
            cfg.rig_model()
            if cfg.sink.scheme == "dynamixel":
                # Builds the driver objects (no port is opened) so its own checks run.
                from gimbalkit.control.rig import build_sink

                build_sink(cfg)
        except (ConfigError, ValueError) as exc:
            bad += 1
            print(f"{exc}", file=sys.stderr)
            continue
        print(f"{path}: OK")
        for line in _summary(cfg):
            print(f"  {line}")
    return 1 if bad else 0
