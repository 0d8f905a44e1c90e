"""Speed of the compiled core (gimbalkit._ccore) against its peers and floors, in one run.

Sections (each prints a side-by-side table with ratios; all land in one JSON file):

quat      batch kernels for N rows (default 1e6): ours on C and on the Python reference,
          numpy-quaternion, scipy's Rotation (prebuilt objects, so only the operation is
          timed; ``assume_valid`` where scipy offers it) and, for product, rotate and slerp,
          the memory-bandwidth floor: ``np.add`` over two arrays holding the same input
          bytes (it writes half of that; for product and slerp exactly the output bytes),
          its loops alternated with ours. Where the CPU has AVX-512F, "slerp, portable"
          also times the slerp pass that every other machine runs.
filters   ``run`` over one BROAD trial (default 08, the longest undisturbed one), samples/s:
          every gimbalkit filter on C and on Python, 9D and 6D, beside vqf's ``updateBatch``
          timed right after each of ours (the ratio compares the adjacent pair).
update    per-sample ``update`` called from Python with numpy rows, µs per call, ours (C)
          beside imufusion's ``Ahrs.update`` (its per-call peer) and vqf's ``VQF.update``.
import    ``import gimbalkit, gimbalkit.quat, gimbalkit.filters`` in a fresh interpreter,
          minus ``import numpy`` alone (best of several).
broad     wall time of ``benchmarks/broad.py`` over all 20 trials and every gimbalkit
          filter (accuracy run, 9D and 6D) with ``--jobs 2``.

Usage (repository root)::

    .venv/bin/python benchmarks/core.py                  # everything
    .venv/bin/python benchmarks/core.py --only quat,update --n 200000

Writes ``benchmarks/results/core.json``. The machine is shared: best-of-repeats timing,
and differences under ~20 % are noise.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

# One thread for any BLAS that a peer or scipy's loadmat pulls in: idle BLAS threads spin
# and steal one of the machine's two cores from the loop being timed.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data" / "broad"
RESULTS = REPO / "benchmarks" / "results" / "core.json"

from gimbalkit import backend, filters, quat  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import machine  # noqa: E402


def _loop_size(fn, budget):
    """Calls of ``fn`` in a loop of ~budget s (after one warm-up call)."""
    fn()
    t0 = time.perf_counter()
    fn()
    return max(1, int(budget / max(time.perf_counter() - t0, 1e-7)))


def _per_call(fn, number):
    """Seconds per call of ``fn`` over one loop of ``number`` calls."""
    t0 = time.perf_counter()
    for _ in range(number):
        fn()
    return (time.perf_counter() - t0) / number


def best(fn, repeat=5, budget=0.15):
    """Best seconds per call of ``fn`` (loops sized to ~budget s, best of ``repeat``)."""
    number = _loop_size(fn, budget)
    return min(_per_call(fn, number) for _ in range(repeat))


def best_pair(fn, other, repeat=5, budget=0.15):
    """Best seconds per call of ``fn`` and of ``other``, their loops alternated, so that
    both see the same moments of a shared machine (a kernel beside its floor)."""
    loops = [(f, _loop_size(f, budget)) for f in (fn, other)]
    times = [[_per_call(f, number) for f, number in loops] for _ in range(repeat)]
    return min(t[0] for t in times), min(t[1] for t in times)


def on(name, fn):
    def run():
        with backend.using(name):
            return fn()

    return run


def fmt_t(s):
    if s is None:
        return "—"
    return f"{s * 1e3:8.2f} ms" if s >= 1e-3 else f"{s * 1e6:8.2f} µs"


def ratio(a, b):
    return None if a is None or b is None else a / b


def fmt_r(r):
    return "—" if r is None else f"{r:6.2f}×"


# --------------------------------------------------------------------------- quat
def bench_quat(n, repeat):
    try:
        import quaternion as npq
    except ImportError:
        npq = None
    try:
        from scipy.spatial.transform import Rotation
    except ImportError:
        Rotation = None
    rng = np.random.default_rng(0)
    p = quat.normalize(rng.standard_normal((n, 4)))
    q = quat.normalize(rng.standard_normal((n, 4)))
    v = rng.standard_normal((n, 3))
    m = quat.to_matrix(q)
    zyx = np.column_stack((rng.uniform(-3, 3, n), rng.uniform(-1.5, 1.5, n), rng.uniform(-3, 3, n)))
    t = 0.3

    def floor_of(in_bytes):
        half = in_bytes // 16
        a = np.ones(half)
        b = np.ones(half)
        return lambda: np.add(a, b)

    # The AVX-512 build of slerp's first pass, where the CPU has it; the row below it is
    # the portable pass every other machine runs (gcc's vectorised loop).
    try:
        from gimbalkit import _ccore as ccore
    except ImportError:
        ccore = None
    avx512 = bool(ccore and ccore.slerp_avx512())

    def portable_pass(fn):
        ccore.slerp_avx512(False)
        try:
            return fn()
        finally:
            ccore.slerp_avx512(True)

    ours = {
        "multiply": lambda: quat.multiply(p, q),
        "rotate": lambda: quat.rotate(q, v),
        "slerp": lambda: quat.slerp(p, q, t),
        "slerp, portable": lambda: portable_pass(lambda: quat.slerp(p, q, t)),
        "to_matrix": lambda: quat.to_matrix(q),
        "from_matrix": lambda: quat.from_matrix(m),
        "from_euler ZYX": lambda: quat.from_euler("ZYX", zyx),
        "to_euler ZYX": lambda: quat.to_euler(q, "ZYX"),
    }
    if not avx512:
        del ours["slerp, portable"]  # "slerp" is already the portable pass here
    in_bytes = {"multiply": 64 * n, "rotate": 56 * n, "slerp": 64 * n, "slerp, portable": 64 * n}
    peers_npq, peers_sp = {}, {}
    if npq is not None:
        P, Q, V = npq.as_quat_array(p), npq.as_quat_array(q), npq.from_vector_part(v)
        peers_npq = {
            "multiply": lambda: P * Q,
            "rotate": lambda: npq.as_vector_part(Q * V * Q.conjugate()),
            "slerp": lambda: np.slerp_vectorized(P, Q, t),
            "slerp, portable": lambda: np.slerp_vectorized(P, Q, t),
            "to_matrix": lambda: npq.as_rotation_matrix(Q),
            "from_matrix": lambda: npq.from_rotation_matrix(m),
        }
    if Rotation is not None:
        sp = Rotation.from_quat(p[:, [1, 2, 3, 0]])
        sq = Rotation.from_quat(q[:, [1, 2, 3, 0]])
        peers_sp = {
            "multiply": lambda: sp * sq,
            "rotate": lambda: sq.apply(v),
            "slerp": lambda: sp * Rotation.from_rotvec(t * (sp.inv() * sq).as_rotvec()),
            "to_matrix": lambda: sq.as_matrix(),
            "from_matrix": lambda: (
                Rotation.from_matrix(m, assume_valid=True)
                if "assume_valid" in Rotation.from_matrix.__doc__
                else Rotation.from_matrix(m)
            ),
            "from_euler ZYX": lambda: Rotation.from_euler("ZYX", zyx),
            "to_euler ZYX": lambda: sq.as_euler("ZYX"),
        }
    # The results must agree before they are compared.
    with backend.using("c"):
        c_res = {k: f() for k, f in ours.items()}
    with backend.using("python"):
        for k, f in ours.items():
            assert np.allclose(f(), c_res[k], atol=1e-12), k
    rows = []
    for job, fn in ours.items():
        # The kernels are memory-bound: twice the repeats against noise, and the floor's
        # loops alternate with ours (best_pair), so the ratio compares the same moments.
        if job in in_bytes:
            c, fl = best_pair(on("c", fn), floor_of(in_bytes[job]), 2 * repeat)
        else:
            c, fl = best(on("c", fn), 2 * repeat), None
        row = {
            "job": job,
            "n": n,
            "c": c,
            # the reference has no passes: its slerp row stands for both
            "python": best(on("python", fn), repeat) if job != "slerp, portable" else None,
            "numpy-quaternion": best(peers_npq[job], repeat) if job in peers_npq else None,
            "scipy": best(peers_sp[job], repeat) if job in peers_sp else None,
            "floor": fl,
        }
        if job.startswith("slerp"):
            row["slerp_pass"] = "avx512" if avx512 and job == "slerp" else "portable"
        rows.append(row)
    print(
        f"\nquat: batch kernels, N = {n:,} (time per call; ratio = other / ours-C, > 1: C faster; "
        "floor ratio = C / floor, target ≤ 1.5)"
    )
    print(
        f"{'job':16} {'C':>11} {'Python':>11} {'npq':>11} {'scipy':>11} {'floor':>11}"
        f" {'Py/C':>7} {'npq/C':>7} {'scipy/C':>7} {'C/floor':>7}"
    )
    for r in rows:
        print(
            f"{r['job']:16} {fmt_t(r['c']):>11} {fmt_t(r['python']):>11} {fmt_t(r['numpy-quaternion']):>11}"
            f" {fmt_t(r['scipy']):>11} {fmt_t(r['floor']):>11} {fmt_r(ratio(r['python'], r['c'])):>7}"
            f" {fmt_r(ratio(r['numpy-quaternion'], r['c'])):>7} {fmt_r(ratio(r['scipy'], r['c'])):>7}"
            f" {fmt_r(ratio(r['c'], r['floor'])):>7}"
        )
    return rows


# --------------------------------------------------------------------------- filters
def load_trial(name):
    from gimbalkit.logs.broad import read_broad

    paths = sorted(DATA.glob(f"{name}*.mat"))
    if not paths:
        raise SystemExit(f"no BROAD trial {name!r} in {DATA}")
    return read_broad(paths[0])


def bench_filters(trial, repeat, python_samples):
    rec = load_trial(trial)
    n = len(rec)
    try:
        import vqf
    except ImportError:
        vqf = None
    contiguous = {k: np.ascontiguousarray(getattr(rec, k)) for k in ("gyr", "acc", "mag")}

    def time_vqf(mag):
        g, a = contiguous["gyr"], contiguous["acc"]
        mm = None if mag is None else contiguous["mag"]
        return best(lambda: vqf.VQF(1.0 / rec.rate).updateBatch(g, a, mm), repeat, budget=0.5)

    rows, vqf_times = [], {"9D": [], "6D": []}
    for name in filters.names():
        for mode, mag in (("9D", rec.mag), ("6D", None)):
            with backend.using("c"):
                cls_c = filters.filter_class(name)
            with backend.using("python"):
                cls_py = filters.filter_class(name)
            tc = best(lambda: cls_c(rec.rate).run(rec.gyr, rec.acc, mag), repeat, budget=0.5)
            # The peer is timed right after, on the same trial, so that the ratio compares
            # two measurements under the same load (a shared machine drifts over a run).
            tv = time_vqf(mag) if vqf else None
            if tv:
                vqf_times[mode].append(tv)
            k = min(n, python_samples)  # the reference is slow: time a prefix
            tp = best(
                lambda: cls_py(rec.rate).run(rec.gyr[:k], rec.acc[:k], None if mag is None else mag[:k]),
                1,
                budget=0.0,
            )
            rows.append(
                {
                    "filter": name,
                    "mode": mode,
                    "samples": n,
                    "c_per_s": n / tc,
                    "python_per_s": k / tp,
                    "compiled": cls_c is not cls_py,
                    "vqf_paired_per_s": n / tv if tv else None,
                }
            )
    for mode in ("9D", "6D"):
        if vqf_times[mode]:
            rows.append(
                {
                    "filter": "vqf updateBatch",
                    "mode": mode,
                    "samples": n,
                    "c_per_s": n / min(vqf_times[mode]),
                    "python_per_s": None,
                    "compiled": True,
                    "vqf_paired_per_s": n / min(vqf_times[mode]),
                }
            )
    print(
        f"\nfilters: run() over BROAD trial {rec.name} ({n:,} samples at {rec.rate:.1f} Hz), "
        "M samples/s (Python reference timed on a prefix; vqf timed right after each row, "
        "C/vqf from that pair; the vqf row: its best)"
    )
    print(f"{'filter':16} {'mode':4} {'C':>9} {'Python':>9} {'C/Py':>7} {'vqf':>7} {'C/vqf':>7}")
    for r in rows:
        py = "—" if r["python_per_s"] is None else f"{r['python_per_s'] / 1e6:.3f}"
        vq = r["vqf_paired_per_s"]
        print(
            f"{r['filter']:16} {r['mode']:4} {r['c_per_s'] / 1e6:9.2f} {py:>9} "
            f"{fmt_r(ratio(r['c_per_s'], r['python_per_s'])):>7} "
            f"{'—' if vq is None else f'{vq / 1e6:.2f}':>7} {fmt_r(ratio(r['c_per_s'], vq)):>7}"
            + ("" if r["compiled"] else "   (C port stale: reference ran)")
        )
    return rows


def bench_update(trial, repeat, samples):
    rec = load_trial(trial)
    k = min(samples, len(rec))
    g = np.ascontiguousarray(rec.gyr[:k])
    a = np.ascontiguousarray(rec.acc[:k])
    m = np.ascontiguousarray(rec.mag[:k])
    rows = []

    def loop9(update):
        def run():
            for i in range(k):
                update(g[i], a[i], m[i])

        return run

    def empty_loop():
        for i in range(k):
            g[i], a[i], m[i]

    t_index = best(empty_loop, repeat) / k
    with backend.using("c"):
        for name in filters.names():
            f = filters.create(name, rec.rate)
            t = best(loop9(f.update), repeat) / k
            rows.append(
                {"impl": f"gimbalkit {name} (C)", "us_per_call": t * 1e6, "us_call_only": (t - t_index) * 1e6}
            )
    with backend.using("python"):
        f = filters.create("robust", rec.rate)
        t = best(loop9(f.update), 1, budget=0.0) / k
        rows.append(
            {"impl": "gimbalkit robust (Python)", "us_per_call": t * 1e6, "us_call_only": (t - t_index) * 1e6}
        )
    try:
        import imufusion

        ahrs = imufusion.Ahrs()
        gd, ag = np.degrees(g), a / 9.81

        def fusion():
            for i in range(k):
                ahrs.update(gd[i], ag[i], m[i], 1.0 / rec.rate)

        try:
            fusion()
        except TypeError:  # older imufusion: update(gyr, acc, mag) at the settings' rate

            def fusion():
                for i in range(k):
                    ahrs.update(gd[i], ag[i], m[i])

        t = best(fusion, repeat) / k
        rows.append(
            {"impl": "imufusion Ahrs.update", "us_per_call": t * 1e6, "us_call_only": (t - t_index) * 1e6}
        )

        def fusion_q():
            for i in range(k):
                ahrs.update(gd[i], ag[i], m[i])
                _ = ahrs.quaternion  # read it, as a user's loop would

        try:
            fusion_q()
            t = best(fusion_q, repeat) / k
            rows.append(
                {
                    "impl": "imufusion update + .quaternion",
                    "us_per_call": t * 1e6,
                    "us_call_only": (t - t_index) * 1e6,
                }
            )
        except (TypeError, AttributeError):
            pass
    except ImportError:
        pass
    try:
        import vqf

        v = vqf.VQF(1.0 / rec.rate)
        t = best(loop9(v.update), repeat) / k
        rows.append({"impl": "vqf VQF.update", "us_per_call": t * 1e6, "us_call_only": (t - t_index) * 1e6})
    except ImportError:
        pass
    fusion_t = next((r["us_per_call"] for r in rows if r["impl"] == "imufusion Ahrs.update"), None)
    print(
        f"\nupdate: one 9D sample per call from Python with numpy rows g[i], a[i], m[i] "
        f"({k:,} samples; indexing alone {t_index * 1e6:.2f} µs per sample)"
    )
    print(f"{'implementation':34} {'µs/call':>8} {'minus idx':>9} {'vs fusion':>9}")
    for r in rows:
        print(
            f"{r['impl']:34} {r['us_per_call']:8.3f} {r['us_call_only']:9.3f} "
            f"{fmt_r(ratio(r['us_per_call'], fusion_t)):>9}"
        )
    return rows, t_index * 1e6


# --------------------------------------------------------------------------- import
def bench_import(repeat):
    def once(code):
        env = dict(os.environ)
        out = subprocess.run(
            [
                sys.executable,
                "-c",
                f"import time; t=time.perf_counter(); {code}; print(time.perf_counter()-t)",
            ],
            capture_output=True,
            text=True,
            env=env,
            check=True,
        )
        return float(out.stdout.strip().splitlines()[-1])

    numpy_only = min(once("import numpy") for _ in range(repeat))
    full = min(once("import numpy, gimbalkit, gimbalkit.quat, gimbalkit.filters") for _ in range(repeat))
    full_py = min(
        once(
            "import os; os.environ['GIMBALKIT_BACKEND']='python'; "
            "import numpy, gimbalkit, gimbalkit.quat, gimbalkit.filters"
        )
        for _ in range(repeat)
    )
    row = {
        "numpy_ms": numpy_only * 1e3,
        "gimbalkit_ms": full * 1e3,
        "beyond_numpy_ms": (full - numpy_only) * 1e3,
        "beyond_numpy_python_backend_ms": (full_py - numpy_only) * 1e3,
    }
    print(
        f"\nimport: numpy {row['numpy_ms']:.1f} ms; "
        f"numpy + gimbalkit(.quat, .filters) {row['gimbalkit_ms']:.1f} ms; "
        f"beyond numpy {row['beyond_numpy_ms']:.1f} ms (C backend), "
        f"{row['beyond_numpy_python_backend_ms']:.1f} ms (Python backend); target < 150 ms"
    )
    return row


def bench_broad(jobs):
    names = ",".join(filters.names())
    cmd = [
        sys.executable,
        str(REPO / "benchmarks" / "broad.py"),
        "--filters",
        names,
        "--jobs",
        str(jobs),
        "--json",
        str(REPO / "benchmarks" / "results" / "broad_core_run.json"),
    ]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    ok = r.returncode == 0
    print(
        f"\nbroad: {' '.join(cmd[1:])}\n  wall {wall:.1f} s over all trials and filters "
        f"({'ok' if ok else 'FAILED: ' + r.stderr[-300:]}); target: well under 60 s on 2 cores"
    )
    return {"wall_s": wall, "ok": ok, "filters": names, "jobs": jobs, "backend": backend.name()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--only", default="quat,filters,update,import,broad", help="comma-separated sections (default all)"
    )
    ap.add_argument("--n", type=int, default=1_000_000, help="rows for the quat section (default 1e6)")
    ap.add_argument("--trial", default="08", help="BROAD trial prefix for filters/update (default 08)")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument(
        "--python-samples",
        type=int,
        default=20000,
        help="prefix length for the Python reference's run (default 20000)",
    )
    ap.add_argument("--update-samples", type=int, default=20000)
    ap.add_argument("--jobs", type=int, default=2, help="--jobs for the broad section (default 2)")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    if not backend.available():
        raise SystemExit("the compiled core is not built: pip install -e . (with a C compiler)")
    only = set(args.only.split(","))
    result = {"machine": {**machine.describe(), "numpy": np.__version__}}
    if "quat" in only:
        result["quat"] = bench_quat(args.n, args.repeat)
    if "filters" in only:
        result["filters"] = bench_filters(args.trial, args.repeat, args.python_samples)
    if "update" in only:
        rows, idx = bench_update(args.trial, args.repeat, args.update_samples)
        result["update"] = {"rows": rows, "indexing_us": idx}
    if "import" in only:
        result["import"] = bench_import(max(args.repeat, 5))
    if "broad" in only:
        result["broad"] = bench_broad(args.jobs)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2))
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
