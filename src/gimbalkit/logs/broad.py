"""Reader for BROAD trial files (MATLAB 5 ``.mat``).

BROAD: D. Laidig, M. Caruso, A. Cereatti, T. Seel, "BROAD — A Benchmark for Robust
Inertial Orientation Estimation", Data 6(7), 2021, doi:10.3390/data6070072 (CC BY 4.0).
A trial file holds ``imu_gyr`` (N, 3) rad/s, ``imu_acc`` (N, 3) m/s², ``imu_mag`` (N, 3)
µT, ``opt_quat`` (N, 4) sensor-to-ENU reference with NaN rows where the markers were
occluded, ``movement`` (N, 1), ``sampling_rate`` (1, 1) Hz and ``info``. The files carry
no timestamps: samples are equidistant at ``sampling_rate``.

The same reader also accepts a compressed ``.npz`` excerpt with the same keys (the
project's test data), via :func:`read_broad_arrays`.
"""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path

import numpy as np

from gimbalkit.logs.matfile import read_matfile
from gimbalkit.logs.recording import Recording, RecordingError, check_recording

#: Keys a BROAD trial must carry (``opt_quat`` and ``movement`` are needed for scoring).
REQUIRED_KEYS = ("imu_gyr", "imu_acc", "sampling_rate")
OPTIONAL_KEYS = ("imu_mag", "opt_quat", "movement", "info")


def _array(data, key: str, where: str, cols: int) -> np.ndarray:
    a = np.asarray(data[key])
    if not np.issubdtype(a.dtype, np.number):
        raise RecordingError(f"{where}: {key} is not numeric (dtype {a.dtype})")
    a = a.astype(np.float64)
    if a.ndim != 2 or a.shape[1] != cols:
        raise RecordingError(f"{where}: {key} must have shape (N, {cols}), got {a.shape}")
    return a


def read_broad_arrays(data, where: str = "BROAD data", name: str = "") -> Recording:
    """Build a validated :class:`Recording` from a mapping with BROAD's keys.

    Parameters
    ----------
    data : mapping
        ``imu_gyr``, ``imu_acc`` and ``sampling_rate`` are required; ``imu_mag``,
        ``opt_quat``, ``movement`` and ``info`` are used when present.
    where : str
        Names the source in error messages.
    name : str
        The trial's name.

    Returns
    -------
    Recording
        ``t = arange(N) / sampling_rate``.

    Raises
    ------
    RecordingError
        Missing keys, wrong shapes, mismatched lengths (see
        :func:`gimbalkit.logs.recording.check_recording`).
    """
    missing = [k for k in REQUIRED_KEYS if k not in data]
    if missing:
        raise RecordingError(
            f"{where}: missing key(s) {', '.join(missing)}; a BROAD trial needs "
            f"{', '.join(REQUIRED_KEYS)} (and {', '.join(OPTIONAL_KEYS)} for scoring)"
        )
    gyr = _array(data, "imu_gyr", where, 3)
    acc = _array(data, "imu_acc", where, 3)
    mag = _array(data, "imu_mag", where, 3) if "imu_mag" in data else None
    rate_arr = np.asarray(data["sampling_rate"], dtype=np.float64).ravel()
    if rate_arr.size != 1:
        raise RecordingError(f"{where}: sampling_rate must be one number, got shape {rate_arr.shape}")
    rate = float(rate_arr[0])
    if not (np.isfinite(rate) and rate > 0):
        raise RecordingError(f"{where}: sampling_rate must be a positive rate in Hz, got {rate!r}")
    ref = _array(data, "opt_quat", where, 4) if "opt_quat" in data else None
    movement = None
    if "movement" in data:
        m = np.asarray(data["movement"])
        if m.ndim == 2 and m.shape[1] == 1:
            m = m[:, 0]
        if m.ndim != 1:
            raise RecordingError(
                f"{where}: movement must have shape (N, 1), got {np.shape(data['movement'])}"
            )
        movement = m != 0
    info = ""
    if "info" in data:
        raw = np.asarray(data["info"]).ravel()
        info = str(raw[0]) if raw.size else ""
    rec = Recording(
        t=np.arange(gyr.shape[0]) / rate,
        gyr=gyr,
        acc=acc,
        mag=mag,
        rate=rate,
        ref_quat=ref,
        movement=movement,
        name=name,
        source=where,
        info=info,
    )
    # Lengths are compared before t is trusted: t was built from gyr's length.
    for key, arr in (("imu_acc", acc), ("imu_mag", mag), ("opt_quat", ref), ("movement", movement)):
        if arr is not None and arr.shape[0] != gyr.shape[0]:
            raise RecordingError(
                f"{where}: mismatched lengths: imu_gyr has {gyr.shape[0]} samples, {key} has {arr.shape[0]}"
            )
    return check_recording(rec)


def read_broad(path) -> Recording:
    """Read one BROAD trial file (``.mat``, or a ``.npz`` excerpt with the same keys).

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Recording
        Named after the file's stem; ``warnings`` lists NaN/saturated samples.

    Raises
    ------
    RecordingError
        Unreadable file, missing keys, mismatched lengths, bad shapes.
    """
    path = Path(path)
    if path.suffix.lower() == ".npz":
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
            raise RecordingError(
                f"{path}: not a readable .npz excerpt ({type(exc).__name__}: {exc})"
            ) from None
    else:
        # Our own strict reader, not scipy's loadmat: a damaged file must give an error,
        # never a crash (gimbalkit.logs.matfile).
        data = read_matfile(path).variables
    return read_broad_arrays(data, where=str(path), name=path.stem)


def trial_group(name: str) -> str:
    """``"disturbed"`` or ``"undisturbed"`` from a BROAD trial name like ``24_disturbed_tapping_A``."""
    return "disturbed" if "disturbed" in name.split("_") else "undisturbed"


__all__ = ["OPTIONAL_KEYS", "REQUIRED_KEYS", "read_broad", "read_broad_arrays", "trial_group"]
