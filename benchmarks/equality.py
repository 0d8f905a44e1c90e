"""How closely each compiled filter follows its Python reference over every BROAD trial.

For each trial and each filter, ``run`` on the C core and on the Python reference, 9D and
6D, and the largest absolute difference of any quaternion component over the whole
trial. Issue 7's bar is 1e-9; ``tests/ccore`` asserts it (its ``slow`` test over all
trials), this prints the figures behind the README's equality line.

Usage (repository root; needs the BROAD data in ../shared and the built core)::

    .venv/bin/python benchmarks/equality.py                       # every filter, ~2 min
    .venv/bin/python benchmarks/equality.py --filters robust

Writes ``benchmarks/results/equality.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data" / "broad"
RESULTS = REPO / "benchmarks" / "results" / "equality.json"

from gimbalkit import backend, filters  # noqa: E402
from gimbalkit.logs.broad import read_broad  # noqa: E402


def max_difference(name, rec, mag):
    """Largest |C - Python| of any quaternion component over one whole run."""
    with backend.using("python"):
        reference = filters.filter_class(name)
    with backend.using("c"):
        twin = filters.filter_class(name)
    if twin is reference:
        raise SystemExit(f"no current compiled port of {name!r} (see gimbalkit.filters.compiled)")
    a = reference(rec.rate).run(rec.gyr, rec.acc, mag)
    b = twin(rec.rate).run(rec.gyr, rec.acc, mag)
    return float(np.max(np.abs(a - b)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--filters", default=",".join(filters.names()), help="comma-separated (default all)")
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    if not backend.available():
        raise SystemExit("the compiled core is not built: pip install -e . (with a C compiler)")
    paths = sorted(args.data.glob("*.mat"))
    if not paths:
        raise SystemExit(f"no BROAD trials (*.mat) in {args.data}")
    names = args.filters.split(",")
    rows = []
    for path in paths:
        rec = read_broad(path)
        for name in names:
            for mode, mag in (("9D", rec.mag), ("6D", None)):
                rows.append(
                    {
                        "trial": path.stem,
                        "filter": name,
                        "mode": mode,
                        "max_abs_diff": max_difference(name, rec, mag),
                    }
                )
        print(
            f"{path.stem[:44]:44} "
            + "  ".join(
                f"{r['filter']} {r['mode']} {r['max_abs_diff']:.2g}" for r in rows if r["trial"] == path.stem
            ),
            flush=True,
        )
    print("\nworst over all trials, max |C - Python| per quaternion component (bar 1e-9):")
    print(f"{'filter':16} {'9D':>10} {'6D':>10}")
    worst = {}
    for name in names:
        w = {
            m: max(r["max_abs_diff"] for r in rows if r["filter"] == name and r["mode"] == m)
            for m in ("9D", "6D")
        }
        worst[name] = w
        print(f"{name:16} {w['9D']:10.3g} {w['6D']:10.3g}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"rows": rows, "worst": worst}, indent=2))
    print(f"\nwrote {args.out}")
    return 0 if all(v <= 1e-9 for w in worst.values() for v in w.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
