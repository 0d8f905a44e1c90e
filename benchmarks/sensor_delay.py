"""Time alignment of BROAD's sensors and reference, measured with the reference orientation.

Issue 15 asked whether the magnetometer (and the accelerometer) are late with respect to
the gyroscope, and whether a causal filter should re-time them with its own orientation
history. This script measures, per trial of BROAD (Laidig et al., "BROAD — A Benchmark for
Robust Inertial Orientation Estimation", Data 6(7), 2021, doi:10.3390/data6070072,
CC BY 4.0), how late each stream is against the optical reference ``opt_quat``, on the
scored samples (``movement == 1``, reference finite). A positive delay ``d`` means the
stream's sample at ``t`` describes the reference's state at ``t - d``.

* ``gyr``: the gyroscope against the reference's body rate (central difference of
  ``q_ref``, ``2 log(q_ref(t-T)⁻¹ ⊗ q_ref(t+T)) / 2T``): the shift of the linearly
  interpolated gyro that minimises their mean square difference (a constant bias removed).
* ``acc``: the accelerometer rotated into ENU with the reference shifted by ``-d``
  (slerp between samples); ``d`` minimises the variance of its horizontal part (gravity is
  vertical; a timing error adds ``d (ω × g)``). Linear acceleration that correlates with the
  rotation (translation trials, lever arms) biases it: read it on the trials of rotation
  without translation (:data:`ROTATION_TRIALS`, their median is printed apart).
* ``mag``: the same with all three components of the field in ENU (constant where the
  field is undisturbed).
* ``out``: the output lead ``L`` that minimises the flagship's 6D inclination RMSE when
  its output is extrapolated by the gyro, ``q ⊗ exp(ω L / 2)``: how far any estimate
  integrated from this gyro lags the reference (the gyro's lag less the half period its
  integration already accounts for). This is the reference's alignment, which every filter
  pays alike; the benchmark's scoring is left as the dataset defines it.
* ``rep``: the fraction of magnetometer rows equal to the previous row (a slower
  magnetometer read out at the IMU's rate).

Each delay is the minimum of a 1 ms grid refined by a parabola through its neighbours.
``--mag-compensation D1,D2,...`` (ms) also scores the flagship (9D, mean of the per-trial
RMSEs as in ``benchmarks/broad.py``) with each sample's field re-timed by ``D``: rotated by
the inverse of the gyro's rotation over the last ``D`` seconds, ``m ← R(Δ)ᵀ m`` with
``Δ = q(t-D)⁻¹ ⊗ q(t)`` from the gyro increments (causal; what a filter would do with its
own orientation history; a repeated row stays the copy of its first one, which the flagship
places with the orientation of then), beside the odd- and even-numbered trials' means. Run (about a
minute on 2 cores of an AMD EPYC)::

    nice -n 5 .venv/bin/python benchmarks/sensor_delay.py --jobs 2 --mag-compensation 0,5,8,11,15

JSON (per trial and the medians) goes to ``benchmarks/results/sensor_delay.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = REPO.parent / "shared" / "data" / "broad"
DEFAULT_JSON = REPO / "benchmarks" / "results" / "sensor_delay.json"

from gimbalkit import accuracy, filters, quat  # noqa: E402
from gimbalkit.logs.broad import read_broad  # noqa: E402

#: Shifts searched, ms (the stream's delay against the reference).
GRID_MS = np.arange(-40.0, 40.01, 1.0)
#: The trials of rotation without translation (BROAD's info: "without translation"), where
#: linear acceleration does not bias the accelerometer's figure.
ROTATION_TRIALS = ("01", "02", "04", "05", "06", "08")
#: Output leads searched, ms.
LEAD_MS = np.arange(-1.0, 6.01, 0.5)


def _shifted(q: np.ndarray, s: float) -> np.ndarray:
    """``q`` at ``t_i + s`` (``s`` in samples, fractional): slerp of its neighbours, (N, 4); NaN
    where a neighbour is missing or outside the recording."""
    n = q.shape[0]
    k = math.floor(s)
    j = np.arange(n) + k
    ok = (j >= 0) & (j + 1 < n)
    ok[ok] &= np.all(np.isfinite(q[j[ok]]), axis=1) & np.all(np.isfinite(q[j[ok] + 1]), axis=1)
    out = np.full_like(q, np.nan)
    out[ok] = quat.slerp(q[j[ok]], q[j[ok] + 1], s - k)
    return out


def _refined(grid: np.ndarray, cost: np.ndarray) -> float:
    """The grid point of least cost, refined by the parabola through it and its neighbours."""
    i = int(np.argmin(cost))
    if 0 < i < len(grid) - 1:
        c0, c1, c2 = cost[i - 1], cost[i], cost[i + 1]
        if c0 - 2.0 * c1 + c2 > 0.0:
            return float(grid[i] + 0.5 * (c0 - c2) / (c0 - 2.0 * c1 + c2) * (grid[1] - grid[0]))
    return float(grid[i])


def _reference_rate(q: np.ndarray, rate: float) -> np.ndarray:
    """Body rate of the reference by central difference, rad/s, sensor frame, (N, 3) (NaN at gaps)."""
    w = np.full((q.shape[0], 3), np.nan)
    a, b = q[:-2], q[2:]
    ok = np.all(np.isfinite(a), axis=1) & np.all(np.isfinite(b), axis=1)
    w[1:-1][ok] = quat.to_rotvec(quat.multiply(quat.conjugate(a[ok]), b[ok])) * (0.5 * rate)
    return w


def gyro_delay(gyr: np.ndarray, q_ref: np.ndarray, mask: np.ndarray, rate: float) -> float:
    """Delay of the gyroscope against the reference's body rate, ms (module docstring)."""
    w_ref = _reference_rate(q_ref, rate)
    n = gyr.shape[0]
    cost = []
    for d in GRID_MS:
        s = d * 1e-3 * rate  # the gyro at t + d describes the reference at t
        k = math.floor(s)
        j = np.arange(n) + k
        ok = (j >= 0) & (j + 1 < n)
        g = np.full_like(gyr, np.nan)
        g[ok] = (1.0 - (s - k)) * gyr[j[ok]] + (s - k) * gyr[j[ok] + 1]
        e = g - w_ref
        m = mask & np.all(np.isfinite(e), axis=1)
        e = e[m] - np.mean(e[m], axis=0)
        cost.append(np.mean(np.sum(e * e, axis=1)))
    return _refined(GRID_MS, np.array(cost))


def earth_frame_delay(v: np.ndarray, q_ref: np.ndarray, mask: np.ndarray, rate: float, axes: slice) -> float:
    """Delay of a sensor-frame vector stream against the reference, ms: the ``d`` whose
    reference ``q_ref(t - d)`` makes the ``axes`` of ``v`` in ENU vary least (module docstring)."""
    cost = []
    for d in GRID_MS:
        q = _shifted(q_ref, -d * 1e-3 * rate)
        m = mask & np.all(np.isfinite(q), axis=1)
        e = quat.rotate(q[m], v[m])[:, axes]
        e = e - np.mean(e, axis=0)
        cost.append(np.mean(np.sum(e * e, axis=1)))
    return _refined(GRID_MS, np.array(cost))


def output_lag(q_est: np.ndarray, gyr: np.ndarray, q_ref: np.ndarray, movement) -> tuple[float, float, float]:
    """The lead ``L`` (ms) minimising the inclination RMSE of ``q_est ⊗ exp(ω L / 2)``, with
    that RMSE and the one without a lead, °."""
    inc = []
    for lead in LEAD_MS:
        q = quat.multiply(q_est, quat.from_rotvec(gyr * (lead * 1e-3)))
        inc.append(accuracy.score(q, q_ref, movement, remove_heading=True).inclination_rmse_deg)
    i = int(np.argmin(inc))
    return float(LEAD_MS[i]), float(inc[i]), float(inc[int(np.flatnonzero(LEAD_MS == 0.0)[0])])


def retimed(v: np.ndarray, gyr: np.ndarray, rate: float, delay: float) -> np.ndarray:
    """Each sample of ``v`` (N, 3) brought forward by ``delay`` s: ``R(Δ)ᵀ v`` with
    ``Δ = q(t - delay)⁻¹ ⊗ q(t)`` the gyro's rotation over the last ``delay``, sensor frame
    (each rate held over the step that ends at its sample, the oldest step in part)."""
    n = gyr.shape[0]
    delta = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    steps = delay * rate
    j = 0
    while j < steps:
        w = np.zeros_like(gyr)
        w[j:] = gyr[: n - j]
        delta = quat.multiply(quat.from_rotvec(w * (min(1.0, steps - j) / rate)), delta)
        j += 1
    return quat.rotate(quat.conjugate(delta), v)


def measure(task) -> dict:
    """Delays and repeated-row fraction of one trial (runs in a worker process)."""
    path, compensation = task
    rec = read_broad(path)
    mask = (np.asarray(rec.movement).reshape(-1) != 0) & np.all(np.isfinite(rec.ref_quat), axis=1)
    held = np.all(np.diff(rec.mag, axis=0) == 0.0, axis=1)  # row i + 1 repeats row i
    q6 = filters.create("robust", rec.rate).run(rec.gyr, rec.acc, None)
    lead, inc_lead, inc0 = output_lag(q6, rec.gyr, rec.ref_quat, rec.movement)
    out = {
        "trial": rec.name,
        "rms_rate_dps": float(np.degrees(np.sqrt(np.mean(np.sum(rec.gyr[mask] ** 2, axis=1))))),
        "gyr_ms": gyro_delay(rec.gyr, rec.ref_quat, mask, rec.rate),
        "acc_ms": earth_frame_delay(rec.acc, rec.ref_quat, mask, rec.rate, slice(0, 2)),
        "mag_ms": earth_frame_delay(rec.mag, rec.ref_quat, mask, rec.rate, slice(0, 3)),
        "out_ms": lead,
        "incl6d_deg": inc0,
        "incl6d_lead_deg": inc_lead,
        "mag_repeated": float(np.mean(held)),
        "mag_compensation": {},
    }
    repeated = np.flatnonzero(held) + 1
    for d in compensation:
        m = retimed(rec.mag, rec.gyr, rec.rate, d * 1e-3)
        for i in repeated:  # a repeat stays the copy of its first row (the flagship places it)
            m[i] = m[i - 1]
        q = filters.create("robust", rec.rate).run(rec.gyr, rec.acc, m)
        out["mag_compensation"][f"{d:g}"] = accuracy.score(q, rec.ref_quat, rec.movement).total_rmse_deg
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--trials", help="comma-separated trial numbers, e.g. 01,06 (default: all)")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--mag-compensation", default="", help="comma-separated re-timing delays, ms")
    ap.add_argument("--json", type=Path, default=DEFAULT_JSON)
    args = ap.parse_args(argv)
    files = sorted(args.data.glob("*.mat"))
    if args.trials:
        files = [f for f in files if f.name[:2] in args.trials.split(",")]
    if not files:
        print(f"no BROAD trials in {args.data}", file=sys.stderr)
        return 1
    comp = [float(x) for x in args.mag_compensation.split(",") if x]
    tasks = [(f, comp) for f in files]
    if args.jobs > 1:
        with multiprocessing.Pool(args.jobs) as pool:
            rows = pool.map(measure, tasks)
    else:
        rows = [measure(t) for t in tasks]

    print("Delay against the optical reference, ms (positive: the stream is late); out = the")
    print("output lead that minimises the flagship's 6D inclination, with that inclination, °")
    head = ("°/s", "gyr", "acc", "mag", "mag-gyr", "out")
    print(f"{'trial':<44}" + "".join(f" {h:>7}" for h in head) + f" {'incl→lead':>12} {'rep':>5}")
    for r in rows:
        cols = (r["gyr_ms"], r["acc_ms"], r["mag_ms"], r["mag_ms"] - r["gyr_ms"], r["out_ms"])
        incl = f"{r['incl6d_deg']:5.3f}→{r['incl6d_lead_deg']:5.3f}"
        print(
            f"{r['trial']:<44} {r['rms_rate_dps']:7.0f}"
            + "".join(f" {c:7.1f}" for c in cols)
            + f" {incl:>12} {r['mag_repeated']:5.2f}"
        )
    keys = ("gyr_ms", "acc_ms", "mag_ms", "out_ms")
    med = {k: float(np.median([r[k] for r in rows])) for k in keys}
    med["mag_minus_gyr_ms"] = float(np.median([r["mag_ms"] - r["gyr_ms"] for r in rows]))
    rotation = [r["acc_ms"] for r in rows if r["trial"][:2] in ROTATION_TRIALS]
    if rotation:  # the accelerometer's figure is biased by linear acceleration elsewhere
        med["acc_rotation_ms"] = float(np.median(rotation))
    print("median: " + ", ".join(f"{k} {v:.1f}" for k, v in med.items()))
    if comp:
        print("\nFlagship 9D (mean of per-trial RMSE, °) with the field re-timed by D ms (gyro increments):")
        odd = np.array([int(r["trial"][:2]) % 2 == 1 for r in rows])
        for d in comp:
            e = np.array([r["mag_compensation"][f"{d:g}"] for r in rows])
            halves = f"odd trials {e[odd].mean():.3f}, even {e[~odd].mean():.3f}"
            print(f"  D {d:5.1f}: all {e.mean():.3f}, {halves}")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"trials": rows, "median": med}, indent=1))
    print(f"\nJSON: {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
