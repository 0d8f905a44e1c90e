"""Large inputs run block by block; broadcasting and single quaternions take other
paths. All paths must agree exactly with the plain small-batch evaluation."""

from __future__ import annotations

import numpy as np
import pytest

from gimbalkit import quat
from gimbalkit.quat._blocks import BLOCK  # white-box: the size that switches to blocks

N = 2 * BLOCK + 4321  # above the blocking threshold, with a ragged last block


@pytest.fixture(scope="module")
def big():
    rng = np.random.default_rng(6)
    q = rng.normal(size=(N, 4))
    p = rng.normal(size=(N, 4))
    v = rng.normal(size=(N, 3))
    t = rng.uniform(-0.2, 1.2, size=N)
    return p, q / np.linalg.norm(q, axis=-1, keepdims=True), v, t


def _pieces(fn, *args, size=1000):
    """fn over slices small enough to run unblocked, concatenated."""
    parts = [fn(*(a[s : s + size] for a in args)) for s in range(0, N, size)]
    return np.concatenate(parts)


CASES = {
    "multiply": lambda p, q, v, t: (quat.multiply, (p, q)),
    "rotate": lambda p, q, v, t: (quat.rotate, (p, v)),
    "to_matrix": lambda p, q, v, t: (quat.to_matrix, (p,)),
    "from_matrix": lambda p, q, v, t: (quat.from_matrix, (quat.to_matrix(q) + 1e-9,)),
    "slerp": lambda p, q, v, t: (quat.slerp, (p, q, t)),
    "angle_between": lambda p, q, v, t: (quat.angle_between, (p, q)),
    "from_euler": lambda p, q, v, t: (lambda a: quat.from_euler("ZXY", a), (v,)),
    "to_euler": lambda p, q, v, t: (lambda a: quat.to_euler(a, "xzx"), (q,)),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_blocked_equals_unblocked(name, big):
    fn, args = CASES[name](*big)
    np.testing.assert_array_equal(fn(*args), _pieces(fn, *args))


@pytest.mark.parametrize("name", sorted(CASES))
def test_single_equals_batch(name, big):
    # The one-quaternion path (plain floats) agrees with the batch kernels to rounding.
    fn, args = CASES[name](*big)
    rows = fn(*(a[:50] for a in args))
    for k in range(50):
        np.testing.assert_allclose(fn(*(a[k] for a in args)), rows[k], atol=2e-15, rtol=0)


def test_broadcast_operands_in_blocks(big):
    p, q, v, t = big
    a = p[:3, None, :]  # (3, 1, 4)
    b = q[None, : N // 3 + 7, :]  # (1, M, 4): 3·M rows, blocked
    got = quat.multiply(a, b)
    assert got.shape == (3, N // 3 + 7, 4)
    for i in range(3):
        np.testing.assert_array_equal(got[i], quat.multiply(np.broadcast_to(a[i], b[0].shape), b[0]))
    one = q[0]
    np.testing.assert_array_equal(quat.rotate(one, v), quat.rotate(np.broadcast_to(one, (N, 4)).copy(), v))
    np.testing.assert_array_equal(
        quat.slerp(p[0], q[0], t), _pieces(lambda tt: quat.slerp(p[0], q[0], tt), t)
    )


def test_zero_norm_inside_a_late_block_is_reported_with_its_index(big):
    p = big[0].copy()
    p[N - 3] = 0.0
    for fn in (quat.to_matrix, lambda a: quat.rotate(a, [1.0, 0, 0]), lambda a: quat.slerp(a, a, 0.5)):
        with pytest.raises(ValueError, match=rf"index \({N - 3},\)"):
            fn(p)


def test_strided_and_non_contiguous_inputs(big):
    p, q, v, t = big
    pf = np.asfortranarray(p)
    np.testing.assert_array_equal(quat.multiply(pf, q), quat.multiply(p, q))
    np.testing.assert_array_equal(quat.to_matrix(p[::-2]), quat.to_matrix(p[::-2].copy()))
