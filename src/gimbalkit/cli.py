"""The ``gimbalkit`` command.

Each subcommand lives in its own module under :mod:`gimbalkit.commands` and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a callable taking
the parsed arguments and returning an exit code. Modules import their heavy
dependencies inside ``func`` so that ``gimbalkit --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from gimbalkit import __version__

# One line per subcommand module; the order is the order in ``--help``.
COMMAND_MODULES: tuple[str, ...] = (
    "gimbalkit.commands.replay",
    "gimbalkit.commands.demo",
    "gimbalkit.commands.run",
    "gimbalkit.commands.record",
    "gimbalkit.commands.config_cmd",
    "gimbalkit.commands.log_cmd",
)


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level argument parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="gimbalkit",
        description="Quaternion orientation pipeline: IMU -> filter -> pan-tilt servos.",
    )
    parser.add_argument("--version", action="version", version=f"gimbalkit {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
