"""CSV export and import of IMU logs, for spreadsheets and other tools.

Column layout (one header row naming the columns, comma separated, any order; lines
starting with ``#`` are comments and may carry ``# key=value`` metadata, e.g.
``# rate_hz=200``, ``# t_start_s=...``, and the sensor's full-scale ranges
``# gyr_range=34.9`` (rad/s) and ``# acc_range=156.9`` (m/s²), which the saturation check
then uses):

=================  =======  ==========================================================
column             unit     meaning
=================  =======  ==========================================================
``t``              s        sample time, strictly increasing (required); written as
                            seconds from the log's start, with the start's
                            absolute time (the source's clock) in a
                            ``# t_start_s=...`` line (files without one are read
                            as they are)
``gx gy gz``       rad/s    angular rate, sensor frame (required)
``ax ay az``       m/s²     specific force, sensor frame (required)
``mx my mz``       µT       magnetic field, sensor frame (optional; empty cell = none)
``ref_qw..ref_qz`` 1        reference sensor-to-ENU orientation, scalar first (optional;
                            replay scores against it)
``est_qw..est_qz`` 1        estimated sensor-to-ENU orientation (optional; written by
                            ``export``, ignored as a reference)
``movement``       0/1      1 where the sample belongs to the scored movement phase
                            (optional; without it every sample is scored)
=================  =======  ==========================================================

A malformed row is reported with its line number and column; a file cut off mid-row
(the last line incomplete) keeps every complete row and warns.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np

from gimbalkit.logs.recording import Recording, RecordingError, check_recording, rate_from_times, read_text

REQUIRED = ("t", "gx", "gy", "gz", "ax", "ay", "az")
MAG = ("mx", "my", "mz")
REF = ("ref_qw", "ref_qx", "ref_qy", "ref_qz")
EST = ("est_qw", "est_qx", "est_qy", "est_qz")
MOVEMENT = ("movement",)
#: Sensors whose full-scale range a ``# KEY_range=`` line may give (rad/s, m/s²).
RANGES = ("gyr", "acc")


def write_csv(
    path,
    t,
    gyr,
    acc,
    mag=None,
    ref_quat=None,
    est_quat=None,
    rate: float | None = None,
    comment: str = "",
    movement=None,
    ranges: dict | None = None,
) -> None:
    """Write IMU arrays in the documented column layout.

    Parameters
    ----------
    path : str or os.PathLike
    t : array_like, shape (N,)
        s.
    gyr, acc : array_like, shape (N, 3)
        rad/s, m/s², sensor frame.
    mag : array_like of shape (N, 3), optional
        µT.
    ref_quat, est_quat : array_like of shape (N, 4), optional
        Reference / estimated sensor-to-ENU orientations, [w, x, y, z].
    rate : float, optional
        Nominal rate, Hz, written as ``# rate_hz=...``.
    comment : str
        Free text written as a leading comment line.
    movement : array_like of bool, shape (N,), optional
        The scored movement phase (written as a 0/1 ``movement`` column).
    ranges : dict, optional
        The sensor's full-scale ranges, ``{"gyr": rad/s, "acc": m/s²}`` (a source's
        ``info.ranges``), written as ``# gyr_range=...`` / ``# acc_range=...`` so the
        saturation check of a replay uses them.

    Notes
    -----
    ``t`` is written as seconds from its first value, which goes into a
    ``# t_start_s=...`` line (the absolute start, in the source's clock).
    """
    t = np.asarray(t, dtype=np.float64)
    t_start = float(t[0]) if t.size else 0.0
    t = t - t_start
    cols = [t[:, None], np.asarray(gyr, dtype=np.float64), np.asarray(acc, dtype=np.float64)]
    names = list(REQUIRED)
    if movement is not None:
        movement = np.asarray(movement, dtype=np.float64).reshape(-1, 1)
    for arr, hdr in ((mag, MAG), (ref_quat, REF), (est_quat, EST), (movement, MOVEMENT)):
        if arr is not None:
            cols.append(np.asarray(arr, dtype=np.float64))
            names += hdr
    data = np.hstack(cols)
    with Path(path).open("w", newline="") as fh:
        if comment:
            for line in comment.splitlines():
                fh.write(f"# {line}\n")
        if rate:
            fh.write(f"# rate_hz={rate:.17g}\n")  # round-trips the exact float
        fh.write(f"# t_start_s={t_start:.17g}\n")
        for key in RANGES:
            value = (ranges or {}).get(key)
            if value:
                fh.write(f"# {key}_range={float(value):.17g}\n")
        w = csv.writer(fh)
        w.writerow(names)
        for row in data:
            w.writerow(["" if not math.isfinite(v) else repr(float(v)) for v in row])


class CsvRecorder:
    """Write samples to CSV as they come (the documented layout), flushed at least once a
    second, so a recording killed mid-run (kill -9, a crash) keeps every row up to the
    last flush; memory stays flat however long it runs.

    As :func:`write_csv`, ``t`` is written as seconds from the first sample, whose absolute
    time (the source's clock) goes into a ``# t_start_s=...`` line just before the first
    row, and the sensor's ranges into ``# gyr_range=`` / ``# acc_range=`` lines.

    A flush hands the rows to the operating system: they survive the process dying, not
    the machine losing power (the kernel writes them back within its own delay, 30 s by
    default on Linux). With ``fsync=True`` every flush is also an ``fsync(2)``: after a
    power cut the file holds every row up to the last flush.

    Parameters
    ----------
    path : str or os.PathLike
        Output file (created or overwritten).
    rate : float, optional
        Nominal rate, Hz, written as ``# rate_hz=...``.
    comment : str
        Free text written as leading comment lines.
    mag : bool
        Write the ``mx my mz`` columns (empty cells for samples without a field).
    estimates : bool
        Write the ``est_qw..est_qz`` columns (from :meth:`record_sample`'s ``est_quat``).
    flush_every : float
        Largest time between flushes to the OS, s (checked on every row and by a timer).
    ranges : dict, optional
        The sensor's full-scale ranges, ``{"gyr": rad/s, "acc": m/s²}`` (a source's
        ``info.ranges``), for the saturation check of a replay.
    fsync : bool
        ``fsync(2)`` the file at every flush and at :meth:`close`.

    Attributes
    ----------
    rows : int
        Rows written so far.
    """

    def __init__(
        self,
        path,
        *,
        rate: float | None = None,
        comment: str = "",
        mag: bool = True,
        estimates: bool = False,
        flush_every: float = 1.0,
        ranges: dict | None = None,
        fsync: bool = False,
    ) -> None:
        import threading
        import time

        self.path = Path(path)
        self.fsync = bool(fsync)
        self._t_start: float | None = None
        self.mag = bool(mag)
        self.estimates = bool(estimates)
        self.flush_every = float(flush_every)
        self.rows = 0
        self._time = time.monotonic
        self._lock = threading.Lock()
        self._fh = self.path.open("w", newline="")
        for line in comment.splitlines():
            self._fh.write(f"# {line}\n")
        if rate:
            self._fh.write(f"# rate_hz={rate:.17g}\n")
        for key in RANGES:
            value = (ranges or {}).get(key)
            if value:
                self._fh.write(f"# {key}_range={float(value):.17g}\n")
        self._csv = csv.writer(self._fh)
        names = list(REQUIRED) + (list(MAG) if self.mag else []) + (list(EST) if self.estimates else [])
        self._csv.writerow(names)
        self._fh.flush()
        self._last_flush = self._time()
        self._closed = threading.Event()
        self._timer = threading.Thread(target=self._flush_periodically, name="csv-flush", daemon=True)
        self._timer.start()

    @staticmethod
    def _cells(values, n: int) -> list[str]:
        if values is None:
            return [""] * n
        return ["" if not math.isfinite(v) else repr(float(v)) for v in values]

    def record_sample(self, sample, est_quat=None) -> None:
        """Write one :class:`~gimbalkit.devices.sample.Sample` (and its estimate, [w, x, y, z]).

        Raises
        ------
        RecordingError
            The recorder is closed.
        """
        t = float(sample.t)
        start = t if self._t_start is None else self._t_start
        row = self._cells([t - start, *sample.gyr, *sample.acc], 7)
        if self.mag:
            row += self._cells(sample.mag, 3)
        if self.estimates:
            row += self._cells(est_quat, 4)
        with self._lock:
            if self._closed.is_set():
                raise RecordingError(f"{self.path}: the CSV recorder is closed")
            if self._t_start is None:
                self._t_start = start
                self._fh.write(f"# t_start_s={start:.17g}\n")
            self._csv.writerow(row)
            self.rows += 1
            if self._time() - self._last_flush >= self.flush_every:
                self._flush_unlocked()

    def _flush_unlocked(self) -> None:
        self._fh.flush()
        if self.fsync:
            os.fsync(self._fh.fileno())
        self._last_flush = self._time()

    def _flush_periodically(self) -> None:
        while not self._closed.wait(self.flush_every / 2):
            with self._lock:
                if not self._closed.is_set():
                    self._flush_unlocked()

    def close(self) -> None:
        """Flush and close the file. Idempotent."""
        with self._lock:
            if self._closed.is_set():
                return
            self._closed.set()
            try:
                if self.fsync:
                    self._fh.flush()
                    os.fsync(self._fh.fileno())
            finally:
                self._fh.close()

    def __enter__(self) -> CsvRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def export_recording(rec: Recording, path, est_quat=None) -> None:
    """Write a :class:`Recording` (and optionally estimates, (N, 4)) as CSV."""
    write_csv(
        path,
        rec.t,
        rec.gyr,
        rec.acc,
        rec.mag,
        rec.ref_quat,
        est_quat,
        rate=rec.rate,
        comment=f"gimbalkit export of {rec.source or rec.name}",
        movement=rec.movement,
    )


def read_csv(path) -> Recording:
    """Read a CSV log in the documented layout into a :class:`Recording`.

    Raises
    ------
    RecordingError
        Missing required columns, a non-numeric cell (naming line and column), or the
        checks of :func:`~gimbalkit.logs.recording.check_recording`.
    """
    path = Path(path)
    meta: dict[str, str] = {}
    header = None
    rows: list[list[float]] = []
    warn: list[str] = []
    text = read_text(path)
    lines = text.splitlines()
    cut_last = bool(text) and not text.endswith("\n")
    for lineno, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        if line.startswith("#"):
            key, eq, value = line[1:].strip().partition("=")
            if eq:
                meta[key.strip()] = value.strip()
            continue
        cells = next(csv.reader([line]))
        if header is None:
            header = [c.strip() for c in cells]
            missing = [c for c in REQUIRED if c not in header]
            if missing:
                raise RecordingError(
                    f"{path}: line {lineno}: header lacks column(s) "
                    f"{', '.join(missing)}; required: {', '.join(REQUIRED)}"
                )
            continue
        if len(cells) != len(header):
            if lineno == len(lines) and cut_last:
                warn.append(
                    f"{path}: last line {lineno} is incomplete (file cut mid-write); "
                    f"kept the {len(rows)} complete rows"
                )
                break
            raise RecordingError(f"{path}: line {lineno}: {len(cells)} cells, header has {len(header)}")
        row = []
        for col, cell in zip(header, cells):
            cell = cell.strip()
            if cell == "":
                row.append(math.nan)
                continue
            try:
                row.append(float(cell))
            except ValueError:
                if lineno == len(lines) and cut_last:
                    break
                raise RecordingError(
                    f"{path}: line {lineno}, column {col!r}: {cell!r} is not a number"
                ) from None
        else:
            rows.append(row)
            continue
        warn.append(
            f"{path}: last line {lineno} is incomplete (file cut mid-write); kept the "
            f"{len(rows)} complete rows"
        )
    if header is None:
        raise RecordingError(f"{path}: no header row; expected columns {', '.join(REQUIRED)}")
    data = np.asarray(rows, dtype=np.float64).reshape(-1, len(header))
    columns = {name: data[:, i] for i, name in enumerate(header)}

    def stack(names):
        return np.column_stack([columns[n] for n in names]) if all(n in columns for n in names) else None

    t = columns["t"]
    gyr, acc = stack(REQUIRED[1:4]), stack(REQUIRED[4:7])
    mag = stack(MAG)
    if mag is not None and not np.isfinite(mag).any():
        mag = None
    ref = stack(REF)
    movement: np.ndarray | None = None
    if "movement" in columns:
        m = columns["movement"]
        bad = np.flatnonzero(~np.isin(m, (0.0, 1.0)))
        if bad.size:
            raise RecordingError(
                f"{path}: column 'movement' must be 0 or 1; data row {bad[0] + 1} holds {float(m[bad[0]])!r}"
            )
        movement = m == 1.0
    if "rate_hz" in meta:
        try:
            rate = float(meta["rate_hz"])
        except ValueError:
            raise RecordingError(f"{path}: # rate_hz={meta['rate_hz']!r} is not a number") from None
    else:
        rate = rate_from_times(t, str(path))
    numbers = {}
    for key in ("t_start_s", *(f"{k}_range" for k in RANGES)):
        if key in meta:
            try:
                numbers[key] = float(meta[key])
            except ValueError:
                raise RecordingError(f"{path}: # {key}={meta[key]!r} is not a number") from None
    rec = Recording(
        t=t,
        gyr=gyr,
        acc=acc,
        mag=mag,
        rate=rate,
        ref_quat=ref,
        movement=movement,
        name=path.stem,
        source=str(path),
        info=meta.get("info", ""),
        warnings=warn,
    )
    return check_recording(rec, numbers.get("gyr_range"), numbers.get("acc_range"))


def read_estimates(path) -> np.ndarray | None:
    """The ``est_q*`` columns of a CSV log, (N, 4), or None when it has none."""
    rec_rows = []
    header = None
    for line in read_text(Path(path)).splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        cells = next(csv.reader([line]))
        if header is None:
            header = [c.strip() for c in cells]
            if not all(c in header for c in EST):
                return None
            idx = [header.index(c) for c in EST]
            continue
        if len(cells) == len(header):
            rec_rows.append([float(cells[i]) if cells[i].strip() else math.nan for i in idx])
    return np.asarray(rec_rows, dtype=np.float64).reshape(-1, 4)


__all__ = [
    "CsvRecorder",
    "EST",
    "MAG",
    "MOVEMENT",
    "REF",
    "REQUIRED",
    "export_recording",
    "read_csv",
    "read_estimates",
    "write_csv",
]
