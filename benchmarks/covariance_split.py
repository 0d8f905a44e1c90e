"""Leave-trials-out check of the flagship covariance's noise model on BROAD.

The defaults of :class:`gimbalkit.filters._covariance.CovarianceParams` were fitted on all
20 BROAD trials. This script shows how much of their consistency is tuning: it chooses the
parameters that matter most from a small grid on one half of the trials and scores them
on the other half, both ways, beside the same choice made on all 20 trials and beside the
defaults.

* Halves: the trials in sorted order, alternately (1st, 3rd, … is ``A``; 2nd, 4th, … is
  ``B``), ten each.
* Score of one trial: the fractions of scored samples (``movement == 1``, reference
  finite) whose 9D normalized error lies within the 95 % bound, χ²(3) and, for the tilt
  alone, χ²(2) (exactly the ``benchmarks/broad.py --covariance`` columns ``9D χ²(3)`` and
  ``9D tilt χ²(2)``).
* Choice on a set of trials: the most fractions in 0.85–0.99 (both columns counted), ties
  broken by the largest worst margin to the band's edges.

The grid is over ``rate_noise``, ``acc_correlation_time`` and ``mag_rate_sigma``; the
other parameters keep their defaults. Run (about a minute on 2 cores of an AMD EPYC)::

    nice -n 5 .venv/bin/python benchmarks/covariance_split.py
"""

from __future__ import annotations

import argparse
import itertools
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = REPO.parent / "shared" / "data" / "broad"

from gimbalkit import filters  # noqa: E402
from gimbalkit.filters._covariance import (  # noqa: E402
    CHI2_95_2,
    CHI2_95_3,
    CovarianceParams,
    normalized_errors,
)
from gimbalkit.logs.broad import read_broad  # noqa: E402

#: The grid: the three parameters the consistency depends on most.
GRID = {
    "rate_noise": (0.0013, 0.0015, 0.0017),
    "acc_correlation_time": (0.00005, 0.00003, 0.00002),
    "mag_rate_sigma": (0.0, 0.003, 0.006, 0.01),
}
BAND = (0.85, 0.99)


def trial_scores(recs, params):
    """``{trial: (χ²(3) fraction, tilt χ²(2) fraction)}`` of the 9D covariance with ``params``."""
    out = {}
    for name, rec in recs:
        f = filters.create("robust", rec.rate, covariance=params)
        q, P = f.run(rec.gyr, rec.acc, rec.mag, with_covariance=True)
        n3, n2 = normalized_errors(q, P, rec.ref_quat)
        m = (np.asarray(rec.movement).reshape(-1) != 0) & np.all(np.isfinite(rec.ref_quat), axis=1)
        out[name] = (float(np.mean(n3[m] <= CHI2_95_3)), float(np.mean(n2[m] <= CHI2_95_2)))
    return out


def summary(scores, names):
    """In-band counts, means and the worst margin to the band (negative: outside) over ``names``."""
    a = np.array([scores[n] for n in names])
    inside = (a >= BAND[0]) & (a <= BAND[1])
    margin = float(np.min(np.minimum(a - BAND[0], BAND[1] - a)))
    return {
        "in3": int(inside[:, 0].sum()),
        "in2": int(inside[:, 1].sum()),
        "mean3": float(a[:, 0].mean()),
        "mean2": float(a[:, 1].mean()),
        "margin": margin,
        "n": len(names),
        "misses": " ".join(
            f"{n} {a[i, 0]:.3f}/{a[i, 1]:.3f}" for i, n in enumerate(names) if not inside[i].all()
        )
        or "-",
    }


def choose(table, names):
    """The grid point with the most in-band fractions on ``names``, then the largest worst margin."""

    def key(item):
        s = summary(item[1], names)
        return (s["in3"] + s["in2"], s["margin"])

    return max(table, key=key)


def fmt(s):
    return (
        f"{s['in3']:2d}/{s['n']} {s['in2']:2d}/{s['n']}   {s['mean3']:.3f} {s['mean2']:.3f}"
        f"   {s['margin']:+.4f}   {s['misses']}"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA, help="directory of the BROAD .mat files")
    args = ap.parse_args(argv)
    files = sorted(args.data.glob("*.mat"))
    if not files:
        raise SystemExit(f"no BROAD .mat files in {args.data}")
    recs = [(f.stem.split("_")[0], read_broad(f)) for f in files]
    names = [n for n, _ in recs]
    halves = {"A": names[0::2], "B": names[1::2]}
    base = CovarianceParams()
    keys = list(GRID)
    table = []
    for vals in itertools.product(*GRID.values()):
        p = replace(base, **dict(zip(keys, vals)))
        table.append((dict(zip(keys, vals)), trial_scores(recs, p)))
    defaults = trial_scores(recs, base)

    print("9D covariance consistency on BROAD: fractions within the 95 % bound, target 0.85-0.99")
    print(f"halves: A = {' '.join(halves['A'])}; B = {' '.join(halves['B'])}")
    print("columns: in band χ²(3), tilt χ²(2); mean χ²(3), tilt χ²(2); worst margin to the band")
    head = f"{'chosen on':<10} {'scored on':<10} {'in band':<11} {'means':<13} {'margin':<8}"
    print(head + " outside (χ²(3)/tilt)")
    for fit, score in (("A", "B"), ("B", "A"), ("all", "all")):
        fit_names = names if fit == "all" else halves[fit]
        score_names = names if score == "all" else halves[score]
        params, scores = choose(table, fit_names)
        print(f"{fit:<10} {fit:<10} {fmt(summary(scores, fit_names))}")
        print(f"{'':<21} chosen: {params}")
        if fit != "all":
            print(f"{fit:<10} {score:<10} {fmt(summary(scores, score_names))}")
    for lab, n in (("A", halves["A"]), ("B", halves["B"]), ("all", names)):
        print(f"{'defaults':<10} {lab:<10} {fmt(summary(defaults, n))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
