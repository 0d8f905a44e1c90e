"""``gimbalkit replay``: re-run an orientation filter over a recorded log.

The log is read by :func:`gimbalkit.logs.recording.read_recording`, which picks the
reader by the file's extension (BROAD ``.mat`` today; other formats register there).
When the log carries a reference orientation the command prints and writes the same
RMSE figures as ``benchmarks/broad.py`` (see :mod:`gimbalkit.accuracy`); otherwise it
writes the estimated orientations as CSV.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

DESCRIPTION = """\
Run a filter over a recorded log (BROAD .mat and any format gimbalkit.logs reads). With a
reference orientation in the log, print and write accuracy (RMSE over the movement phase,
degrees; 6D scoring removes the constant heading offset); without one, write the
estimated orientations to CSV (t from the log's start, qw, qx, qy, qz; sensor-to-ENU)."""


def register(subparsers) -> None:
    """Add the ``replay`` subcommand to the top-level parser."""
    from gimbalkit.commands.view_cmd import add_view_option

    p = subparsers.add_parser(
        "replay", help="re-run a filter over a recorded log and score it", description=DESCRIPTION
    )
    p.add_argument(
        "file",
        metavar="FILE",
        nargs="?",
        help="the log (.mat BROAD trial, .mcap, .csv, a ROS bag: directory, .db3, .bag)",
    )
    p.add_argument("--topic", metavar="TOPIC", help="the sensor_msgs/Imu topic of a ROS bag that has several")
    p.add_argument("--list-filters", action="store_true", help="print the filter names and exit")
    p.add_argument(
        "--filter",
        default=None,
        metavar="NAME",
        help="filter name (default: the flagship); see --list-filters",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a filter parameter (SI units), repeatable",
    )
    p.add_argument(
        "--6d",
        dest="six_d",
        action="store_true",
        help="ignore the magnetometer (heading then scored after offset removal)",
    )
    p.add_argument("--report", type=Path, metavar="OUT.json", help="write the accuracy report as JSON")
    p.add_argument("--plot", type=Path, metavar="OUT.png", help="plot errors (or the estimate) over time")
    p.add_argument(
        "--out",
        type=Path,
        metavar="EST.csv",
        help="write the estimated orientations as CSV (default when the log has "
        "no reference: ./<log>.<filter>.csv)",
    )
    p.add_argument(
        "--calibration",
        type=Path,
        metavar="CAL.toml",
        help="calibrate the samples with this file first (a log recorded calibrated is "
        "un-calibrated with the file in its metadata, then re-calibrated)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    add_view_option(p)
    p.add_argument(
        "--speed",
        default=None,
        metavar="X|max",
        help="pace the replay at X times the log's own time (1: as recorded), or max: as "
        "fast as the filter runs (default max; with --view, 1)",
    )
    p.set_defaults(func=run)


def recalibrate(rec, log_path, cal_path):
    """``rec`` with its samples calibrated by the file ``cal_path``.

    A gimbalkit MCAP log recorded through a calibrated source carries that calibration in
    its metadata (:mod:`gimbalkit.devices.calibrated`): it is undone first, so the new
    file applies to the raw samples.

    Returns
    -------
    (Recording, str)
        The re-calibrated recording and a one-line note of what was done.
    """
    import dataclasses

    from gimbalkit.calibration import load
    from gimbalkit.devices.calibrated import recorded_calibration

    new = load(cal_path)
    old = recorded_calibration(log_path)
    gyr, acc, mag = rec.gyr, rec.acc, rec.mag
    if old is not None:
        gyr, acc, mag = old.unapply(gyr, acc, mag)
    gyr, acc, mag = new.apply(gyr, acc, mag)
    parts = ", ".join(new.parts()) or "nothing"
    note = f"calibrated with {cal_path} ({parts})" + (
        f"; the log's own calibration ({', '.join(old.parts())}) undone first" if old is not None else ""
    )
    return dataclasses.replace(rec, gyr=gyr, acc=acc, mag=mag), note


def _parse_params(items):
    params = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        try:
            params[key.strip()] = float(value)
        except ValueError:
            if value.lower() in ("true", "false"):
                params[key.strip()] = value.lower() == "true"
            else:
                raise ValueError(f"--set {key}: {value!r} is not a number") from None
    return params


class _Progress:
    """A one-line progress bar on stderr, drawn only when enabled and stderr is a terminal
    (a redirected stderr gets no carriage-return clutter)."""

    def __init__(self, total: int, enabled: bool, stream=None):
        stream = sys.stderr if stream is None else stream
        isatty = getattr(stream, "isatty", None)
        self.total, self.stream = total, stream
        self.enabled = bool(enabled and total > 0 and isatty is not None and isatty())
        self.t0 = time.perf_counter()
        self.last = -1

    def __call__(self, done: int) -> None:
        if not self.enabled:
            return
        pct = int(100 * done / self.total)
        if pct == self.last:
            return
        self.last = pct
        bar = "#" * (pct // 4)
        rate = done / max(time.perf_counter() - self.t0, 1e-9)
        self.stream.write(f"\rreplay [{bar:<25}] {pct:3d}%  {done}/{self.total}  {rate / 1e3:.0f}k samples/s")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


#: Inputs shorter than this many samples replay without a progress bar.
PROGRESS_MIN_SAMPLES = 20000
_CHUNK = 4096


def estimate(filt, rec, use_mag: bool = True, progress=None, speed: float | None = None):
    """Run ``filt`` over a :class:`~gimbalkit.logs.recording.Recording`.

    Parameters
    ----------
    filt : OrientationFilter
        A fresh filter built for ``rec.rate``.
    rec : Recording
    use_mag : bool
        Feed the magnetometer (9D) when the recording has one.
    progress : callable, optional
        Called with the number of samples done.
    speed : float, optional
        Pace the replay at ``speed`` times the recording's own time (1.0: as recorded),
        in steps of 0.1 s of log; None: as fast as the filter runs.

    Returns
    -------
    numpy.ndarray, shape (N, 4)
        Sensor-to-ENU orientation after each sample.

    Notes
    -----
    The samples run through the filter's ``run`` in chunks with their own times
    (``t=``; each chunk continues from the previous one's last time), so every step uses
    the recording's real ``dt``: equidistant for a BROAD file, the stamps of an MCAP or
    CSV log (the first sample with ``1/rate``).
    """
    import numpy as np

    n = len(rec)
    mag = rec.mag if (use_mag and rec.mag is not None) else None
    out = np.empty((n, 4))
    t = np.asarray(rec.t, dtype=np.float64)
    chunk = _CHUNK if speed is None else max(1, int(rec.rate * 0.1))
    wall0 = time.monotonic()
    for i in range(0, n, chunk):
        j = min(n, i + chunk)
        out[i:j] = filt.run(
            rec.gyr[i:j],
            rec.acc[i:j],
            None if mag is None else mag[i:j],
            t=t[i:j],
            t_prev=None if i == 0 else float(t[i - 1]),
        )
        if progress:
            progress(j)
        if speed is not None:
            ahead = (t[j - 1] - t[0]) / speed - (time.monotonic() - wall0)
            if ahead > 0:
                time.sleep(ahead)
    return out


def write_csv(path: Path, t, q) -> None:
    """Write ``t, qw, qx, qy, qz`` rows (s from the log's start; sensor-to-ENU) with a
    header; a ``# t_start_s=...`` line gives the log's absolute start time."""
    import numpy as np

    path.parent.mkdir(parents=True, exist_ok=True)
    t = np.asarray(t, dtype=np.float64)
    t_start = float(t[0]) if t.size else 0.0
    data = np.column_stack((t - t_start, q))
    np.savetxt(
        path,
        data,
        delimiter=",",
        header=f"# t_start_s={t_start:.17g}\nt,qw,qx,qy,qz",
        comments="",
        fmt=["%.6f", "%.9f", "%.9f", "%.9f", "%.9f"],
    )


def plot(path: Path, rec, q, filter_name: str, mode: str) -> None:
    """Error angles (with a reference) or yaw/pitch/roll (display only) against seconds
    from the log's start, as an image."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from gimbalkit import accuracy

    fig, ax = plt.subplots(figsize=(11, 4))
    t = rec.t - rec.t[0]  # seconds from the log's start
    if rec.movement is not None:
        m = rec.movement.astype(np.int8)
        edges = np.flatnonzero(np.diff(np.concatenate(([0], m, [0]))))
        for k, (a, b) in enumerate(zip(edges[::2], edges[1::2])):
            ax.axvspan(t[a], t[b - 1], color="0.92", label="movement" if k == 0 else None)
    if rec.ref_quat is not None:
        q_eval = q
        if mode == "6d":
            off = accuracy.heading_offset(q, rec.ref_quat, rec.movement)
            q_eval = accuracy.remove_heading_offset(q, off)
        tot, head, inc = (
            np.degrees(e) for e in accuracy.error_angles(accuracy.error_quaternion(q_eval, rec.ref_quat))
        )
        ax.plot(t, tot, lw=0.7, label="total")
        ax.plot(t, head, lw=0.7, label="heading")
        ax.plot(t, inc, lw=0.7, label="inclination")
        ax.set_ylabel("error (°)")
        ax.set_ylim(bottom=0)
    else:
        import warnings

        from gimbalkit import quat

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", quat.GimbalLockWarning)
            ypr = quat.to_euler(q, "ZYX", degrees=True)  # yaw, pitch, roll about moving axes
        for k, lab in enumerate(("yaw", "pitch", "roll")):
            ax.plot(t, ypr[:, k], lw=0.7, label=lab)
        ax.set_ylabel("angle (°), intrinsic Z-Y-X (display only)")
        ax.text(
            0.99,
            0.02,
            "yaw/pitch/roll for display only; the estimate is the quaternion in the CSV",
            transform=ax.transAxes,
            ha="right",
            fontsize=7,
            color="0.4",
        )
    ax.set_xlabel(f"time from the log's start (s; start = {rec.t[0]:.3f} s)")
    ax.set_title(f"{rec.name}: {filter_name} ({mode.upper()})")
    ax.legend(loc="upper left", fontsize=8, ncol=4)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _replay_viewed(args, filt, rec, use_mag, progress):
    """The estimate of ``rec`` streamed to the live view at ``--speed`` (see
    :func:`gimbalkit.view.session.stream_recording`)."""
    from gimbalkit.commands.view_cmd import open_view
    from gimbalkit.view.messages import StampClock
    from gimbalkit.view.session import parse_speed, stream_recording

    speed = 1.0 if args.speed is None else parse_speed(args.speed)
    stamps = StampClock(t_now=float(rec.t[0])) if len(rec) else None  # the log's start lands on now
    with open_view(args, stamps=stamps) as view:
        return stream_recording(view.sample_feed(), filt, rec, use_mag, speed, progress)


def run(args) -> int:
    """Entry point of ``gimbalkit replay``; returns the exit code."""
    from gimbalkit import accuracy, filters
    from gimbalkit.logs.recording import RecordingError, read_recording
    from gimbalkit.view.session import parse_speed

    if args.list_filters:
        for n in filters.names():
            print(n + ("  (default)" if n == filters.DEFAULT else ""))
        return 0
    if args.file is None:
        print("gimbalkit replay: error: FILE is required", file=sys.stderr)
        return 2
    name = args.filter or filters.DEFAULT
    try:
        params = _parse_params(args.set)
        if args.topic:  # a ROS bag with several Imu topics
            from gimbalkit.logs.rosbag import read_rosbag

            rec = read_rosbag(args.file, topic=args.topic)
        else:
            rec = read_recording(args.file)
        if args.calibration is not None:
            rec, note = recalibrate(rec, args.file, args.calibration)
            print(f"gimbalkit replay: {note}", file=sys.stderr)
        filt = filters.create(name, rec.rate, **params)
        speed = float("inf") if args.speed is None else parse_speed(args.speed)
    except (RecordingError, ValueError, TypeError) as exc:
        print(f"gimbalkit replay: error: {exc}", file=sys.stderr)
        return 2
    for w in rec.warnings:
        print(f"gimbalkit replay: warning: {w}", file=sys.stderr)
    use_mag = not args.six_d and rec.mag is not None
    mode = "9d" if use_mag else "6d"
    bar = _Progress(len(rec), enabled=not args.no_progress and len(rec) >= PROGRESS_MIN_SAMPLES)
    done = [0]

    def progress(n: int) -> None:
        done[0] = n
        bar(n)

    t0 = time.perf_counter()
    try:  # the announcement is inside: a Ctrl-C right after it still says how far it got
        print(
            f"replaying {args.file}: {len(rec)} samples at {rec.rate:g} Hz with {name} ({mode.upper()})",
            file=sys.stderr,
            flush=True,
        )
        if args.view is None:
            q = estimate(filt, rec, use_mag, progress, speed=None if speed == float("inf") else speed)
        else:  # --view: sample by sample at --speed, the view fed on the way
            q = _replay_viewed(args, filt, rec, use_mag, progress)
    except KeyboardInterrupt:
        bar.close()
        print(
            f"gimbalkit replay: interrupted after {done[0]} of {len(rec)} samples "
            f"({time.perf_counter() - t0:.1f} s); nothing written",
            file=sys.stderr,
        )
        return 130
    seconds = time.perf_counter() - t0
    bar.close()

    report = None
    if rec.ref_quat is not None:
        s = accuracy.score(q, rec.ref_quat, rec.movement, remove_heading=(mode == "6d"))
        report = {
            "filter": name,
            "file": str(args.file),
            "mode": mode,
            **s.as_dict(),
            "params": params,
            "rate_hz": rec.rate,
            "seconds": seconds,
            "warnings": rec.warnings,
        }
        print(f"{rec.name}  filter {name}  {mode.upper()}  {s.samples} scored samples")
        print(f"  total RMSE        {s.total_rmse_deg:7.3f} °")
        print(
            f"  heading RMSE      {s.heading_rmse_deg:7.3f} °"
            + (f"  (constant offset {s.heading_offset_deg:.2f} ° removed)" if mode == "6d" else "")
        )
        print(f"  inclination RMSE  {s.inclination_rmse_deg:7.3f} °")
    else:
        print(f"{rec.name}: no reference orientation in the log; nothing to score", file=sys.stderr)
    out = args.out
    if out is None and report is None:
        out = Path(f"{Path(args.file).stem}.{name}.csv")
    try:
        if out is not None:
            write_csv(out, rec.t, q)
            print(f"wrote {out} ({len(rec)} orientations)", file=sys.stderr)
        if args.report is not None:
            doc = (
                report
                if report is not None
                else {
                    "filter": name,
                    "file": str(args.file),
                    "mode": mode,
                    "samples": len(rec),
                    "reference": False,
                    "seconds": seconds,
                    "warnings": rec.warnings,
                }
            )
            args.report.parent.mkdir(parents=True, exist_ok=True)
            args.report.write_text(json.dumps(doc, indent=1))
            print(f"wrote {args.report}", file=sys.stderr)
        if args.plot is not None:
            try:
                plot(args.plot, rec, q, name, mode)
            except ImportError:
                print(
                    "gimbalkit replay: error: --plot needs matplotlib (pip install 'gimbalkit[plot]')",
                    file=sys.stderr,
                )
                return 2
            print(f"wrote {args.plot}", file=sys.stderr)
    except OSError as exc:
        print(f"gimbalkit replay: error: {exc}", file=sys.stderr)
        return 2
    return 0
