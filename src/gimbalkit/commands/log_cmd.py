"""``gimbalkit log info FILE`` and ``gimbalkit log repair IN OUT``: inspect and mend MCAP logs.

``info`` streams the file, so it also describes a recording that was cut off (kill -9,
power loss): topics with message counts, the time span, the recorder's metadata, and
whether the file is complete (indexed, with a footer). ``repair`` rebuilds a complete,
indexed file from a cut one (:func:`gimbalkit.logs.mcap_repair.repair`) that seeking
readers and ``rosbags`` open.
"""

from __future__ import annotations

import sys


def register(sub) -> None:
    """Add the ``log`` subcommand (``log info FILE``, ``log repair IN OUT``)."""
    p = sub.add_parser(
        "log",
        help="inspect or repair an MCAP log",
        description="Describe an MCAP log (also one cut off mid-write) or rebuild a complete, "
        "indexed file from a cut one.",
    )
    lsub = p.add_subparsers(dest="log_command", metavar="ACTION")
    i = lsub.add_parser("info", help="topics, message counts, time span and completeness of a log")
    i.add_argument("file", metavar="FILE.mcap")
    i.set_defaults(func=info)
    r = lsub.add_parser("repair", help="rebuild a complete, indexed MCAP file from a cut one")
    r.add_argument("input", metavar="IN.mcap")
    r.add_argument("output", metavar="OUT.mcap")
    r.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    r.set_defaults(func=repair)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def _describe(info, out) -> None:
    out.write(f"{info.path}\n")
    out.write(f"  complete   {'yes (indexed, footer present)' if info.complete else 'no: cut off'}\n")
    if info.problem:
        out.write(f"  stopped at {info.problem}\n")
    out.write(f"  profile    {info.profile or '-'} ({info.library or 'unknown library'})\n")
    out.write(f"  messages   {info.total_messages} over {info.duration_s:.3f} s\n")
    for topic, n in sorted(info.messages.items()):
        out.write(f"    {topic:24s} {n:9d}  {info.schemas.get(topic, '')}\n")
    for name, values in info.metadata.items():
        out.write(f"  metadata   {name}: {', '.join(f'{k}={v}' for k, v in sorted(values.items()))}\n")


def info(args) -> int:
    """Print what the file holds; exit 0 if complete, 1 if cut off, 2 if unreadable."""
    from gimbalkit.errors import GimbalkitError
    from gimbalkit.logs.mcap_repair import mcap_info

    try:
        result = mcap_info(args.file)
    except GimbalkitError as exc:
        print(f"log info: {exc}", file=sys.stderr)
        return 2
    _describe(result, sys.stdout)
    return 0 if result.complete else 1


def repair(args) -> int:
    """Write the repaired file; exit 0 on success, 2 on an error."""
    from pathlib import Path

    from gimbalkit.errors import GimbalkitError
    from gimbalkit.logs.mcap_repair import repair as repair_file

    if Path(args.output).exists() and not args.force:
        print(f"log repair: {args.output} exists (use --force to overwrite it)", file=sys.stderr)
        return 2
    try:
        result = repair_file(args.input, args.output)
    except GimbalkitError as exc:
        print(f"log repair: {exc}", file=sys.stderr)
        return 2
    print(f"repaired {args.input} -> {args.output}: {result.total_messages} messages kept")
    if result.problem:
        print(f"  the input stopped at: {result.problem}")
    return 0
