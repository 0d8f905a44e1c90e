"""``gimbalkit view``: the live view's layout and channels; ``--view`` for the other commands.

``gimbalkit view --layout PATH`` writes the Foxglove layout shipped with gimbalkit;
``gimbalkit view --channels`` lists the channels. :func:`add_view_option` and
:func:`open_view` are the one ``--view [HOST:PORT]`` option and its start-up that
``demo``, ``run``, ``record`` and ``replay`` share.
"""

from __future__ import annotations

import contextlib
import sys


def register(sub) -> None:
    """Add the ``view`` subcommand."""
    p = sub.add_parser(
        "view",
        help="write the Foxglove layout of the live view, list its channels",
        description="The live view itself is started with --view [HOST:PORT] on demo, run, "
        "record and replay (default 127.0.0.1:8765); in Foxglove open a 'Foxglove WebSocket' "
        "connection to ws://HOST:PORT and import the layout this command writes.",
    )
    p.add_argument(
        "--layout", metavar="PATH", help="write the Foxglove layout (JSON) to PATH (a file or folder)"
    )
    p.add_argument(
        "--channels", action="store_true", help="print the channels: topic, schema, encoding, rate"
    )
    p.set_defaults(func=run)


def add_view_option(p) -> None:
    """Add ``--view [HOST:PORT]`` to a subcommand's parser."""
    p.add_argument(
        "--view",
        nargs="?",
        const="",
        default=None,
        metavar="HOST:PORT",
        help="serve a live Foxglove view (default 127.0.0.1:8765; other hosts only when given); "
        "with --log also FILE.view.mcap of the same channels",
    )


@contextlib.contextmanager
def open_view(args, *, rig=None, log_path=None, truth: bool = False, calibration=None, stamps=None):
    """The :class:`~gimbalkit.view.session.ViewSession` ``args.view`` asks for, or None.

    Parameters
    ----------
    args : argparse.Namespace
        With ``view`` (None: no view).
    rig : RigModel, optional
    log_path : str, optional
        The command's log; the view's MCAP goes beside it (``.view.mcap``).
    truth : bool
        The demo's truth channels.
    calibration : CalibrationFile, optional
    stamps : StampClock, optional

    Yields
    ------
    ViewSession or None
    """
    if getattr(args, "view", None) is None:
        yield None
        return
    from gimbalkit.view import ViewSession, parse_address, view_log_path

    address = parse_address(args.view)
    view_log = None if not log_path else view_log_path(log_path)
    session = ViewSession(
        address, rig=rig, log_path=view_log, truth=truth, calibration=calibration, stamps=stamps
    ).start()
    try:
        note = "" if not session.exposed else " (listening beyond this host: anyone on the network can watch)"
        print(
            f"live view: {session.url}{note}; Foxglove: Open connection -> Foxglove WebSocket",
            file=sys.stderr,
        )
        if view_log is not None:
            print(f"live view: recording its channels to {view_log}", file=sys.stderr)
        yield session
    finally:
        session.close()
        dropped = session.stats.get("dropped", 0)
        if dropped:
            print(
                f"live view: {dropped} snapshots dropped (the publishing thread fell behind)", file=sys.stderr
            )


def attach_view(view, rig, **kw):
    """``view.attach(rig, **kw)``, or a context yielding no observers when ``view`` is None."""
    return contextlib.nullcontext([]) if view is None else view.attach(rig, **kw)


def run(args) -> int:
    """Entry point of ``gimbalkit view``."""
    from gimbalkit.commands.failure import UsageError

    if not args.layout and not args.channels:
        raise UsageError("gimbalkit view: give --layout PATH or --channels")
    if args.channels:
        from gimbalkit.view import channels as ch

        for topic in ch.TOPICS:
            typed = ch.TYPED.get(topic)
            schema = f"foxglove.{typed}" if typed else ch.JSON_SCHEMAS[topic]["title"]
            enc = "protobuf" if typed else "json"
            rate = ch.RATES_HZ[topic]
            print(f"{topic:20s} {schema:26s} {enc:9s} {'every message' if rate == 0 else f'≤ {rate:g} Hz'}")
    if args.layout:
        from pathlib import Path

        from gimbalkit.view.layout import write_layout

        target = Path(args.layout)
        folder = target if target.is_dir() else target.parent
        if not folder.is_dir():
            raise UsageError(f"--layout {target}: the folder {folder} does not exist (create it first)")
        written = write_layout(target)
        print(f"wrote {written} (Foxglove: Layouts -> Import from file)")
    return 0
