"""Magnetometer calibration: our fit against a plain algebraic ellipsoid fit on the same data.

For each scenario, ``--trials`` random boards (hard iron up to ±25 µT per axis, symmetric
soft iron up to ±12 % per entry, as in :func:`gimbalsim.board_iron.random_board` but drawn
per entry) distort a tumble of known orientations; white noise and, where named, outliers
are added. Both fits see the same raw samples:

* ``ours`` — :func:`gimbalkit.calibration.fit_magnetometer` (ellipsoid-specific start,
  geometric refinement, outlier rejection);
* ``plain`` — :func:`gimbalkit.calibration.algebraic_fit` (unit-norm 10-coefficient fit on
  centred, scaled data), its shape scaled to the mean field like ours.

Figures per scenario (mean over trials): hard-iron error ‖b̂ − b‖ (µT), shape error
‖Â − A‖_F/‖A‖_F on the rotation-invariant ``A = WᵀW/B²``, direction error (the RMS angle
between corrected and true field directions after removing the best rotation, degrees;
the rotation is what a magnetometer-only fit cannot see) of the noise-free readings put
through each fit, failures, and time per fit.

Usage::

    .venv/bin/python benchmarks/calibration.py                 # all scenarios, 20 boards each
    .venv/bin/python benchmarks/calibration.py --trials 5

Writes ``benchmarks/results/calibration.json`` (git-ignored).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_JSON = REPO / "benchmarks" / "results" / "calibration.json"

from gimbalkit import quat  # noqa: E402
from gimbalkit.calibration import algebraic_fit, fit_magnetometer  # noqa: E402

#: name -> (samples, noise µT, outlier fraction, outlier size µT)
SCENARIOS = {
    "tumble, low noise": (2000, 0.1, 0.0, 0.0),
    "tumble, MEMS noise": (2000, 1.0, 0.0, 0.0),
    "tumble, 3 % disturbed": (2000, 0.5, 0.03, 30.0),
    "short tumble (300)": (300, 0.5, 0.0, 0.0),
}
FIELD = 50.0


def board(rng):
    e = rng.uniform(-0.12, 0.12, size=(3, 3))
    return np.eye(3) + 0.5 * (e + e.T), rng.uniform(-25.0, 25.0, size=3)


def tumble(rng, n):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    h = FIELD * np.array([0.0, 0.5, -np.sqrt(0.75)])
    return quat.rotate(quat.conjugate(q), np.broadcast_to(h, (n, 3)))


def direction_error_deg(corrected, true):
    """RMS angle between directions after the best rotation (orthogonal Procrustes)."""
    u = corrected / np.linalg.norm(corrected, axis=1, keepdims=True)
    v = true / np.linalg.norm(true, axis=1, keepdims=True)
    a, _, bt = np.linalg.svd(v.T @ u)
    r = a @ np.diag([1.0, 1.0, np.linalg.det(a @ bt)]) @ bt
    cosang = np.clip(np.sum((u @ r.T) * v, axis=1), -1.0, 1.0)
    return float(np.degrees(np.sqrt(np.mean(np.arccos(cosang) ** 2))))


def one(fit, raw, truth, s, b):
    t0 = time.perf_counter()
    out = fit(raw)
    dt = time.perf_counter() - t0
    if out is None:
        return None
    centre, w = out
    w_true = np.linalg.inv(s)
    a_true = w_true.T @ w_true / FIELD**2
    field = float(np.mean(np.linalg.norm((raw - centre) @ w.T, axis=1)))
    corrected = (truth @ s.T + b - centre) @ w.T  # the noise-free readings, corrected
    a = w.T @ w / field**2
    return {
        "hard_uT": float(np.linalg.norm(centre - b)),
        "shape": float(np.linalg.norm(a - a_true) / np.linalg.norm(a_true)),
        "direction_deg": direction_error_deg(corrected, truth),
        "seconds": dt,
    }


def ours(raw):
    try:
        c = fit_magnetometer(raw)
    except ValueError:
        return None
    return c.hard_iron, c.soft_iron


def plain(raw):
    fit = algebraic_fit(raw)
    if fit is None:
        return None
    centre, a = fit
    vals, vecs = np.linalg.eigh(a)
    return centre, (vecs * np.sqrt(vals)) @ vecs.T


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=20, help="boards per scenario (default 20)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--json", type=Path, default=DEFAULT_JSON)
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    results = {}
    print(f"{'scenario':24} {'fit':6} {'hard µT':>8} {'shape':>8} {'dir °':>7} {'fails':>5} {'ms/fit':>7}")
    for name, (n, noise, frac, size) in SCENARIOS.items():
        rows = {"ours": [], "plain": []}
        fails = {"ours": 0, "plain": 0}
        for _ in range(args.trials):
            s, b = board(rng)
            truth = tumble(rng, n)
            raw = truth @ s.T + b + rng.normal(scale=noise, size=truth.shape)
            k = int(frac * n)
            if k:
                raw[:k] += rng.normal(scale=size, size=(k, 3))
            for label, fit in (("ours", ours), ("plain", plain)):
                r = one(fit, raw, truth, s, b)
                if r is None:
                    fails[label] += 1
                else:
                    rows[label].append(r)
        results[name] = {}
        for label in ("ours", "plain"):
            mean = (
                {k: float(np.mean([r[k] for r in rows[label]])) for k in rows[label][0]}
                if rows[label]
                else {}
            )
            mean["failures"] = fails[label]
            results[name][label] = mean
            print(
                f"{name:24} {label:6} {mean.get('hard_uT', np.nan):8.3f} "
                f"{mean.get('shape', np.nan):8.4f} {mean.get('direction_deg', np.nan):7.3f} "
                f"{fails[label]:5d} {1e3 * mean.get('seconds', np.nan):7.1f}"
            )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(
        json.dumps(
            {
                "scenarios": results,
                "trials": args.trials,
                "seed": args.seed,
                "cpu": platform.processor() or platform.machine(),
            },
            indent=1,
        )
    )
    print(f"\nwrote {args.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
