"""``gimbalkit calibrate mag|accel|gyro``: a guided calibration on the live sensor (or a log).

The command reads the source's raw samples for ``--duration`` seconds of sensor time (or
until Ctrl-C), shows what is still missing and how to move next, fits the calibration
with :mod:`gimbalkit.calibration`, prints the figures and a verdict against the
thresholds of :mod:`gimbalkit.calibration.quality`, and writes the calibration file
(``--out``; tables already in that file for the other sensors are kept). A *retry*
verdict writes nothing unless ``--force``; the exit status is 0 for a written file, 1
for a retry or a fit the data cannot support, 2 for bad arguments or a device error.

On a terminal the display is redrawn in place twice a second: the map of the 100
equal-area regions of the sphere of field directions (``#`` seen, ``.`` missing; rows
from the north cap to the south cap, as :mod:`gimbalkit.calibration.coverage` lays them
out), the prompt, and a progress bar. When stdout is not a terminal, one plain line is
printed every five seconds of sensor time.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

KINDS = ("mag", "accel", "gyro")
#: Default collection time per kind, s of sensor time.
DEFAULT_DURATION_S = {"mag": 60.0, "accel": 90.0, "gyro": 30.0}
#: Seconds without a sample before the live source counts as silent.
SILENCE_S = 5.0
#: Non-terminal output: one line per this many seconds of sensor time.
PLAIN_EVERY_S = 5.0

DESCRIPTION = """\
Calibrate a sensor and write a calibration file (TOML) that rig.toml names with
[source] calibration = "cal.toml".
  mag    tumble the sensor slowly through every orientation (a figure-8 in all
         directions), away from steel and magnets; the map shows what is missing.
  accel  hold the sensor still for 2 s in 12 or more orientations spread over all sides.
  gyro   leave the sensor still (warm it up meanwhile for a temperature model).
Thresholds of the good/retry verdict: gimbalkit.calibration.quality."""

PROMPT_AXIS = {
    "+x": "the sensor's +x axis",
    "-x": "the sensor's -x axis",
    "+y": "the sensor's +y axis",
    "-y": "the sensor's -y axis",
    "+z": "the sensor's +z axis",
    "-z": "the sensor's -z axis",
}


def register(subparsers) -> None:
    """Add the ``calibrate`` subcommand to the top-level parser."""
    import argparse

    p = subparsers.add_parser(
        "calibrate",
        help="guided magnetometer / accelerometer / gyro calibration",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("kind", choices=KINDS, help="the sensor to calibrate")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--source", metavar="URI", help="live source, e.g. serial:/dev/ttyUSB0, i2c:1/bno055")
    src.add_argument("--from-log", type=Path, metavar="FILE", help="fit from a recording (.mcap, .csv, .mat)")
    p.add_argument("--out", type=Path, required=True, metavar="CAL.toml", help="calibration file to write")
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="seconds of data to collect (default mag 60, accel 90, gyro 30)",
    )
    p.add_argument("--plot", type=Path, metavar="FILE.png", help="draw raw and calibrated data and coverage")
    p.add_argument(
        "--field-ut",
        type=float,
        default=None,
        metavar="B",
        help="mag: local field strength (World Magnetic Model), µT; scales the result to it",
    )
    p.add_argument("--gravity", type=float, default=9.80665, help="accel: local gravity, m/s²")
    p.add_argument(
        "--inertial",
        choices=("auto", "on", "off"),
        default="auto",
        help="mag: refine on the field's world direction with the gyro and accelerometer "
        "(auto: only when --out already holds an accelerometer calibration, which is applied "
        "first; an uncalibrated accelerometer's tilt errors bend the fit)",
    )
    p.add_argument("--force", action="store_true", help="write the file even when the verdict is retry")
    p.set_defaults(func=run)


# --------------------------------------------------------------------------- display


def coverage_map(counts) -> list[str]:
    """The 100 equal-area regions as six text rows, ``#`` for a region with data, ``.`` without.

    Parameters
    ----------
    counts : array_like, shape (100,)
        Samples per region (:func:`gimbalkit.calibration.coverage.region_counts`).

    Returns
    -------
    list of str
        North cap, north 43–79°, north 0–43°, south 0–43°, south 43–79°, south cap; the
        band rows run once round in longitude.
    """
    c = np.asarray(counts)
    if c.shape != (100,):
        raise ValueError(f"counts must have shape (100,), got {c.shape}")

    def cells(a):
        return "".join("#" if v > 0 else "." for v in a)

    n, s = c[:50], c[50:]
    return [
        f"  N pole      {cells(n[:1])}",
        f"  N 43-79°    {cells(n[1:16])}",
        f"  N 0-43°     {cells(n[16:50])}",
        f"  S 0-43°     {cells(s[16:50])}",
        f"  S 43-79°    {cells(s[1:16])}",
        f"  S pole      {cells(s[:1])}",
    ]


def progress_bar(fraction: float, width: int = 30) -> str:
    """``[######........]  40%`` for ``fraction`` in [0, 1]."""
    f = min(1.0, max(0.0, fraction))
    k = int(round(f * width))
    return f"[{'#' * k}{'.' * (width - k)}] {f:4.0%}"


def _mag_directions(mag: np.ndarray) -> np.ndarray:
    """Field directions for the live display: raw minus a running centre (the mid-range
    per axis, the usual first guess at the hard iron before any fit)."""
    centre = 0.5 * (mag.max(axis=0) + mag.min(axis=0))
    d = mag - centre
    return d[np.linalg.norm(d, axis=1) > 1e-9]


def mag_guidance(mag: np.ndarray) -> tuple[np.ndarray, list[str], str]:
    """Region counts, missing sensor axes and the next prompt for raw field samples (N, 3)."""
    from gimbalkit.calibration.coverage import missing_axes, region_counts

    mag = mag[np.all(np.isfinite(mag), axis=1)]
    if len(mag) < 10:
        return np.zeros(100, dtype=np.int64), list(PROMPT_AXIS), "start turning the sensor slowly"
    d = _mag_directions(mag)
    counts = region_counts(d) if len(d) else np.zeros(100, dtype=np.int64)
    missing = missing_axes(d) if len(d) else list(PROMPT_AXIS)
    if missing:
        prompt = f"turn so that {PROMPT_AXIS[missing[0]]} points along the field (north and down)"
    elif np.count_nonzero(counts) < 85:
        prompt = "all axes seen; keep tumbling through the in-between orientations (the dots)"
    else:
        prompt = "coverage complete; keep going until the bar is full or press Ctrl-C"
    return counts, missing, prompt


def accel_guidance(acc: np.ndarray, gyr: np.ndarray | None, rate: float) -> tuple[int, list[str], str]:
    """Distinct still poses so far, gravity directions not yet visited, the next prompt."""
    from gimbalkit.calibration.accelerometer import distinct_poses
    from gimbalkit.calibration.coverage import missing_axes
    from gimbalkit.calibration.rest import still_intervals

    if len(acc) < max(3, int(rate)):
        return 0, list(PROMPT_AXIS), "hold the sensor still, flat, for 2 s"
    iv = still_intervals(acc, rate, gyr)
    poses = np.array([acc[a:b].mean(axis=0) for a, b in iv]).reshape(-1, 3)
    distinct = distinct_poses(poses) if len(poses) else 0
    missing = missing_axes(poses) if len(poses) else list(PROMPT_AXIS)
    if missing:
        prompt = f"hold still for 2 s with {PROMPT_AXIS[missing[0]]} pointing up"
    else:
        prompt = "hold still for 2 s in another orientation, tilted between the axes"
    return distinct, missing, prompt


@dataclass
class _Data:
    t: list = field(default_factory=list)
    gyr: list = field(default_factory=list)
    acc: list = field(default_factory=list)
    mag: list = field(default_factory=list)
    temp: list = field(default_factory=list)

    def arrays(self):
        t = np.asarray(self.t, dtype=np.float64)
        gyr = np.asarray(self.gyr, dtype=np.float64).reshape(-1, 3)
        acc = np.asarray(self.acc, dtype=np.float64).reshape(-1, 3)
        mag = np.asarray(self.mag, dtype=np.float64).reshape(-1, 3) if self.mag else None
        temp = np.asarray(self.temp, dtype=np.float64)
        if temp.size == 0 or not np.any(np.isfinite(temp)):
            temp = None
        return t, gyr, acc, mag, temp


class _Screen:
    """Redraws a block of lines in place on a terminal; prints plain lines otherwise."""

    def __init__(self, stream):
        self.stream = stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.lines = 0
        self.last_plain = -math.inf

    def draw(self, lines: list[str], t: float, plain: str) -> None:
        if self.tty:
            out = f"\x1b[{self.lines}F\x1b[J" if self.lines else ""
            self.stream.write(out + "\n".join(lines) + "\n")
            self.stream.flush()
            self.lines = len(lines)
        elif t - self.last_plain >= PLAIN_EVERY_S:
            self.last_plain = t
            self.stream.write(plain + "\n")
            self.stream.flush()


def _status(kind: str, d: _Data, rate: float, elapsed: float, duration: float) -> tuple[list[str], str]:
    t, gyr, acc, mag, _temp = d.arrays()
    bar = progress_bar(elapsed / duration)
    head = f"{kind}: {elapsed:5.1f} / {duration:.0f} s  {len(t)} samples  {bar}"
    if kind == "mag":
        if mag is None:
            return [head, "  no magnetometer in the samples"], head + "  no magnetometer"
        counts, missing, prompt = mag_guidance(mag)
        cov = np.count_nonzero(counts) / 100
        lines = [head, f"  coverage {cov:.0%} (need 85%)  missing axes: {', '.join(missing) or 'none'}"]
        lines += coverage_map(counts) + [f"  > {prompt}"]
        return lines, f"{head}  coverage {cov:.0%}  missing: {', '.join(missing) or 'none'}  > {prompt}"
    if kind == "accel":
        poses, missing, prompt = accel_guidance(acc, gyr, rate)
        lines = [head, f"  still poses {poses} (need 12)  not yet up: {', '.join(missing) or 'none'}"]
        lines.append(f"  > {prompt}")
        return lines, f"{head}  poses {poses}  not yet up: {', '.join(missing) or 'none'}  > {prompt}"
    moving = len(gyr) > 0 and math.degrees(float(np.linalg.norm(gyr[-1] - np.median(gyr, axis=0)))) > 10.0
    prompt = "the sensor moves: keep it still" if moving else "keep the sensor still"
    return [head, f"  > {prompt}"], f"{head}  > {prompt}"


def collect_live(uri: str, kind: str, duration: float, stream=None):
    """Read raw samples from the source ``uri`` for ``duration`` s of sensor time (or until
    Ctrl-C), drawing the guidance on ``stream``.

    Returns
    -------
    (arrays, info, rate, bno055_offsets)
        ``(t, gyr, acc, mag, temp)`` as from a recording, the source's
        :class:`~gimbalkit.devices.source.SourceInfo`, its sample rate (Hz) and, for a
        BNO055, the chip's own 22 calibration bytes (else None).

    Raises
    ------
    DeviceError
        The source stays silent for :data:`SILENCE_S`.
    """
    from gimbalkit.devices import open_source
    from gimbalkit.errors import DeviceError

    stream = sys.stdout if stream is None else stream
    screen = _Screen(stream)
    d = _Data()
    src = open_source(uri)
    with src:
        rate = float(src.info.rate_hz or 0.0)
        t0 = None
        last_rx = time.monotonic()
        next_draw = 0.0
        try:
            while True:
                try:
                    batch = src.read(timeout=0.25)
                except EOFError:  # a finite source (log:) ended
                    break
                now = time.monotonic()
                if batch:
                    last_rx = now
                elif now - last_rx > SILENCE_S:
                    raise DeviceError(f"{uri}: no samples for {SILENCE_S:.0f} s")
                for s in batch:
                    if t0 is None:
                        t0 = s.t
                    d.t.append(s.t)
                    d.gyr.append(s.gyr)
                    d.acc.append(s.acc)
                    if s.mag is not None:
                        d.mag.append(s.mag)
                    d.temp.append(math.nan if s.temp is None else s.temp)
                elapsed = 0.0 if t0 is None else d.t[-1] - t0
                if not rate and len(d.t) > 10:
                    rate = (len(d.t) - 1) / max(elapsed, 1e-9)
                if now >= next_draw or elapsed >= duration:
                    next_draw = now + 0.5
                    lines, plain = _status(kind, d, rate or 100.0, elapsed, duration)
                    if (chip_line := _bno055_status_line(src)) is not None:
                        lines.append(chip_line)
                        plain += " " + chip_line.strip()
                    screen.draw(lines, elapsed, plain)
                if elapsed >= duration:
                    break
        except KeyboardInterrupt:
            stream.write("stopped: fitting what was collected\n")
        info = src.info
        arrays = d.arrays()
        offsets = _bno055_offsets(src, stream)
    if arrays[3] is not None and len(arrays[3]) != len(arrays[0]):
        arrays = (*arrays[:3], None, arrays[4])  # mag on only some samples: not a 9-axis stream
    return arrays, info, rate, offsets


def _bno055_offsets(src, stream) -> bytes | None:
    """The BNO055's own 22-byte profile when ``src`` reads one (in CONFIG mode and back,
    before the source closes: a reopen would reset the chip and lose what it learnt);
    None, with a note on ``stream``, while the chip reports its calibration incomplete."""
    driver = getattr(src, "driver", None)
    if driver is None or getattr(driver, "chip", "") != "BNO055":
        return None
    offsets, status = driver.calibration_profile()
    levels = f"sys/gyr/acc/mag {status.sys}/{status.gyr}/{status.acc}/{status.mag}"
    if not status.complete(mag=driver.has_mag):
        stream.write(
            f"BNO055 CALIB_STAT {levels}: its own profile is incomplete and is not stored "
            "(keep moving it until every level reads 3, then calibrate again)\n"
        )
        return None
    stream.write(f"BNO055 profile ({levels}): {offsets.describe()}\n")
    return offsets.to_bytes()


def _bno055_status_line(src) -> str | None:
    driver = getattr(src, "driver", None)
    if driver is None or getattr(driver, "chip", "") != "BNO055":
        return None
    st = driver.calibration_status()
    return f"  BNO055 CALIB_STAT sys/gyr/acc/mag {st.sys}/{st.gyr}/{st.acc}/{st.mag} (3 = calibrated)"


# --------------------------------------------------------------------------- fitting


def _fit(kind: str, arrays, rate: float, args):
    from gimbalkit.calibration import allan_deviation, fit_accelerometer, fit_gyro_bias, fit_magnetometer
    from gimbalkit.calibration.quality import judge_accelerometer, judge_gyroscope, judge_magnetometer
    from gimbalkit.errors import ConfigError

    t, gyr, acc, mag, temp = arrays
    if kind == "mag":
        if mag is None:
            raise ConfigError("the source has no magnetometer: nothing to calibrate")
        inertial = args.inertial == "on" or (args.inertial == "auto" and args.accel_calibrated)
        cal = fit_magnetometer(
            mag,
            gyr=gyr if inertial else None,
            acc=acc,
            rate=rate if inertial else None,
            field_uT=args.field_ut,
        )
        return cal, judge_magnetometer(cal, field_fixed=args.field_ut is not None), None
    if kind == "accel":
        acal = fit_accelerometer(acc, rate=rate, gyr=gyr, gravity=args.gravity)
        return acal, judge_accelerometer(acal), None
    use_temp = temp is not None and np.all(np.isfinite(temp)) and float(np.ptp(temp)) >= 2.0
    gcal = fit_gyro_bias(gyr, rate=rate, temp=temp if use_temp else None)
    allan = allan_deviation(gyr - gcal.bias_at(temp if use_temp else None), rate) if len(gyr) >= 9 else None
    return gcal, judge_gyroscope(gcal, rate), allan


def _pre_calibrated(arrays, out: Path, kind: str):
    """``arrays`` with the other sensors' calibrations already in ``out`` applied (a mag fit
    then sees a calibrated accelerometer and gyro), and whether the accelerometer was."""
    from gimbalkit.calibration import load

    if not out.exists():
        return arrays, False
    existing = load(out)
    t, gyr, acc, mag, temp = arrays
    if kind != "gyro" and existing.gyro is not None:
        gyr = existing.gyro.apply(
            gyr, temp if existing.gyro.temp_ref is not None and temp is not None else None
        )
    if kind != "accel" and existing.accel is not None:
        acc = existing.accel.apply(acc)
    return (t, gyr, acc, mag, temp), existing.accel is not None


def _report(kind: str, cal, verdict, allan) -> list[str]:
    lines = []
    if kind == "mag":
        lines += [
            f"hard iron      {np.array2string(cal.hard_iron, precision=2)} µT",
            "soft iron      "
            + np.array2string(cal.soft_iron, precision=4).replace("\n", "\n               "),
            f"field          {cal.field_uT:.2f} µT",
            f"coverage       {cal.coverage:.0%}",
            f"residual       {cal.residual_pct:.2f} %",
            f"samples        {cal.samples} ({cal.outliers} outliers, {cal.dropped_nan} NaN rows dropped)",
            f"method         {cal.method}",
        ]
        if cal.dip_deg is not None:
            lines.append(f"dip            {cal.dip_deg:.1f}°")
    elif kind == "accel":
        lines += [
            f"offset         {np.array2string(cal.offset, precision=4)} m/s²",
            "matrix         " + np.array2string(cal.matrix, precision=4).replace("\n", "\n               "),
            f"poses          {verdict.figures['poses']} distinct ({len(cal.poses)} still intervals)",
            f"residual       {cal.residual:.4f} m/s²",
        ]
    else:
        lines += [
            f"bias           {np.array2string(np.degrees(cal.bias), precision=4)} °/s"
            + (f" at {cal.temp_ref:.1f} °C" if cal.temp_ref is not None else ""),
            f"noise          {np.array2string(np.degrees(cal.noise), precision=4)} °/s",
            f"still          {verdict.figures['seconds']:.1f} s ({cal.samples} samples)",
        ]
        if cal.temp_ref is not None and len(cal.temp_coeffs):
            lines.append(
                f"bias/temp      {np.array2string(np.degrees(cal.temp_coeffs[0]), precision=5)} °/s/°C "
                f"over {cal.temp_range[0]:.1f}–{cal.temp_range[1]:.1f} °C"
            )
        if allan is not None:
            arw = np.degrees(allan.angle_random_walk) * 60.0
            bi = np.degrees(allan.bias_instability) * 3600.0
            lines.append(f"angle RW       {np.array2string(arw, precision=3)} °/√h")
            lines.append(f"bias instab.   {np.array2string(bi, precision=2)} °/h")
    lines.append(f"verdict        {verdict.word.upper()}")
    lines += [f"  - {r}" for r in verdict.reasons]
    return lines


def _merged(out: Path, kind: str, cal, chip: str, source: str, bno055_offsets):
    """The calibration file to write: ``out``'s other tables kept, this kind replaced."""
    from gimbalkit.calibration import CalibrationFile, load

    existing = load(out) if out.exists() else CalibrationFile()
    kept = [
        p
        for p in existing.parts()
        if p != {"mag": "magnetometer", "accel": "accelerometer"}.get(kind, "gyroscope")
    ]
    if kept and existing.source and existing.source != source:
        print(
            f"gimbalkit calibrate: warning: {out} holds {', '.join(kept)} fitted on {existing.source}; "
            f"kept beside this fit on {source} (use another --out for another sensor)",
            file=sys.stderr,
        )
    existing.chip, existing.source, existing.created = chip, source, ""
    setattr(existing, {"mag": "mag", "accel": "accel", "gyro": "gyro"}[kind], cal)
    if bno055_offsets is not None:
        existing.bno055_offsets = bno055_offsets
    return existing


def plot_calibration(path: Path, kind: str, arrays, cal, rate: float) -> None:
    """Draw the raw and calibrated data (and the magnetometer's coverage) to an image.

    mag: the raw field with the fitted ellipsoid's principal sections, and the calibrated
    field with the sphere of radius ``field_uT``, each as x–y, x–z and y–z projections, and
    the calibrated directions over the 100 regions (latitude against longitude). accel:
    the still poses raw and calibrated with the circle of radius g. gyro: the rate with its
    bias model, and the Allan deviation.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _t, gyr, acc, mag, temp = arrays
    pairs = ((0, 1), (0, 2), (1, 2))
    names = "xyz"
    circle = np.linspace(0.0, 2.0 * math.pi, 200)
    if kind in ("mag", "accel"):
        if kind == "mag":
            raw = mag[np.all(np.isfinite(mag), axis=1)]
            calibrated, radius, unit = cal.apply(raw), cal.field_uT, "µT"
            inv, centre = np.linalg.inv(cal.soft_iron), cal.hard_iron
        else:
            raw = cal.poses
            calibrated, radius, unit = cal.apply(raw), cal.gravity, "m/s²"
            inv, centre = np.linalg.inv(cal.matrix), cal.offset
        fig, axes = plt.subplots(2, 4 if kind == "mag" else 3, figsize=(15 if kind == "mag" else 11, 7))
        for k, (i, j) in enumerate(pairs):
            ring = np.zeros((circle.size, 3))
            ring[:, i], ring[:, j] = radius * np.cos(circle), radius * np.sin(circle)
            ell = ring @ inv.T + centre  # the calibrated sphere's section, mapped back to raw
            a = axes[0, k]
            a.plot(raw[:, i], raw[:, j], ".", ms=1.5 if kind == "mag" else 5, alpha=0.5, label="raw")
            a.plot(ell[:, i], ell[:, j], "r-", lw=1, label="fitted ellipsoid")
            a.set_title(f"raw {names[i]}-{names[j]} ({unit})")
            a.set_aspect("equal", "datalim")
            b = axes[1, k]
            b.plot(calibrated[:, i], calibrated[:, j], ".", ms=1.5 if kind == "mag" else 5, alpha=0.5)
            b.plot(ring[:, i], ring[:, j], "g-", lw=1, label="sphere")
            b.set_title(f"calibrated {names[i]}-{names[j]} ({unit})")
            b.set_aspect("equal", "datalim")
        axes[0, 0].legend(fontsize=7, loc="upper right")
        if kind == "mag":
            d = calibrated / np.linalg.norm(calibrated, axis=1, keepdims=True)
            lat = np.degrees(np.arcsin(np.clip(d[:, 2], -1, 1)))
            lon = np.degrees(np.mod(np.arctan2(d[:, 1], d[:, 0]), 2 * math.pi))
            c = axes[0, 3]
            c.plot(lon, lat, ".", ms=1, alpha=0.4)
            for b in (78.52, 42.84, 0.0, -42.84, -78.52):
                c.axhline(b, color="0.6", lw=0.5)
            c.set_xlim(0, 360)
            c.set_ylim(-90, 90)
            c.set_title(f"coverage {cal.coverage:.0%} (calibrated directions)")
            c.set_xlabel("longitude (°)")
            c.set_ylabel("latitude (°)")
            h = axes[1, 3]
            h.hist(np.linalg.norm(calibrated, axis=1), bins=60)
            h.set_title(f"|m_cal| (residual {cal.residual_pct:.2f} %)")
    else:
        fig, axes = plt.subplots(1, 2, figsize=(12, 4))
        t = np.arange(len(gyr)) / rate
        for k in range(3):
            axes[0].plot(t, np.degrees(gyr[:, k]), lw=0.5, label=f"{names[k]}")
        bias = cal.bias_at(temp if cal.temp_ref is not None else None)
        axes[0].plot(t, np.degrees(np.broadcast_to(bias, gyr.shape)), "k-", lw=1)
        axes[0].set_title("rate and bias model (°/s)")
        axes[0].set_xlabel("time (s)")
        axes[0].legend(fontsize=7)
        from gimbalkit.calibration import allan_deviation

        ad = allan_deviation(gyr - bias, rate)
        axes[1].loglog(ad.tau, np.degrees(ad.adev))
        axes[1].set_title("Allan deviation (°/s)")
        axes[1].set_xlabel("τ (s)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def run(args) -> int:
    """Entry point of ``gimbalkit calibrate``; returns the exit code."""
    from gimbalkit.calibration import save
    from gimbalkit.calibration.coverage import InsufficientCoverage
    from gimbalkit.errors import GimbalkitError

    prog = "gimbalkit calibrate"
    duration = args.duration if args.duration is not None else DEFAULT_DURATION_S[args.kind]
    if not (math.isfinite(duration) and duration > 0):
        print(f"{prog}: error: --duration must be a positive number of seconds", file=sys.stderr)
        return 2
    try:
        if args.from_log is not None:
            from gimbalkit.devices.calibrated import recorded_calibration
            from gimbalkit.logs.recording import read_recording

            rec = read_recording(args.from_log)
            gyr, acc, mag = rec.gyr, rec.acc, rec.mag
            recorded = recorded_calibration(args.from_log)
            if recorded is not None:  # recorded through a calibrated source: fit the raw samples
                gyr, acc, mag = recorded.unapply(gyr, acc, mag)
                print(f"{args.kind}: the log's own calibration ({', '.join(recorded.parts())}) undone first")
            arrays = (rec.t, gyr, acc, mag, None)
            rate, chip, source, offsets = rec.rate, "unknown", f"log:{args.from_log}", None
            print(f"{args.kind}: {len(rec)} samples at {rate:g} Hz from {args.from_log}")
        else:
            arrays, info, rate, offsets = collect_live(args.source, args.kind, duration)
            chip, source = info.chip, args.source
            if len(arrays[0]) == 0:
                print(f"{prog}: error: {args.source}: no samples", file=sys.stderr)
                return 2
        arrays, args.accel_calibrated = _pre_calibrated(arrays, args.out, args.kind)
        cal, verdict, allan = _fit(args.kind, arrays, rate, args)
    except InsufficientCoverage as exc:
        print(f"{prog}: cannot fit: {exc}", file=sys.stderr)
        if exc.missing:
            print(f"{prog}: missing directions: {', '.join(exc.missing)}; verdict RETRY", file=sys.stderr)
        return 1
    except (GimbalkitError, OSError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except ValueError as exc:  # the fits' own argument and data checks
        print(f"{prog}: cannot fit: {exc}; verdict RETRY", file=sys.stderr)
        return 1
    print("\n".join(_report(args.kind, cal, verdict, allan)))
    code = 0
    try:
        if args.plot is not None:
            try:
                plot_calibration(args.plot, args.kind, arrays, cal, rate)
                print(f"wrote {args.plot}", file=sys.stderr)
            except ImportError:
                print(
                    f"{prog}: error: --plot needs matplotlib (pip install 'gimbalkit[plot]')", file=sys.stderr
                )
                code = 2
        if not verdict.good and not args.force:
            print(
                f"{prog}: verdict RETRY: {args.out} not written (--force writes it anyway)", file=sys.stderr
            )
            return 1
        save(args.out, _merged(args.out, args.kind, cal, chip, source, offsets))
    except (GimbalkitError, OSError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    print(
        f"wrote {args.out}" + (" (with the BNO055's own offsets)" if offsets is not None else ""),
        file=sys.stderr,
    )
    return code if verdict.good else 1
