"""Speed of gimbalkit.quat against scipy's Rotation and numpy-quaternion, in one run.

"ours" is the Python reference (``GIMBALKIT_BACKEND=python``); when the compiled core
(``gimbalkit._ccore``) is built its times appear in their own column, "C core", through
the same public functions. For each operation and batch size N (default 1 and
1,000,000) every library runs the
same job on the same data, already in its own native form (our ``(N, 4)`` float arrays,
a prebuilt ``scipy.spatial.transform.Rotation``, a numpy-quaternion array), so only the
operation is timed, not conversions. Each result is first checked against ours, so
the table cannot compare different jobs. Times are the best of several repeats
(wall clock, ``time.perf_counter``); the ratio columns are the peer's time over ours
(> 1: the Python reference is faster); "py/C" is the compiled core's speed-up.

Jobs
----
multiply     N products p ⊗ q
rotate       N vectors, each by its own quaternion
to_matrix    N quaternions → (N, 3, 3)
from_matrix  N matrices → quaternions
from_euler   N angle triples, intrinsic "ZYX" and "ZYZ" (numpy-quaternion has only ZYZ)
to_euler     the reverse
slerp        N pairs at one t (numpy-quaternion's slerp_evaluate takes a scalar t)

Also the scalar fast path (``mul_s``, ``rotate_s``, ``integrate_s``, ...) per call on
Python floats, against the array API on one quaternion.

Usage::

    .venv/bin/python benchmarks/quat.py                 # N = 1 and 1e6
    .venv/bin/python benchmarks/quat.py --sizes 1,10000 --repeat 3

Writes ``benchmarks/results/quat.json`` (git-ignored). The machine is shared; treat
differences under ~20 % as noise.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
import timeit
import warnings
from pathlib import Path

import numpy as np

from gimbalkit import backend, quat

try:
    import scipy
    from scipy.spatial.transform import Rotation
except ImportError:  # the bench extra installs it
    Rotation = None
try:
    import quaternion as npq
except ImportError:
    npq = None

RESULTS = Path(__file__).resolve().parent / "results" / "quat.json"


def _time(fn, repeat: int, budget: float = 0.2) -> float:
    """Best seconds per call: loops sized to ~budget s, best of ``repeat``."""
    t0 = time.perf_counter()
    fn()  # warm-up (first-call caches), and a first estimate
    once = time.perf_counter() - t0
    if once > budget:  # slow: single calls, the warm-up counting as one of the repeats
        return min([once] + timeit.repeat(fn, number=1, repeat=max(1, repeat - 1)))
    number = max(1, int(budget / max(once, 1e-7)))
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def _data(n: int, rng):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    p = rng.normal(size=(n, 4))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    v = rng.normal(size=(n, 3))
    t = 0.3
    zyx = np.column_stack(
        (rng.uniform(-np.pi, np.pi, n), rng.uniform(-1.5, 1.5, n), rng.uniform(-np.pi, np.pi, n))
    )
    zyz = np.column_stack(
        (rng.uniform(-np.pi, np.pi, n), rng.uniform(0.05, 3.09, n), rng.uniform(-np.pi, np.pi, n))
    )
    return p, q, v, t, zyx, zyz


def _same_rotations(a, b) -> bool:
    a = np.asarray(a).reshape(-1, 4)
    b = np.asarray(b).reshape(-1, 4)
    return bool(np.all(quat.angle_between(a, b) < 1e-9))


def _jobs(n: int, rng):
    """{job: {lib: (callable, check)}} with check(result) -> bool against ours."""
    p, q, v, t, zyx, zyz = _data(n, rng)
    single = n == 1
    # Our single-rotation calls take shape (4,) / (3,) / (3, 3): the float fast path.
    P, Q, V, T = (p[0], q[0], v[0], t) if single else (p, q, v, t)
    ZYX, ZYZ = (zyx[0], zyz[0]) if single else (zyx, zyz)
    m = quat.to_matrix(Q)
    ref = {
        "multiply": quat.multiply(P, Q),
        "rotate": quat.rotate(Q, V),
        "to_matrix": m,
        "from_matrix": quat.from_matrix(m),
        "from_euler ZYX": quat.from_euler("ZYX", ZYX),
        "from_euler ZYZ": quat.from_euler("ZYZ", ZYZ),
        "to_euler ZYX": quat.to_euler(Q, "ZYX"),
        "to_euler ZYZ": quat.to_euler(Q, "ZYZ"),
        "slerp": quat.slerp(P, Q, T),
    }
    close = lambda job: lambda r: np.allclose(np.reshape(r, np.shape(ref[job])), ref[job], atol=1e-9)  # noqa: E731
    rot = lambda job: lambda r: _same_rotations(r, ref[job])  # noqa: E731
    jobs = {
        "multiply": {"ours": (lambda: quat.multiply(P, Q), rot("multiply"))},
        "rotate": {"ours": (lambda: quat.rotate(Q, V), close("rotate"))},
        "to_matrix": {"ours": (lambda: quat.to_matrix(Q), close("to_matrix"))},
        "from_matrix": {"ours": (lambda: quat.from_matrix(m), rot("from_matrix"))},
        "from_euler ZYX": {"ours": (lambda: quat.from_euler("ZYX", ZYX), rot("from_euler ZYX"))},
        "from_euler ZYZ": {"ours": (lambda: quat.from_euler("ZYZ", ZYZ), rot("from_euler ZYZ"))},
        "to_euler ZYX": {"ours": (lambda: quat.to_euler(Q, "ZYX"), close("to_euler ZYX"))},
        "to_euler ZYZ": {"ours": (lambda: quat.to_euler(Q, "ZYZ"), close("to_euler ZYZ"))},
        "slerp": {"ours": (lambda: quat.slerp(P, Q, T), rot("slerp"))},
    }
    if Rotation is not None:
        # scipy: scalar-last storage; objects prebuilt, so only the operation is timed.
        sp, sq = Rotation.from_quat(P[..., [1, 2, 3, 0]]), Rotation.from_quat(Q[..., [1, 2, 3, 0]])
        back = lambda f, job, how: lambda r: how(job)(f(r))  # noqa: E731
        sq_first = lambda r: r.as_quat()[..., [3, 0, 1, 2]]  # noqa: E731
        jobs["multiply"]["scipy"] = (lambda: sp * sq, back(sq_first, "multiply", rot))
        jobs["rotate"]["scipy"] = (lambda: sq.apply(V), close("rotate"))
        jobs["to_matrix"]["scipy"] = (lambda: sq.as_matrix(), close("to_matrix"))
        jobs["from_matrix"]["scipy"] = (lambda: Rotation.from_matrix(m), back(sq_first, "from_matrix", rot))
        for seq, ang in (("ZYX", ZYX), ("ZYZ", ZYZ)):
            jobs[f"from_euler {seq}"]["scipy"] = (
                lambda seq=seq, ang=ang: Rotation.from_euler(seq, ang),
                back(sq_first, f"from_euler {seq}", rot),
            )
            jobs[f"to_euler {seq}"]["scipy"] = (lambda seq=seq: sq.as_euler(seq), close(f"to_euler {seq}"))
        # Pairwise slerp (scipy's Slerp interpolates one key-frame sequence, not N pairs):
        # p ⊗ exp(t · log(p⁻¹ ⊗ q)).
        jobs["slerp"]["scipy"] = (
            lambda: sp * Rotation.from_rotvec(T * (sp.inv() * sq).as_rotvec()),
            back(sq_first, "slerp", rot),
        )
    if npq is not None:
        np_p, np_q = npq.as_quat_array(P), npq.as_quat_array(Q)
        np_v = npq.from_vector_part(V)
        f = npq.as_float_array
        jobs["multiply"]["numpy-quaternion"] = (lambda: np_p * np_q, lambda r: rot("multiply")(f(r)))
        # rotate_vectors() rotates every vector by every quaternion (an outer product);
        # the pairwise job is q v q̄.
        jobs["rotate"]["numpy-quaternion"] = (
            lambda: npq.as_vector_part(np_q * np_v * np_q.conjugate()),
            close("rotate"),
        )
        jobs["to_matrix"]["numpy-quaternion"] = (lambda: npq.as_rotation_matrix(np_q), close("to_matrix"))
        # nonorthogonal=False: its Shepperd-style direct method, the job ours does; the
        # default (True) fits each matrix by an eigen-decomposition, ~40 µs apiece.
        jobs["from_matrix"]["numpy-quaternion"] = (
            lambda: npq.from_rotation_matrix(m, nonorthogonal=False),
            lambda r: rot("from_matrix")(f(r)),
        )
        # numpy-quaternion's Euler angles are intrinsic ZYZ only.
        jobs["from_euler ZYZ"]["numpy-quaternion"] = (
            lambda: npq.from_euler_angles(ZYZ),
            lambda r: rot("from_euler ZYZ")(f(r)),
        )
        jobs["to_euler ZYZ"]["numpy-quaternion"] = (
            lambda: npq.as_euler_angles(np_q),
            # as_euler_angles returns β in [0, π] but α, γ wrapped differently: compare
            # the rotations the triples build.
            lambda r: _same_rotations(quat.from_euler("ZYZ", r), Q),
        )
        # slerp_evaluate takes single quaternions; np.slerp_vectorized is its ufunc.
        slerp_npq = npq.slerp_evaluate if single else np.slerp_vectorized
        jobs["slerp"]["numpy-quaternion"] = (
            lambda: slerp_npq(np_p, np_q, T),
            lambda r: rot("slerp")(f(r)),
        )
    return jobs


def _scalar_rows(repeat: int):
    """Per-call cost of the scalar fast path next to the array API on one quaternion."""
    a = quat.normalize_s((0.9, 0.1, -0.3, 0.2))
    b = quat.normalize_s((0.2, -0.5, 0.4, 0.7))
    aa, bb = np.array(a), np.array(b)
    v = (0.3, -1.2, 9.8)
    vv = np.array(v)
    w = np.array([0.1, 0.2, -0.3])
    pairs = [
        (
            "multiply",
            lambda: quat.mul_s(a, b),
            lambda: quat.multiply(aa, bb),
            lambda: quat.multiply(aa[None], bb[None]),
        ),
        (
            "rotate",
            lambda: quat.rotate_s(a, v),
            lambda: quat.rotate(aa, vv),
            lambda: quat.rotate(aa[None], vv[None]),
        ),
        (
            "normalize",
            lambda: quat.normalize_s(a),
            lambda: quat.normalize(aa),
            lambda: quat.normalize(aa[None]),
        ),
        (
            "integrate",
            lambda: quat.integrate_s(a, 0.1, 0.2, -0.3, 0.001),
            lambda: quat.integrate(aa, w, 0.001),
            lambda: quat.integrate(aa[None], w[None], 0.001),
        ),
        (
            "to_matrix",
            lambda: quat.to_matrix_s(a),
            lambda: quat.to_matrix(aa),
            lambda: quat.to_matrix(aa[None]),
        ),
        (
            "slerp",
            lambda: quat.slerp_s(a, b, 0.3),
            lambda: quat.slerp(aa, bb, 0.3),
            lambda: quat.slerp(aa[None], bb[None], 0.3),
        ),
    ]
    rows = []
    for name, s_fn, a_fn, k_fn in pairs:
        rows.append(
            {
                "op": name,
                "scalar_s": _time(s_fn, repeat, 0.05),
                "array_one": _time(a_fn, repeat, 0.05),
                "array_batch_of_1": _time(k_fn, repeat, 0.05),
            }
        )
    return rows


def _fmt(sec: float) -> str:
    if sec < 1e-3:
        return f"{sec * 1e6:8.2f} µs"
    return f"{sec * 1e3:8.2f} ms"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sizes", default="1,1000000", help="comma-separated N (default 1,1000000)")
    ap.add_argument("--repeat", type=int, default=5, help="repeats per timing, best kept (default 5)")
    ap.add_argument("--out", type=Path, default=RESULTS, help=f"JSON output (default {RESULTS})")
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    warnings.simplefilter("ignore")  # scipy/numpy-quaternion chatter must not hide the table
    rng = np.random.default_rng(0)
    libs = ["ours", "ours_c", "scipy", "numpy-quaternion"]
    has_c = backend.available()
    results = []
    for n in sizes:
        with backend.using("python"):
            jobs = _jobs(n, rng)  # references computed by the Python reference
        for job, impls in jobs.items():
            row = {"op": job, "n": n}
            for lib in libs:
                # Both of ours go through the same public functions; the backend decides.
                key = "ours" if lib == "ours_c" else lib
                if key not in impls or (lib == "ours_c" and not has_c):
                    row[lib] = None
                    continue
                fn, check = impls[key]
                with backend.using("c" if lib == "ours_c" else "python"):
                    row[lib] = _timed_row(fn, check, lib, job, n, args.repeat, row)
            results.append(row)
            print(f"  timed {job:15s} N={n}", file=sys.stderr)
    with backend.using("python"):
        scalar = _scalar_rows(args.repeat)

    head = (
        f"{'op':16s}{'N':>9s} {'ours (py)':>12s} {'C core':>12s} {'scipy':>12s} {'np-quat':>12s}"
        f" {'scipy/py':>9s} {'npq/py':>8s} {'py/C':>7s}"
    )
    print(head)
    print("-" * len(head))
    for r in results:
        cells = [(_fmt(r[lib]) if r[lib] is not None else f"{'—':>11s}") for lib in libs]
        ratio = lambda a, b: f"{r[a] / r[b]:.2f}x" if r[a] is not None and r[b] is not None else "—"  # noqa: E731
        print(
            f"{r['op']:16s}{r['n']:>9d} {cells[0]:>12s} {cells[1]:>12s} {cells[2]:>12s} {cells[3]:>12s}"
            f" {ratio('scipy', 'ours'):>9s} {ratio('numpy-quaternion', 'ours'):>8s}"
            f" {ratio('ours', 'ours_c'):>7s}"
        )
    print()
    head = (
        f"{'scalar path':16s} {'*_s floats':>12s} {'array (4,)':>12s} {'array (1,4)':>12s} {'(1,4)/_s':>9s}"
    )
    print(head)
    print("-" * len(head))
    for r in scalar:
        print(
            f"{r['op']:16s} {_fmt(r['scalar_s']):>12s} {_fmt(r['array_one']):>12s} "
            f"{_fmt(r['array_batch_of_1']):>12s} {r['array_batch_of_1'] / r['scalar_s']:8.1f}x"
        )

    meta = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__ if Rotation is not None else None,
        "numpy-quaternion": getattr(npq, "__version__", None) if npq is not None else None,
        "compiled_core": has_c,
        "machine": platform.machine(),
        "processor": platform.processor(),
        "unit": "seconds per call (best of repeats); ours = Python reference, ours_c = compiled core",
        "time_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"meta": meta, "batch": results, "scalar": scalar}, indent=2) + "\n")
    print(f"\nwrote {args.out}")
    return 0


def _timed_row(fn, check, lib, job, n, repeat, row):
    """Seconds per call of ``fn``, or None (and a note) when its result is not ours."""
    if not check(fn()):
        # Not the same job: leave it out of the table rather than mislead.
        print(f"  {lib} {job} N={n}: result disagrees with ours, not timed", file=sys.stderr)
        row.setdefault("disagrees", []).append(lib)
        return None
    return _time(fn, repeat, 0.3 if n > 1 else 0.1)


if __name__ == "__main__":
    raise SystemExit(main())
