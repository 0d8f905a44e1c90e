"""What any causal filter must score on BROAD with an uncalibrated magnetometer.

Issue 14 asks for the flagship, online and from nothing, to score within 1.5× of its
clean 9D figure on the eight rotation-rich trials (01 02 04 05 06 08 24 26), each with a
fresh hard and soft iron (25 µT, 12 %). The BROAD scoring (the dataset's README) counts
every sample of the movement phase from its first. This script measures how much of that
phase comes before the data could tell *any* filter where North is.

Why there is such a time. With a hard iron ``b`` the sensor reads ``m = S Rᵀ m_E + b``.
While it has not turned, every ``b`` fits the readings equally: the field it sees could
point anywhere, and so could North. A gyro-aided or ellipsoid fit locates ``b`` from the
arc the field traces as the sensor turns, and a short arc locates nothing. Until then a
filter's heading is a guess: the raw field's heading, which is all it has.

Measure, per trial:

* the guess's error: over ``--boards`` random boards (:func:`gimbalsim.board_iron.random_board`,
  the benchmark's distortion), the RMS heading error of the raw field at the movement's
  first scored sample, with the reference attitude (exact tilt, so only the heading
  counts);
* the turn: from the start of the movement phase, ``∫ |ω| dt`` over the rates above
  0.2 rad/s (the gyro's noise at rest does not count); ``t(θ)`` is when it reaches θ;
* the floor: the share ``s`` of scored samples before ``t(θ)`` costs that trial's RMSE at
  least ``√s`` times the guess's error, in expectation over boards, whatever the filter
  does afterwards. A generous bound: it assumes the heading becomes exact the instant the
  sensor has turned θ in total, about any axes, and 10° is far less turn than any fit needs.

Run (seconds)::

    .venv/bin/python benchmarks/mag_observability.py

Prints the table and writes ``benchmarks/results/mag-observability.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = REPO.parent / "shared" / "data" / "broad"
sys.path.insert(0, str(REPO / "src"))

from gimbalkit import quat  # noqa: E402
from gimbalkit.logs.broad import read_broad  # noqa: E402

sys.path.insert(0, str(REPO / "sim"))
from gimbalsim.board_iron import random_board  # noqa: E402

ROTATION_RICH = ("01", "02", "04", "05", "06", "08", "24", "26")
#: Rates below this are the gyro's noise at rest, not a turn, rad/s.
MIN_RATE = 0.2
THRESHOLDS_DEG = (10.0, 20.0, 45.0)


def turn_times(gyr: np.ndarray, rate: float, start: int, thresholds_rad) -> list[int]:
    """Sample index at which the angle turned since ``start`` (``∫ |ω| dt`` over rates
    above :data:`MIN_RATE`) first reaches each threshold (``len(gyr)`` if never).

    Parameters
    ----------
    gyr : ndarray, shape (N, 3)
        Angular rate, rad/s, sensor frame.
    rate : float
        Sample rate, Hz.
    start : int
        First sample of the movement phase.
    thresholds_rad : sequence of float
        Angles, rad.
    """
    n = np.linalg.norm(gyr, axis=1)
    use = (n > MIN_RATE) & (np.arange(len(n)) >= start)
    turned = np.cumsum(np.where(use, n, 0.0)) / rate
    out = []
    for th in thresholds_rad:
        hit = np.flatnonzero(turned >= th)
        out.append(int(hit[0]) if hit.size else len(gyr))
    return out


def guess_error_deg(mag: np.ndarray, q_ref: np.ndarray, boards: int) -> float:
    """RMS heading error, degrees, of the raw field's heading over ``boards`` random boards.

    Parameters
    ----------
    mag : ndarray, shape (3,)
        The true (lab-calibrated) field, µT, sensor frame.
    q_ref : ndarray, shape (4,)
        The reference sensor-to-ENU orientation of that sample (scalar first).
    """
    R = quat.to_matrix(q_ref)
    e_true = R @ mag
    errs = []
    for seed in range(boards):
        e_raw = R @ random_board(seed).distort(mag)
        d = math.atan2(e_raw[0], e_raw[1]) - math.atan2(e_true[0], e_true[1])
        errs.append((d + math.pi) % (2.0 * math.pi) - math.pi)
    return math.degrees(math.sqrt(float(np.mean(np.square(errs)))))


def trial_bound(path: Path, boards: int) -> dict:
    """The trial's guess error, its share of scored movement before each turn threshold,
    and the RMSE that share costs."""
    rec = read_broad(path)
    mv = np.asarray(rec.movement).ravel() > 0
    scored = mv & np.isfinite(rec.ref_quat).all(axis=1)
    start = int(np.argmax(mv))
    first = int(np.argmax(scored))
    guess = guess_error_deg(rec.mag[first], rec.ref_quat[first], boards)
    idx = turn_times(rec.gyr, rec.rate, start, [math.radians(t) for t in THRESHOLDS_DEG])
    rows = {}
    for th, i in zip(THRESHOLDS_DEG, idx):
        share = float(scored[:i].sum() / scored.sum())
        rows[f"{th:g}"] = {
            "seconds_into_movement": (i - start) / rec.rate,
            "share": share,
            "rmse_floor_deg": math.sqrt(share) * guess,
        }
    return {"trial": path.stem, "guess_error_deg": guess, "thresholds": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--data", type=Path, default=DEFAULT_DATA, help="BROAD folder (default ../shared/data/broad)"
    )
    ap.add_argument("--json", type=Path, default=REPO / "benchmarks" / "results" / "mag-observability.json")
    ap.add_argument(
        "--boards", type=int, default=500, help="random boards for the guess's error (default 500)"
    )
    args = ap.parse_args(argv)
    files = [p for p in sorted(args.data.glob("*.mat")) if p.name[:2] in ROTATION_RICH]
    if not files:
        print(
            f"error: no rotation-rich BROAD trials (01_*.mat, ...) in {args.data}; pass --data DIR",
            file=sys.stderr,
        )
        return 2
    results = [trial_bound(p, args.boards) for p in files]
    head = "trial  guess°" + "".join(f"  θ={t:g}°: s into move, share, floor°" for t in THRESHOLDS_DEG)
    print(
        "== heading unknowable before the sensor turns: 9D RMSE floor of any causal filter, fresh boards =="
    )
    print(head)
    for r in results:
        cells = "".join(
            f"  {c['seconds_into_movement']:13.1f} {100 * c['share']:6.2f}% {c['rmse_floor_deg']:6.1f}"
            for c in r["thresholds"].values()
        )
        print(f"{r['trial'][:2]:<5}  {r['guess_error_deg']:6.1f}{cells}")
    means = {
        k: float(np.mean([r["thresholds"][k]["rmse_floor_deg"] for r in results]))
        for k in results[0]["thresholds"]
    }
    print("mean         " + "".join(f"  {'':13} {'':7} {v:6.1f}" for v in means.values()))
    print("target (issue 14): 2.94° (1.5 × the clean 1.96°)")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(
        json.dumps({"trials": results, "mean_floor_deg": means, "boards": args.boards}, indent=1)
    )
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
