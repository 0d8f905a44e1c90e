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
import traceback

from gimbalkit import __version__

# One line per subcommand module; the order is the order in ``--help``.
COMMAND_MODULES: tuple[str, ...] = (
    "gimbalkit.commands.replay",
    "gimbalkit.commands.demo",
    "gimbalkit.commands.tune",
    "gimbalkit.commands.run",
    "gimbalkit.commands.record",
    "gimbalkit.commands.publish",
    "gimbalkit.commands.config_cmd",
    "gimbalkit.commands.calibrate",
    "gimbalkit.commands.log_cmd",
    "gimbalkit.commands.view_cmd",
)


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level argument parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="gimbalkit",
        description="Quaternion orientation pipeline: IMU -> filter -> pan-tilt servos.",
    )
    parser.add_argument("--version", action="version", version=f"gimbalkit {__version__}")
    parser.add_argument(
        "--debug",
        action="store_true",
        help="show the traceback of a failure (accepted anywhere on the command line)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the process exit code.

    A library error (:class:`~gimbalkit.errors.GimbalkitError`) or a refused device or
    file (OSError) prints one or two lines (what and where, then the likely fix) and
    exits 2 for bad usage or config, 1 at run time; ``--debug`` adds the traceback.
    Anything else is a bug and keeps its traceback. Ctrl-C exits 130.
    """
    from gimbalkit.commands.failure import EXIT_INTERRUPTED, describe

    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    parser = build_parser()
    args = parser.parse_args(argv)
    args.debug = debug
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    command = f"gimbalkit {args.command}"
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"{command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:
        failure = describe(exc)
        if failure is None:
            raise
        if debug:
            traceback.print_exc()
        for line in failure.lines(command):
            print(line, file=sys.stderr)
        return failure.code
