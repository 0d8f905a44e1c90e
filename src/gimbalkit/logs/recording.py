"""One in-memory recording type for every log format, and the reader chosen by extension.

:func:`read_recording` picks a reader from :data:`READERS` by the file's suffix. A
reader is a function ``read(path) -> Recording``; a new format adds one line to
:data:`READERS` ("suffix": "module:function") and nothing else changes for the replay
command or the benchmark.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gimbalkit.errors import LogError


class RecordingError(LogError):
    """A recording is unusable; the message names the file and what is wrong."""


@dataclass
class Recording:
    """IMU samples (and, when known, a reference orientation) from one log.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times, s, strictly increasing.
    gyr : numpy.ndarray, shape (N, 3)
        Angular rate, rad/s, sensor frame.
    acc : numpy.ndarray, shape (N, 3)
        Specific force, m/s², sensor frame.
    mag : numpy.ndarray of shape (N, 3), or None
        Magnetic field, µT, sensor frame; None when the log has none.
    rate : float
        Nominal sample rate, Hz.
    ref_quat : numpy.ndarray of shape (N, 4), or None
        Reference sensor-to-ENU orientation ``[w, x, y, z]``; NaN rows where the
        reference is missing. None when the log has no reference.
    movement : numpy.ndarray of bool, shape (N,), or None
        Samples that belong to the scored movement phase; None means all.
    name : str
        Short name (the file's stem, or the trial name).
    source : str
        Where it was read from.
    info : str
        Free text carried by the log.
    warnings : list of str
        Non-fatal problems found while reading (NaN or saturated samples, ...).
    """

    t: np.ndarray
    gyr: np.ndarray
    acc: np.ndarray
    mag: np.ndarray | None
    rate: float
    ref_quat: np.ndarray | None = None
    movement: np.ndarray | None = None
    name: str = ""
    source: str = ""
    info: str = ""
    warnings: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.gyr.shape[0])


#: The READERS key of a directory (a rosbag2 bag is a directory with a metadata.yaml).
DIRECTORY = "(directory)"
#: suffix (lower case, with the dot) -> "module:function" returning a Recording.
READERS: dict[str, str] = {
    ".mat": "gimbalkit.logs.broad:read_broad",
    ".npz": "gimbalkit.logs.broad:read_broad",  # BROAD excerpts (tests/data)
    # gimbalkit's own MCAP logs, and rosbag2 storage files (routed by the log's metadata)
    ".mcap": "gimbalkit.logs.rosbag:read_mcap_any",
    ".csv": "gimbalkit.logs.csv_log:read_csv",
    ".db3": "gimbalkit.logs.rosbag:read_rosbag",
    ".bag": "gimbalkit.logs.rosbag:read_rosbag",
    DIRECTORY: "gimbalkit.logs.rosbag:read_rosbag",  # a rosbag2 directory (metadata.yaml)
}


def read_recording(path) -> Recording:
    """Read any supported log into a :class:`Recording`, choosing the reader by suffix.

    Parameters
    ----------
    path : str or os.PathLike
        The log file.

    Returns
    -------
    Recording
        Validated (see :func:`check_recording`); non-fatal findings in ``warnings``.

    Raises
    ------
    RecordingError
        Unknown suffix, missing file, or a file the reader rejects.
    """
    path = Path(path)
    suffix = DIRECTORY if path.is_dir() else path.suffix.lower()
    try:
        target = READERS[suffix]
    except KeyError:
        raise RecordingError(
            f"{path}: unknown log format {suffix or '(no suffix)'!r}; known: {', '.join(sorted(READERS))}"
        ) from None
    if not (path.is_file() or path.is_dir()):
        raise RecordingError(f"{path}: no such file")
    module, func = target.split(":")
    return getattr(importlib.import_module(module), func)(path)


def read_text(path: Path) -> str:
    """A log's text (UTF-8); RecordingError naming the file when it is missing or undecodable."""
    try:
        return path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise RecordingError(f"{path}: file not found") from None
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise RecordingError(
            f"{path}: not UTF-8 text (byte {exc.start} is 0x{exc.object[exc.start]:02x}); "
            "save the file as UTF-8"
        ) from None


def rate_from_times(t: np.ndarray, where: str) -> float:
    """Nominal sample rate, Hz, of timestamps ``t`` (s): the median interval's inverse, or
    the mean rate when most intervals are repeats; RecordingError when neither is positive."""
    if len(t) < 2:
        return 1.0
    d = np.diff(t)
    med = float(np.median(d))
    if med > 0 and np.isfinite(med):
        return 1.0 / med
    span = float(t[-1] - t[0])
    if span > 0 and np.isfinite(span):
        return (len(t) - 1) / span
    raise RecordingError(
        f"{where}: cannot tell the sample rate: the timestamps do not advance; add a '# rate_hz=...' line"
    )


def _first(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


#: Full-scale ranges MEMS gyroscopes are built with, rad/s (±125 … ±4000 °/s: the
#: MPU-6050/9250 and ICM-20948 offer 250/500/1000/2000, ST's LSM6DS parts 125 … 4000).
GYR_FULL_SCALES = tuple(np.radians((125.0, 245.0, 250.0, 500.0, 1000.0, 2000.0, 4000.0)))
#: Full-scale ranges of MEMS accelerometers, m/s² (±2, 4, 8, 16 g; standard gravity).
ACC_FULL_SCALES = tuple(9.80665 * g for g in (2.0, 4.0, 8.0, 16.0))
#: How close to a full scale a pinned value must be (the last count is 32767 of 32768,
#: and scale factors are rounded: 16.4 LSB/(°/s) gives 1998 °/s at ±2000).
FULL_SCALE_TOLERANCE = 0.005


def saturated_rows(
    x: np.ndarray, limit: float | None = None, min_run: int = 3, full_scales=None
) -> np.ndarray:
    """Rows where some axis sits at the sensor's limit (clipping).

    Parameters
    ----------
    x : numpy.ndarray, shape (N, 3)
        One sensor's samples.
    limit : float, optional
        The sensor's full-scale range in the same unit, when the source or log knows it:
        a sample at (or within 0.1 % below) it is clipped.
    min_run : int
        When ``limit`` is unknown: consecutive samples pinned at the axis' largest
        magnitude needed.
    full_scales : sequence of float, optional
        When ``limit`` is unknown: the ranges such sensors are built with
        (:data:`GYR_FULL_SCALES`, :data:`ACC_FULL_SCALES`); a pinned extreme counts only
        within :data:`FULL_SCALE_TOLERANCE` of one of them. A slow signal's peak repeats
        after quantisation too (a 90 °/s sine sampled fast), but not at a full scale.
        None: any pinned extreme counts.

    Returns
    -------
    numpy.ndarray of bool, shape (N,)
    """
    x = np.asarray(x, dtype=np.float64)
    a = np.abs(x)
    if limit is not None:
        with np.errstate(invalid="ignore"):
            return np.any(a >= limit * (1.0 - 1e-3), axis=1)
    out = np.zeros(x.shape[0], dtype=bool)
    with np.errstate(invalid="ignore"):
        for j in range(x.shape[1]):
            col = a[:, j]
            if not np.isfinite(col).any():
                continue
            peak = float(np.nanmax(col))
            if peak == 0:
                continue
            if full_scales is not None and not any(
                abs(peak - fs) <= FULL_SCALE_TOLERANCE * fs for fs in full_scales
            ):
                continue
            at = col == peak
            # runs of at-peak samples at least min_run long
            run = np.convolve(at.astype(np.int64), np.ones(min_run, dtype=np.int64), "valid")
            starts = np.flatnonzero(run == min_run)
            for s in starts:
                out[s : s + min_run] = True
    return out


def check_recording(
    rec: Recording, gyr_range: float | None = None, acc_range: float | None = None
) -> Recording:
    """Validate shapes, lengths and timestamps; note NaN and saturated samples.

    Parameters
    ----------
    rec : Recording
    gyr_range, acc_range : float, optional
        Full-scale ranges (rad/s, m/s²) for the saturation check, when the source or log
        knows them; otherwise a value pinned at one of the standard full scales
        (:func:`saturated_rows` with :data:`GYR_FULL_SCALES` / :data:`ACC_FULL_SCALES`).

    Returns
    -------
    Recording
        The same object, with findings appended to ``rec.warnings``.

    Raises
    ------
    RecordingError
        Wrong shapes, mismatched lengths, non-finite or non-increasing timestamps,
        an empty recording, or a non-positive rate. NaN samples are not fatal: filters
        skip them and keep their state.
    """
    where = rec.source or rec.name or "recording"
    arrays = {"gyr": rec.gyr, "acc": rec.acc}
    if rec.mag is not None:
        arrays["mag"] = rec.mag
    n = None
    for key, arr in arrays.items():
        if arr.ndim != 2 or arr.shape[1] != 3:
            raise RecordingError(f"{where}: {key} must have shape (N, 3), got {arr.shape}")
        if n is None:
            n = arr.shape[0]
        elif arr.shape[0] != n:
            raise RecordingError(
                f"{where}: mismatched lengths: gyr has {n} samples, {key} has {arr.shape[0]}"
            )
    if n == 0:
        raise RecordingError(f"{where}: no samples")
    if not (np.isfinite(rec.rate) and rec.rate > 0):
        raise RecordingError(f"{where}: sample rate must be positive, got {float(rec.rate)!r}")
    if rec.t.shape != (n,):
        raise RecordingError(f"{where}: t has shape {rec.t.shape}, expected ({n},)")
    if not np.all(np.isfinite(rec.t)):
        raise RecordingError(f"{where}: non-finite timestamp at index {_first(~np.isfinite(rec.t))}")
    step = np.diff(rec.t)
    if np.any(step <= 0):
        i = _first(step <= 0)
        raise RecordingError(
            f"{where}: non-monotonic timestamps: t[{i + 1}] = {float(rec.t[i + 1])!r} s "
            f"does not follow t[{i}] = {float(rec.t[i])!r} s"
        )
    if rec.ref_quat is not None:
        if rec.ref_quat.shape != (n, 4):
            raise RecordingError(
                f"{where}: mismatched lengths: reference quaternion has shape "
                f"{rec.ref_quat.shape}, expected ({n}, 4)"
            )
        norms = np.linalg.norm(rec.ref_quat, axis=1)
        ok = np.isfinite(norms)
        if ok.any() and np.any(np.abs(norms[ok] - 1.0) > 1e-3):
            i = _first(ok & (np.abs(norms - 1.0) > 1e-3))
            raise RecordingError(
                f"{where}: reference quaternion {i} has norm {norms[i]:.6f}, not a unit quaternion"
            )
        if not ok.all():
            rec.warnings.append(
                f"{where}: reference missing (NaN) in {int((~ok).sum())} of {n} samples; they are not scored"
            )
    if rec.movement is not None and rec.movement.shape != (n,):
        raise RecordingError(
            f"{where}: mismatched lengths: movement has shape {rec.movement.shape}, expected ({n},)"
        )
    ranges = {"gyr": gyr_range, "acc": acc_range, "mag": None}
    for key, arr in arrays.items():
        bad = ~np.all(np.isfinite(arr), axis=1)
        if bad.any():
            rec.warnings.append(
                f"{where}: {key} has NaN/inf in {int(bad.sum())} samples (first at index "
                f"{_first(bad)}); filters skip those samples"
            )
        if key == "mag" and ranges[key] is None:
            # Magnetometers quantise coarsely (~0.1-0.3 µT steps), so repeated peak values
            # are normal there; clipping is only checked against a known range.
            continue
        scales = {"gyr": GYR_FULL_SCALES, "acc": ACC_FULL_SCALES}.get(key)
        sat = saturated_rows(arr, ranges[key], full_scales=scales)
        if sat.any():
            rec.warnings.append(
                f"{where}: {key} looks saturated (clipped at its range) in {int(sat.sum())} "
                f"samples (first at index {_first(sat)}); orientation may drift there"
            )
    return rec


__all__ = [
    "ACC_FULL_SCALES",
    "GYR_FULL_SCALES",
    "READERS",
    "Recording",
    "RecordingError",
    "check_recording",
    "read_recording",
    "saturated_rows",
]
