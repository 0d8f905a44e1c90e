"""The compiled quaternion kernels equal the Python reference of gimbalkit.quat to a few
ulps, on every shape the reference accepts, and refuse bad input with its messages."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from gimbalkit import backend, quat

EPS = np.finfo(float).eps
#: "A few ulps": components of unit quaternions and matrices are at most 1.
ULPS = 8
SEQS = [s for s in ("xyz", "xzy", "yxz", "yzx", "zxy", "zyx", "xyx", "xzx", "yxy", "yzy", "zxz", "zyz")]
ALL_SEQS = SEQS + [s.upper() for s in SEQS]


@pytest.fixture(autouse=True)
def _need_core(core):
    return core


def on(name, fn, *args, **kw):
    with backend.using(name):
        return fn(*args, **kw)


def assert_close(fn, *args, scale=1.0, ulps=ULPS, **kw):
    ref = on("python", fn, *args, **kw)
    got = on("c", fn, *args, **kw)
    assert got.shape == ref.shape and got.dtype == np.float64
    np.testing.assert_allclose(got, ref, rtol=ulps * EPS, atol=ulps * EPS * scale)
    return got


def rand_quat(rng, *shape, scale=1.0):
    return rng.standard_normal(shape + (4,)) * scale


shapes = hnp.array_shapes(min_dims=1, max_dims=3, min_side=1, max_side=5)
elements = st.floats(-4.0, 4.0, allow_nan=False, width=64)


@settings(max_examples=60, deadline=None)
@given(
    p=hnp.arrays(np.float64, st.tuples(st.integers(1, 30), st.just(4)), elements=elements),
    seed=st.integers(0, 2**31),
)
def test_multiply_and_rotate(p, seed):
    rng = np.random.default_rng(seed)
    q = rng.standard_normal(p.shape)
    v = rng.standard_normal(p.shape[:-1] + (3,)) * 10
    assert_close(quat.multiply, p, q, scale=16.0)
    if np.all(np.einsum("...i,...i", p, p) > 1e-6):
        assert_close(quat.rotate, p, v, scale=40.0)
        assert_close(quat.to_matrix, p)


@pytest.mark.parametrize("n", [1, 7, 20000])  # 20000 > 2 * _BLOCK: the reference's block path
def test_kernels_equal_at_sizes(n):
    rng = np.random.default_rng(n)
    p, q = rand_quat(rng, n), rand_quat(rng, n)
    v = rng.standard_normal((n, 3))
    u = quat.normalize(p)
    assert_close(quat.multiply, p, q, scale=8.0)
    assert_close(quat.rotate, p, v, scale=8.0)
    assert_close(quat.to_matrix, p)
    assert_close(quat.from_matrix, on("python", quat.to_matrix, u))
    t = rng.uniform(-0.5, 1.5, n)
    assert_close(quat.slerp, p, q, t, ulps=64)
    assert_close(quat.slerp, u, q, 0.3, ulps=64)


def test_broadcasting_and_layouts():
    rng = np.random.default_rng(3)
    a = rand_quat(rng, 6, 1)
    b = rand_quat(rng, 1, 5)
    assert assert_close(quat.multiply, a, b, scale=8).shape == (6, 5, 4)
    one = rand_quat(rng)
    many = rand_quat(rng, 9)
    assert_close(quat.multiply, one, many, scale=8)
    assert_close(quat.multiply, many, one, scale=8)
    assert_close(quat.rotate, one, rng.standard_normal((9, 3)), scale=8)
    assert_close(quat.rotate, many, [1.0, 2.0, 3.0], scale=8)
    strided = rand_quat(rng, 10, 3)[:, 1]  # non-contiguous rows
    assert_close(quat.multiply, strided, strided, scale=8)
    assert_close(quat.multiply, [1.0, 2.0, 3.0, 4.0], [[0.5, 0, 0, 1]] * 3, scale=8)  # lists
    empty = np.zeros((0, 4))
    assert assert_close(quat.multiply, empty, empty).shape == (0, 4)
    assert assert_close(quat.to_matrix, empty).shape == (0, 3, 3)
    assert_close(quat.slerp, one, many, np.linspace(0, 1, 9), ulps=64)
    assert_close(quat.slerp, many[:, None], many[None, :], 0.25, ulps=64)


def test_from_matrix_every_branch_and_non_orthogonal():
    rng = np.random.default_rng(5)
    q = quat.normalize(rand_quat(rng, 400))
    # Rotations near the identity and half turns about each axis hit all four pivots.
    q[:4] = [[1, 1e-3, 0, 0], [1e-3, 1, 0, 0], [0, 1e-3, 1, 0], [0, 0, 1e-3, 1]]
    m = on("python", quat.to_matrix, q) + 1e-6 * rng.standard_normal((400, 3, 3))
    assert_close(quat.from_matrix, m)
    assert_close(quat.from_matrix, m[0])  # one matrix


@pytest.mark.parametrize("seq", ALL_SEQS)
@pytest.mark.parametrize("degrees", [False, True])
def test_euler_both_ways_every_sequence(seq, degrees):
    rng = np.random.default_rng(len(seq) + ord(seq[0]))
    q = rand_quat(rng, 300)
    ang = on("python", quat.to_euler, q, seq, degrees=degrees)
    unit = 180.0 / np.pi if degrees else 1.0
    assert_close(quat.to_euler, q, seq, degrees=degrees, scale=4 * unit, ulps=16)
    assert_close(quat.from_euler, seq, ang, degrees=degrees, ulps=16)
    assert_close(quat.from_euler, seq, ang[0], degrees=degrees, ulps=16)


@pytest.mark.parametrize("seq", ["ZYX", "xyz", "ZXZ", "yxy"])
def test_gimbal_lock_reported_alike(seq):
    mid = np.pi / 2 if seq[0].lower() != seq[2].lower() else 0.0
    ang = np.array([[0.3, mid, 0.2], [0.1, mid + 1e-9, -0.4], [0.2, 0.4, 0.1]])
    q = on("python", quat.from_euler, seq, ang)
    results = []
    for name in ("python", "c"):
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            results.append(on(name, quat.to_euler, q, seq))
        locks = [x for x in w if issubclass(x.category, quat.GimbalLockWarning)]
        assert len(locks) == 1 and "for 2 of 3" in str(locks[0].message), name
    np.testing.assert_allclose(results[1], results[0], rtol=0, atol=16 * EPS * 4)


@pytest.mark.parametrize(
    "call",
    [
        lambda: quat.multiply([[1, 0, 0, np.nan]], [[1, 0, 0, 0]]),
        lambda: quat.multiply(np.ones((3, 4)), np.ones((2, 4))),
        lambda: quat.multiply(np.ones((3, 3)), np.ones((3, 4))),
        lambda: quat.rotate(np.zeros((3, 4)), np.ones((3, 3))),
        lambda: quat.rotate(np.ones((3, 4)), [[np.inf, 0, 0]] * 3),
        lambda: quat.to_matrix([[0, 0, 0, 0], [1, 0, 0, 0]]),
        lambda: quat.from_matrix(np.full((2, 3, 3), np.nan)),
        lambda: quat.from_matrix(np.ones((2, 3, 2))),
        lambda: quat.slerp(np.zeros((2, 4)), np.ones((2, 4)), 0.5),
        lambda: quat.slerp(np.ones((2, 4)), np.ones((2, 4)), [np.nan, 0.5]),
        lambda: quat.to_euler([[0, 0, 0, 0], [1, 0, 0, 0]], "ZYX"),
        lambda: quat.to_euler(np.ones((2, 4)), "ZZY"),
        lambda: quat.from_euler("ZYX", [[0, np.nan, 0]]),
        lambda: quat.from_euler("ZYX", [[0, 1]]),
    ],
)
def test_bad_input_gives_the_reference_error(call):
    msgs = []
    for name in ("python", "c"):
        with backend.using(name), pytest.raises(ValueError) as exc:
            call()
        msgs.append(str(exc.value))
    assert msgs[0] == msgs[1]


def test_overflow_is_left_to_the_reference():
    """Finite inputs whose product overflows: the core declines, the reference computes."""
    p = np.full((3, 4), 1e300)
    with np.errstate(over="ignore", invalid="ignore"):
        ref = on("python", quat.multiply, p, p)
        got = on("c", quat.multiply, p, p)
    np.testing.assert_array_equal(got, ref)


# --------------------------------------------------------------------------- slerp paths
# The C slerp runs blocks of rows through specialisations (contiguous or broadcast rows,
# unit-norm series or square roots, sine with or without range reduction) and re-does
# flagged rows (t exactly 0 or 1, nlerp rows, extreme norms) by the reference sequence.
# Every path must give each row the same bits, and all stay within the tolerance above.

SLERP_ULPS = 64


@pytest.fixture(params=["avx512", "portable"])
def slerp_pass(request, core):
    """Runs a slerp test on each build of the first pass: the AVX-512 one (only where the
    CPU has AVX-512F) and the portable loop every other machine runs."""
    if request.param == "avx512" and not core.slerp_avx512(True):
        pytest.skip("this CPU has no AVX-512F: only the portable pass runs here")
    core.slerp_avx512(request.param == "avx512")
    yield request.param
    core.slerp_avx512(True)


def _slerp_rows_alone(q0, q1, t, size=7):
    """slerp over small slices (other blocks, other specialisations), concatenated."""
    parts = [quat.slerp(q0[s : s + size], q1[s : s + size], t[s : s + size]) for s in range(0, len(t), size)]
    return np.concatenate(parts)


def _mixed_batch(rng, n=3000):
    """Blocks of unit rows, non-unit rows, t inside and outside [0, 1], interleaved."""
    q0 = quat.normalize(rand_quat(rng, n))
    q1 = quat.normalize(rand_quat(rng, n))
    t = rng.uniform(0.0, 1.0, n)
    scale = np.ones(n)
    scale[300:700] = rng.uniform(0.1, 10.0, 400)  # non-unit block(s)
    scale[1500:1501] = 3.0  # one non-unit row in a unit block
    t[900:1300] = rng.uniform(-3.0, 4.0, 400)  # extrapolation block(s)
    t[2000] = -0.25  # one row outside [0, 1]
    return q0 * scale[:, None], q1 * scale[::-1, None], t


@pytest.mark.usefixtures("slerp_pass")
def test_slerp_specialisations_give_each_row_the_same_bits():
    rng = np.random.default_rng(11)
    q0, q1, t = _mixed_batch(rng)
    with backend.using("c"):
        whole = quat.slerp(q0, q1, t)
        np.testing.assert_array_equal(whole, _slerp_rows_alone(q0, q1, t))
        rev = quat.slerp(q0[::-1].copy(), q1[::-1].copy(), t[::-1].copy())[::-1]
        np.testing.assert_array_equal(whole, rev)
    assert_close(quat.slerp, q0, q1, t, ulps=SLERP_ULPS)


@pytest.mark.usefixtures("slerp_pass")
def test_slerp_broadcast_rows_equal_contiguous_rows():
    rng = np.random.default_rng(12)
    n = 1000
    one = rand_quat(rng)
    many = quat.normalize(rand_quat(rng, n))
    t = rng.uniform(-0.5, 1.5, n)
    tiled = np.ascontiguousarray(np.broadcast_to(one, (n, 4)))
    with backend.using("c"):
        np.testing.assert_array_equal(quat.slerp(one, many, t), quat.slerp(tiled, many, t))
        np.testing.assert_array_equal(quat.slerp(many, one, t), quat.slerp(many, tiled, t))
        np.testing.assert_array_equal(
            quat.slerp(many, many[::-1], 0.3), quat.slerp(many, many[::-1], np.full(n, 0.3))
        )
    assert_close(quat.slerp, one, many, t, ulps=SLERP_ULPS)
    assert_close(quat.slerp, many, one, 0.7, ulps=SLERP_ULPS)


@pytest.mark.usefixtures("slerp_pass")
@pytest.mark.parametrize("t", [0.0, 1.0])
def test_slerp_endpoints_are_the_references_bits(t):
    """t exactly 0 or 1 gives the normalised q0 or (shortest-arc) q1, bit for bit, also
    for non-unit rows and among rows with other t."""
    rng = np.random.default_rng(13)
    q0, q1 = rand_quat(rng, 600), rand_quat(rng, 600)
    ts = rng.uniform(0.0, 1.0, 600)
    ts[::3] = t
    for args in ((q0, q1, t), (q0, q1, ts), (quat.normalize(q0), q1, ts)):
        got, ref = on("c", quat.slerp, *args), on("python", quat.slerp, *args)
        np.testing.assert_array_equal(got[::3], ref[::3])


@pytest.mark.usefixtures("slerp_pass")
@pytest.mark.parametrize("gap", [0.0, 1e-12, 1e-7, 9.9e-7, 1e-6, 1.01e-6, 1e-5, 1e-3])
def test_slerp_nearly_equal_inputs(gap):
    """Around the nlerp threshold (theta = gap / 2 on the sphere) rows switch paths."""
    rng = np.random.default_rng(14)
    a = quat.normalize(rand_quat(rng, 300))
    axis = quat.normalize(np.column_stack([np.zeros(300), rng.standard_normal((300, 3))]))[:, 1:]
    b = quat.multiply(a, quat.from_rotvec(axis * gap * rng.uniform(0.5, 2.0, (300, 1))))
    t = rng.uniform(-0.5, 1.5, 300)
    assert_close(quat.slerp, a, b, t, ulps=SLERP_ULPS)
    assert_close(quat.slerp, 2.5 * a, b, 0.3, ulps=SLERP_ULPS)


@pytest.mark.usefixtures("slerp_pass")
def test_slerp_nearly_opposite_inputs():
    """q0 . q1 near 0: theta near pi/2, the shortest-arc sign flips between rows."""
    rng = np.random.default_rng(15)
    a = quat.normalize(rand_quat(rng, 400))
    perp = rand_quat(rng, 400)
    perp -= np.einsum("ij,ij->i", perp, a)[:, None] * a
    b = quat.normalize(perp) + rng.choice([-1, 1], (400, 1)) * rng.uniform(0, 1e-9, (400, 1)) * a
    b[:50] = quat.normalize(perp[:50])  # exactly (to rounding) orthogonal
    t = rng.uniform(-0.5, 1.5, 400)
    assert_close(quat.slerp, a, b, t, ulps=SLERP_ULPS)
    assert_close(quat.slerp, a, -b, t, ulps=SLERP_ULPS)


@pytest.mark.usefixtures("slerp_pass")
@pytest.mark.parametrize(
    "scale0, scale1",
    [
        (1e-20, 1e20),
        (1e20, 1e20),
        (1e-24, 1e-24),
        (1e-30, 1.0),
        (1e30, 1e-3),
        (1 + 1e-7, 1 - 1e-7),
        (1 + 1.8e-9, 1 - 1.8e-9),
    ],
)
def test_slerp_non_unit_inputs(scale0, scale1):
    """Norms inside the fast path's range, beyond it (re-done by the reference sequence)
    and just outside and inside the unit series' tolerance (|n - 1| < 2^-27)."""
    rng = np.random.default_rng(16)
    a, b = quat.normalize(rand_quat(rng, 300)), quat.normalize(rand_quat(rng, 300))
    t = rng.uniform(-0.5, 1.5, 300)
    assert_close(quat.slerp, scale0 * a, scale1 * b, t, ulps=SLERP_ULPS)


@pytest.mark.usefixtures("slerp_pass")
@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    n=st.integers(1, 700),
    log_scale=st.floats(-8.0, 8.0),
    t_lo=st.floats(-2.0, 1.0),
    t_span=st.floats(0.0, 3.0),
)
def test_slerp_random_batches(seed, n, log_scale, t_lo, t_span):
    rng = np.random.default_rng(seed)
    a = rand_quat(rng, n) * 10.0**log_scale
    b = rand_quat(rng, n)
    t = t_lo + t_span * rng.random(n)
    assert_close(quat.slerp, a, b, t, ulps=SLERP_ULPS)


@pytest.mark.usefixtures("slerp_pass")
def test_slerp_flagged_rows_alike_when_few_or_many():
    """Flagged rows are re-done one by one when few, as vectors when many: same bits."""
    rng = np.random.default_rng(17)
    n = 1000
    q0, q1 = rand_quat(rng, n), rand_quat(rng, n)
    q1[::50] = 1.7 * q0[::50] * (1 + 1e-9)  # nlerp rows (theta ~ 0), sparse
    sparse = rng.uniform(0.0, 1.0, n)
    sparse[::97] = 0.0
    sparse[5::89] = 1.0
    with backend.using("c"):
        few = quat.slerp(q0, q1, sparse)
        many_t0 = quat.slerp(q0, q1, 0.0)
        many_t1 = quat.slerp(q0, q1, np.ones(n))
        dense_nlerp = quat.slerp(q0[::50], q1[::50], sparse[::50])  # all rows nlerp
    np.testing.assert_array_equal(few[::97], many_t0[::97])
    np.testing.assert_array_equal(few[5::89], many_t1[5::89])
    np.testing.assert_array_equal(few[::50], dense_nlerp)
    for t in (sparse, 0.0, 1.0):
        assert_close(quat.slerp, q0, q1, t, ulps=SLERP_ULPS)


def test_slerp_passes_agree_to_a_few_ulps(core):
    """The AVX-512 and portable first passes differ only in rounding (fused multiply-adds,
    norms from |q1 +- q0|^2): a few ulps apart on every kind of row, same flagged rows."""
    if not core.slerp_avx512(True):
        pytest.skip("this CPU has no AVX-512F: only the portable pass runs here")
    rng = np.random.default_rng(18)
    q0, q1, t = _mixed_batch(rng)
    with backend.using("c"):
        fast = quat.slerp(q0, q1, t)
        core.slerp_avx512(False)
        try:
            portable = quat.slerp(q0, q1, t)
        finally:
            core.slerp_avx512(True)
    scale = np.maximum(np.abs(portable), 1.0)
    assert np.max(np.abs(fast - portable) / scale) <= 8 * EPS
