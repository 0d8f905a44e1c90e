"""Calibration files: one TOML file per sensor holding any of the fitted calibrations.

Layout (units in the key names; every table but ``[sensor]`` is optional)::

    format = 1

    [sensor]
    chip = "MPU-9250"                  # what the source reported
    source = "i2c:1/mpu9250@0x68"      # bus/port it was fitted on
    created = "2026-12-17T08:00:00Z"   # UTC

    [magnetometer]                     # m_cal = soft_iron @ (m_raw - hard_iron_uT)
    hard_iron_uT = [x, y, z]
    soft_iron = [[...], [...], [...]]
    field_uT = 48.1
    coverage = 0.93
    residual_pct = 0.8
    dip_deg = 64.2                     # when fitted with the accelerometer

    [accelerometer]                    # a_cal = matrix @ (a_raw - offset_m_s2)
    offset_m_s2 = [x, y, z]
    matrix = [[...], [...], [...]]
    gravity_m_s2 = 9.80665
    residual_m_s2 = 0.004
    poses = 12

    [gyroscope]                        # w_cal = w_raw - bias(T)
    bias_rad_s = [x, y, z]             # at temp_ref_C, or constant
    temp_ref_C = 31.0                  # with a temperature model only
    temp_coeffs = [[...]]              # rad/s per °C^j, j = 1..K, one row per power

    [bno055]
    offsets = [22 integers 0..255]     # registers 0x55..0x6A (ACC, MAG, GYR offsets, radii)

:func:`save` writes it, :func:`load` reads and checks it; errors are
:class:`~gimbalkit.errors.ConfigError` naming the file and the dotted key.
"""

from __future__ import annotations

import datetime as _dt
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gimbalkit.calibration.accelerometer import AccelCalibration
from gimbalkit.calibration.gyroscope import GyroCalibration
from gimbalkit.calibration.magnetometer import MagCalibration
from gimbalkit.errors import ConfigError

__all__ = ["BNO055_OFFSET_BYTES", "FORMAT", "CalibrationFile", "dumps", "load", "loads", "save"]

#: The file layout's version.
FORMAT = 1
#: Size of the BNO055's calibration profile: 11 int16 at registers 0x55–0x6A (datasheet
#: BST-BNO055-DS000, §3.6.4).
BNO055_OFFSET_BYTES = 22


@dataclass
class CalibrationFile:
    """Everything one calibration file holds.

    Attributes
    ----------
    chip : str
        Sensor the calibration belongs to.
    source : str
        Where it was fitted (a source URI: bus/port and address).
    created : str
        ISO 8601 UTC time of the fit.
    mag, accel, gyro : calibration or None
        The fitted parts present in the file.
    bno055_offsets : bytes or None
        The BNO055's own 22-byte calibration profile.
    """

    chip: str = "unknown"
    source: str = ""
    created: str = ""
    mag: MagCalibration | None = None
    accel: AccelCalibration | None = None
    gyro: GyroCalibration | None = None
    bno055_offsets: bytes | None = None
    extra: dict = field(default_factory=dict)

    def apply(self, gyr=None, acc=None, mag=None, temp=None):
        """Calibrated ``(gyr, acc, mag)``, each ``(..., 3)`` or None; parts absent from the
        file pass through unchanged."""
        if gyr is not None and self.gyro is not None:
            gyr = self.gyro.apply(gyr, temp)
        if acc is not None and self.accel is not None:
            acc = self.accel.apply(acc)
        if mag is not None and self.mag is not None:
            mag = self.mag.apply(mag)
        return gyr, acc, mag

    def unapply(self, gyr=None, acc=None, mag=None, temp=None):
        """The raw ``(gyr, acc, mag)`` that :meth:`apply` turned into the given calibrated
        ones (each ``(..., 3)`` or None): every correction is an invertible affine map, so a
        log recorded calibrated can be re-calibrated with another file."""
        if gyr is not None and self.gyro is not None:
            gyr = np.asarray(gyr, dtype=np.float64) + self.gyro.bias_at(temp)
        if acc is not None and self.accel is not None:
            acc = np.asarray(acc, dtype=np.float64) @ np.linalg.inv(self.accel.matrix).T + self.accel.offset
        if mag is not None and self.mag is not None:
            mag = np.asarray(mag, dtype=np.float64) @ np.linalg.inv(self.mag.soft_iron).T + self.mag.hard_iron
        return gyr, acc, mag

    def parts(self) -> list[str]:
        """The tables present, e.g. ``["magnetometer", "bno055"]``."""
        names = [("magnetometer", self.mag), ("accelerometer", self.accel), ("gyroscope", self.gyro)]
        out = [n for n, part in names if part is not None]
        return out + (["bno055"] if self.bno055_offsets is not None else [])


def _value(v) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if not math.isfinite(f):
            raise ValueError(f"cannot store non-finite value {f!r} in a calibration file")
        return repr(f)
    if isinstance(v, np.ndarray):
        return _value(v.tolist())
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise TypeError(f"cannot store {type(v).__name__} in a calibration file")


def _tables(cal: CalibrationFile) -> dict[str, dict]:
    out: dict[str, dict] = {"sensor": {"chip": cal.chip, "source": cal.source, "created": cal.created}}
    if cal.mag is not None:
        m = cal.mag
        out["magnetometer"] = {
            "hard_iron_uT": m.hard_iron,
            "soft_iron": m.soft_iron,
            "field_uT": m.field_uT,
            "coverage": m.coverage,
            "residual_pct": m.residual_pct,
            "samples": m.samples,
        }
        if m.dip_deg is not None:
            out["magnetometer"]["dip_deg"] = m.dip_deg
    if cal.accel is not None:
        a = cal.accel
        out["accelerometer"] = {
            "offset_m_s2": a.offset,
            "matrix": a.matrix,
            "gravity_m_s2": a.gravity,
            "residual_m_s2": a.residual,
            "poses": len(a.poses),
        }
    if cal.gyro is not None:
        g = cal.gyro
        out["gyroscope"] = {"bias_rad_s": g.bias, "samples": g.samples, "noise_rad_s": g.noise}
        if g.temp_ref is not None:
            out["gyroscope"]["temp_ref_C"] = g.temp_ref
            out["gyroscope"]["temp_coeffs"] = g.temp_coeffs
            if g.temp_range is not None:
                out["gyroscope"]["temp_range_C"] = list(g.temp_range)
    if cal.bno055_offsets is not None:
        out["bno055"] = {"offsets": list(cal.bno055_offsets)}
    return out


def dumps(cal: CalibrationFile) -> str:
    """The TOML text :func:`save` writes (fills ``created`` with the current UTC time when
    empty); also what a log's metadata carries."""
    if not cal.created:
        cal.created = _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z")
    if cal.bno055_offsets is not None and len(cal.bno055_offsets) != BNO055_OFFSET_BYTES:
        raise ValueError(f"bno055_offsets must be {BNO055_OFFSET_BYTES} bytes, got {len(cal.bno055_offsets)}")
    lines = ["# gimbalkit calibration file (gimbalkit.calibration.calfile)", f"format = {FORMAT}"]
    for name, table in _tables(cal).items():
        lines += ["", f"[{name}]"] + [f"{k} = {_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def save(path, cal: CalibrationFile) -> Path:
    """Write ``cal`` to ``path`` (TOML); fills ``created`` with the current UTC time when empty.

    Returns
    -------
    pathlib.Path
        The path written.

    Raises
    ------
    ConfigError
        The file cannot be written.
    """
    path = Path(path)
    text = dumps(cal)
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot write the calibration file: {exc.strerror or exc}") from None
    return path


class _Reader:
    def __init__(self, path: Path, data: dict):
        self.path, self.data = path, data

    def fail(self, key: str, why: str) -> ConfigError:
        return ConfigError(f"{self.path}: {key}: {why}")

    def table(self, name: str) -> dict | None:
        t = self.data.get(name)
        if t is not None and not isinstance(t, dict):
            raise self.fail(name, "must be a table")
        return t

    def array(self, tbl: dict, table: str, key: str, shape: tuple[int, ...], required: bool = True):
        if key not in tbl:
            if required:
                raise self.fail(f"{table}.{key}", "missing")
            return None
        try:
            a = np.asarray(tbl[key], dtype=np.float64)
        except (TypeError, ValueError):
            raise self.fail(f"{table}.{key}", f"must be numbers, got {tbl[key]!r}") from None
        if a.shape != shape and not (shape[0] == -1 and a.ndim == len(shape) and a.shape[1:] == shape[1:]):
            raise self.fail(f"{table}.{key}", f"must have shape {shape}, got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise self.fail(f"{table}.{key}", "must be finite")
        return a

    def number(self, tbl: dict, table: str, key: str, default=None):
        if key not in tbl:
            if default is None:
                raise self.fail(f"{table}.{key}", "missing")
            return default
        v = tbl[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.fail(f"{table}.{key}", f"must be a finite number, got {v!r}")
        return float(v)


def load(path) -> CalibrationFile:
    """Read and check a calibration file.

    Raises
    ------
    ConfigError
        The file is missing, not TOML, not UTF-8, of another format, or a key has the
        wrong type or shape (named as ``table.key``).
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: calibration file not found") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from None
    return loads(text, str(path))


def loads(text: str, where: str = "calibration") -> CalibrationFile:
    """Parse and check calibration-file text (as :func:`load`); errors name ``where``."""
    path = Path(where)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    r = _Reader(path, data)
    if data.get("format") != FORMAT:
        raise r.fail("format", f"must be {FORMAT} (a gimbalkit calibration file), got {data.get('format')!r}")
    known = {"format", "sensor", "magnetometer", "accelerometer", "gyroscope", "bno055"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise r.fail(unknown[0], f"unknown table or key; known: {', '.join(sorted(known))}")
    sensor = r.table("sensor") or {}
    cal = CalibrationFile(
        chip=str(sensor.get("chip", "unknown")),
        source=str(sensor.get("source", "")),
        created=str(sensor.get("created", "")),
    )
    if (t := r.table("magnetometer")) is not None:
        soft = r.array(t, "magnetometer", "soft_iron", (3, 3))
        if not np.allclose(soft, soft.T, atol=1e-9) or np.linalg.eigvalsh(0.5 * (soft + soft.T))[0] <= 0:
            raise r.fail("magnetometer.soft_iron", "must be symmetric positive definite")
        cal.mag = MagCalibration(
            hard_iron=r.array(t, "magnetometer", "hard_iron_uT", (3,)),
            soft_iron=soft,
            field_uT=r.number(t, "magnetometer", "field_uT"),
            coverage=r.number(t, "magnetometer", "coverage", 0.0),
            residual_pct=r.number(t, "magnetometer", "residual_pct", 0.0),
            samples=int(r.number(t, "magnetometer", "samples", 0.0)),
            dip_deg=r.number(t, "magnetometer", "dip_deg", math.nan),
        )
        if cal.mag.dip_deg is not None and math.isnan(cal.mag.dip_deg):
            cal.mag.dip_deg = None
    if (t := r.table("accelerometer")) is not None:
        cal.accel = AccelCalibration(
            offset=r.array(t, "accelerometer", "offset_m_s2", (3,)),
            matrix=r.array(t, "accelerometer", "matrix", (3, 3)),
            gravity=r.number(t, "accelerometer", "gravity_m_s2", 9.80665),
            residual=r.number(t, "accelerometer", "residual_m_s2", 0.0),
        )
    if (t := r.table("gyroscope")) is not None:
        coeffs = r.array(t, "gyroscope", "temp_coeffs", (-1, 3), required=False)
        temp_ref = r.number(t, "gyroscope", "temp_ref_C", math.nan)
        if (coeffs is None) != math.isnan(temp_ref):
            raise r.fail("gyroscope", "temp_ref_C and temp_coeffs go together")
        noise = r.array(t, "gyroscope", "noise_rad_s", (3,), required=False)
        cal.gyro = GyroCalibration(
            bias=r.array(t, "gyroscope", "bias_rad_s", (3,)),
            temp_ref=None if coeffs is None else temp_ref,
            temp_coeffs=np.zeros((0, 3)) if coeffs is None else coeffs.reshape(-1, 3),
            samples=int(r.number(t, "gyroscope", "samples", 0.0)),
            noise=np.zeros(3) if noise is None else noise,
        )
    if (t := r.table("bno055")) is not None:
        offs = t.get("offsets")
        if (
            not isinstance(offs, list)
            or len(offs) != BNO055_OFFSET_BYTES
            or not all(isinstance(b, int) and not isinstance(b, bool) and 0 <= b <= 255 for b in offs)
        ):
            raise r.fail("bno055.offsets", f"must be {BNO055_OFFSET_BYTES} integers 0..255")
        cal.bno055_offsets = bytes(offs)
    return cal
