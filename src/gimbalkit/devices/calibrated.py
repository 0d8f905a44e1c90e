"""A source whose samples pass through a calibration file: the one place calibration is applied.

:class:`CalibratedSource` wraps any :class:`~gimbalkit.devices.source.Source`: every
sample it reads comes out with ``gyr``, ``acc`` and ``mag`` corrected by a
:class:`~gimbalkit.calibration.CalibrationFile` (``w − b(T)``, ``A (a − o)``,
``S (m − h)``), before any filter sees it. When the file holds a BNO055's own 22-byte
profile and the wrapped source drives a BNO055, the profile is written to the chip when
the source opens (in CONFIG mode, by the driver). The rig wraps its source in one when
``rig.toml`` names a file (``[source] calibration = "cal.toml"``).

Recording: a rig's MCAP log carries the *calibrated* samples on ``/imu`` and ``/imu/mag``
(what the filter saw) and the whole calibration file, as TOML text, in the ``gimbalkit``
metadata record under :data:`METADATA_KEY`. Every correction is an invertible affine map,
so the raw samples are exactly :meth:`CalibrationFile.unapply` of the recorded ones
(except a gyro bias that depends on a temperature the log does not carry: it is undone at
the file's reference temperature); :func:`recorded_calibration` reads it back, and
``gimbalkit replay --calibration`` uses both to re-calibrate a log.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from gimbalkit.calibration import CalibrationFile
from gimbalkit.calibration import load as load_calibration
from gimbalkit.calibration import loads as loads_calibration
from gimbalkit.devices.sample import Sample
from gimbalkit.devices.source import Source, SourceWrapper

__all__ = ["METADATA_KEY", "CalibratedSource", "recorded_calibration", "restore_bno055_offsets"]

#: Key of the calibration file's TOML text in a log's ``gimbalkit`` metadata.
METADATA_KEY = "calibration"


def restore_bno055_offsets(source, offsets: bytes) -> bool:
    """Write a BNO055's 22-byte profile through the driver of an opened ``source``.

    Returns
    -------
    bool
        True when ``source`` drives a BNO055 and the bytes were written.
    """
    driver = getattr(source, "driver", None)
    if driver is None or getattr(driver, "chip", "") != "BNO055":
        return False
    from gimbalkit.devices.i2c.bno055 import BNO055Offsets

    driver.restore_offsets(BNO055Offsets.from_bytes(bytes(offsets)))
    return True


class CalibratedSource(SourceWrapper):
    """A source whose samples are calibrated by a calibration file.

    Parameters
    ----------
    inner : Source
        The raw source (unopened or opened).
    calibration : CalibrationFile or str or os.PathLike
        The calibration, or the path of its file.

    Attributes
    ----------
    inner : Source
    calibration : CalibrationFile
    path : str
        The file's path ("" when given a CalibrationFile).
    bno055_restored : bool
        The file's BNO055 profile was written to the chip on open.

    Notes
    -----
    ``info`` and ``counters`` are the wrapped source's; ``info.extra["calibration"]`` names
    the file and its parts. Other attributes (``driver``, ``set_servos``, ...) are the
    wrapped source's too, so a servo sink sharing the bridge link works unchanged.
    """

    def __init__(self, inner: Source, calibration) -> None:
        super().__init__(inner)
        if isinstance(calibration, CalibrationFile):
            self.calibration, self.path = calibration, ""
        else:
            self.path = str(calibration)
            self.calibration = load_calibration(Path(calibration))
        self.bno055_restored = False

    def open(self) -> CalibratedSource:
        """Open the wrapped source, then write a BNO055 profile when the file has one."""
        self.inner.open()
        if self.calibration.bno055_offsets is not None:
            self.bno055_restored = restore_bno055_offsets(self.inner, self.calibration.bno055_offsets)
        self.inner.info.extra["calibration"] = {
            "file": self.path,
            "parts": self.calibration.parts(),
            "chip": self.calibration.chip,
        }
        return self

    def calibrate(self, s: Sample) -> Sample:
        """One sample with the file's corrections applied (parts it lacks unchanged)."""
        gyr, acc, mag = self.calibration.apply(s.gyr, s.acc, s.mag, s.temp)
        return replace(
            s,
            gyr=np.asarray(gyr, dtype=np.float64),
            acc=np.asarray(acc, dtype=np.float64),
            mag=None if mag is None else np.asarray(mag, dtype=np.float64),
        )

    def read(self, timeout: float | None = None) -> list[Sample]:
        """The wrapped source's samples, calibrated."""
        return [self.calibrate(s) for s in self.inner.read(timeout)]

    def metadata(self) -> dict:
        """What a recorder stores so a replay can undo and redo the calibration."""
        from gimbalkit.calibration import dumps

        return {METADATA_KEY: dumps(self.calibration), "calibration_file": self.path}


def recorded_calibration(path) -> CalibrationFile | None:
    """The calibration a rig applied while recording the MCAP log ``path`` (None when the
    log was recorded raw, or is not MCAP).

    Raises
    ------
    ConfigError
        The log's calibration text is not a valid calibration file.
    """
    path = Path(path)
    if path.suffix.lower() != ".mcap":
        return None
    from gimbalkit.logs.mcap_log import load_mcap

    text = load_mcap(path).metadata.get(METADATA_KEY)
    if not text:
        return None
    return loads_calibration(text, f"{path} (metadata {METADATA_KEY!r})")
