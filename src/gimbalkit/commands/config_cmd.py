"""``gimbalkit config check rig.toml``: check everything ``run`` would, without hardware.

Every key and value of the file (:func:`gimbalkit.config.parse_config`), both URIs through
the device registry (:func:`gimbalkit.devices.resolve`, as at open time: unknown keys,
bad values, chip addresses), and the devices built but not opened (servo pulse ranges,
joint limits against each servo's travel). Every problem is listed at once with its
dotted key; the summary echoes the values as written in the file (degrees).
"""

from __future__ import annotations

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
    c = csub.add_parser(
        "check",
        help="validate one or more rig.toml files (no hardware is touched)",
        description="Check every key, both device URIs (as opening them would), servo pulse "
        "ranges and joint limits against the servos' travel; list every problem at once. "
        "Exit 0 when all files are valid, 2 otherwise.",
    )
    c.add_argument("files", nargs="+", metavar="rig.toml")
    c.set_defaults(func=check)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


class OfflineBus:
    """An I2C bus stand-in for building devices without touching hardware: any transfer is
    an error (building a device must not talk to it; opening does)."""

    def __getattr__(self, name):
        raise RuntimeError(f"config check touched the I2C bus ({name}); building a device must not")


def offline_problems(cfg, where: str) -> list[str]:
    """Build (never open) the config's source and servo sink; the problems they report."""
    from gimbalkit.control.rig import build_sink
    from gimbalkit.devices import build
    from gimbalkit.errors import ConfigError

    problems = []
    source = None
    try:
        source = build(cfg.source, "source", bus=OfflineBus())
    except ConfigError as exc:
        problems.append(f"{where}: source.uri: {exc}")
    try:
        build_sink(cfg, source=source, bus=OfflineBus())
    except ConfigError as exc:
        problems.append(f"{where}: {exc}")
    return problems


def _as_written(data: dict, table: str) -> str:
    """A table's keys and values as the file writes them (user units), ``key = value, ...``."""
    node = data
    for part in table.split("."):
        node = node.get(part, {}) if isinstance(node, dict) else {}
    if not isinstance(node, dict) or not node:
        return "(defaults)"
    return ", ".join(f"{k} = {v!r}" for k, v in node.items() if not isinstance(v, dict))


def _summary(cfg, data: dict) -> list[str]:
    """What the rig will do, in the file's units (degrees as written, never radians)."""
    return [
        f"source      {cfg.source_uri} (stale after {cfg.stale_timeout * 1e3:g} ms)",
        f"filter      {cfg.filter_name} {cfg.filter_params or ''}".rstrip(),
        f"servos      {cfg.sink.describe()}, safe state {cfg.safe_state.value}",
        f"pan         {_as_written(data, 'kinematics.pan')}",
        f"tilt        {_as_written(data, 'kinematics.tilt')}",
        f"mode        {_as_written(data, 'mode')}",
        f"trajectory  {_as_written(data, 'trajectory')}",
        f"loop        {_as_written(data, 'loop')}",
    ]


def check(args) -> int:
    """Check each file; exit 0 if all are valid, 2 otherwise (each problem on its own line)."""
    import tomllib
    from pathlib import Path

    from gimbalkit.commands.failure import EXIT_USAGE
    from gimbalkit.config import ConfigError, ConfigProblems, load_config

    bad = 0
    for path in args.files:
        try:
            cfg = load_config(path)
            problems = offline_problems(cfg, path)
        except ConfigProblems as exc:
            problems = exc.problems
        except ConfigError as exc:
            problems = [str(exc)]
        if problems:
            bad += 1
            print(f"{path}: {len(problems)} problem{'s' if len(problems) > 1 else ''}", file=sys.stderr)
            for line in problems:
                print(f"  {line}", file=sys.stderr)
            continue
        data = tomllib.loads(Path(path).read_text())
        print(f"{path}: OK")
        for line in _summary(cfg, data):
            print(f"  {line}")
    return EXIT_USAGE if bad else 0
