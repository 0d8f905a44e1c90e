"""Command line of the simulated twins: ``python -m gimbalsim SUBCOMMAND ...``.

Every subcommand opens a pseudo-terminal (or similar endpoint), prints its path as the
FIRST line of stdout (flushed, so a parent process can read it), then serves until
SIGTERM or SIGINT, on which it exits cleanly with status 0.

Adding a simulator: write ``add_arguments(parser)`` and ``run(args) -> int`` in its
module and add one row to :data:`SUBCOMMANDS` below. The modules are imported when the
parser is built (to collect their options), never by ``import gimbalsim``.
"""

from __future__ import annotations

import argparse
import importlib
import sys

#: name -> (module, one-line help). The module provides ``add_arguments(parser)`` and
#: ``run(args) -> int``. Add new simulators as new rows (one line each).
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "serial-imu": ("gimbalsim.serial_imu", "firmware bridge board (or WitMotion IMU) on a pty"),
    "dynamixel": ("gimbalsim.dynamixel_sim", "Dynamixel servo bus (Protocol 2.0 or 1.0) on a pty"),
}


def build_parser() -> argparse.ArgumentParser:
    """The argparse parser with one subparser per row of :data:`SUBCOMMANDS`."""
    parser = argparse.ArgumentParser(
        prog="python -m gimbalsim",
        description="Simulated twins of gimbalkit's hardware; each prints its port path "
        "as the first line of stdout and serves until terminated.",
    )
    sub = parser.add_subparsers(dest="command", metavar="SUBCOMMAND", required=True)
    for name, (module, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        importlib.import_module(module).add_arguments(p)
        p.set_defaults(_module=module)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the chosen simulator; returns the process exit status."""
    args = build_parser().parse_args(argv)
    return int(importlib.import_module(args._module).run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
