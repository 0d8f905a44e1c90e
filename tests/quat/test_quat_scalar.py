"""The scalar fast path equals the array API (to rounding), on plain floats."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalkit import quat

_comp = st.floats(-1.0, 1.0, allow_nan=False)
units = (
    st.tuples(_comp, _comp, _comp, _comp)
    .filter(lambda q: math.sqrt(sum(c * c for c in q)) >= 0.1)
    .map(quat.normalize_s)
)
vecs = st.tuples(*(st.floats(-10.0, 10.0, allow_nan=False),) * 3)
rates = st.tuples(*(st.floats(-20.0, 20.0, allow_nan=False),) * 3)

PROPS = settings(max_examples=80, deadline=None)


def batch(fn, *args):
    """``fn`` on a batch of one: the vectorised kernel, not the single-quaternion path
    (which is built on the scalar functions under test)."""
    out = fn(*(np.asarray(a, dtype=float)[None] for a in args))
    return out[0]


def close(a, b, atol=1e-14):
    np.testing.assert_allclose(np.asarray(a, dtype=float), np.asarray(b), atol=atol, rtol=0)


def is_float_tuple(x, n):
    return isinstance(x, tuple) and len(x) == n and all(type(c) is float for c in x)


@PROPS
@given(units, units)
def test_mul_conj_norm(a, b):
    r = quat.mul_s(a, b)
    assert is_float_tuple(r, 4)
    close(r, batch(quat.multiply, a, b))
    close(quat.conj_s(a), batch(quat.conjugate, a))
    assert math.isclose(quat.norm_s(r), float(batch(quat.norm, r)), rel_tol=1e-15)


@PROPS
@given(units, units)
def test_mul_unpacked_is_mul_on_floats_and_on_component_arrays(a, b):
    r = quat.mul_unpacked_s(*a, *b)
    assert is_float_tuple(r, 4)
    assert r == quat.mul_s(a, b)
    # Component-first arrays: elementwise, the same operation order as on floats.
    pa, pb = np.array([a, b, a]), np.array([b, a, a])
    arrays = np.stack(quat.mul_unpacked_s(*pa.T, *pb.T), axis=-1)
    assert arrays.tolist() == [list(quat.mul_s(x, y)) for x, y in zip(pa.tolist(), pb.tolist())]


@PROPS
@given(vecs.filter(lambda v: math.sqrt(sum(c * c for c in v)) >= 0.1), st.floats(-7.0, 7.0))
def test_from_axis_angle(axis, angle):
    n = math.sqrt(sum(c * c for c in axis))
    unit = tuple(c / n for c in axis)
    r = quat.from_axis_angle_s(unit, angle)
    assert is_float_tuple(r, 4)
    close(r, batch(quat.from_axis_angle, axis, angle), atol=1e-15)


@PROPS
@given(st.tuples(_comp, _comp, _comp, _comp).filter(lambda q: any(q)))
def test_normalize(q):
    if sum(c * c for c in q) < 1e-300:
        return
    close(quat.normalize_s(q), batch(quat.normalize, q), atol=1e-15)


@PROPS
@given(units, vecs)
def test_rotate_both_ways(q, v):
    r = quat.rotate_s(q, v)
    assert is_float_tuple(r, 3)
    close(r, batch(quat.rotate, q, v), atol=1e-13)
    close(quat.rotate_inv_s(q, v), batch(quat.rotate, quat.conj_s(q), v), atol=1e-13)
    close(quat.rotate_inv_s(q, r), v, atol=1e-12)


@PROPS
@given(units)
def test_matrix(q):
    m = quat.to_matrix_s(q)
    assert len(m) == 3 and all(is_float_tuple(row, 3) for row in m)
    close(m, batch(quat.to_matrix, q), atol=4e-15)
    close(quat.from_matrix_s(m), batch(quat.from_matrix, m), atol=1e-15)
    back = np.array(quat.from_matrix_s(m))
    assert min(np.abs(back - q).max(), np.abs(back + q).max()) < 1e-14  # ±: w = 0 is a tie


@PROPS
@given(vecs, units)
def test_rotvec_both_ways(r, q):
    close(quat.from_rotvec_s(r), batch(quat.from_rotvec, r), atol=1e-14)  # |r| up to 17 rad
    close(quat.to_rotvec_s(q), batch(quat.to_rotvec, q), atol=1e-14)
    close(quat.from_rotvec_s((0.0, 0.0, 0.0)), quat.identity(), atol=0)
    close(quat.to_rotvec_s((1.0, 0.0, 0.0, 0.0)), [0.0, 0.0, 0.0], atol=0)


@PROPS
@given(units, rates, st.floats(0.0, 0.05))
def test_integrate(q, w, dt):
    r = quat.integrate_s(q, *w, dt)
    assert is_float_tuple(r, 4)
    close(r, batch(quat.integrate, q, w, dt), atol=1e-15)


@PROPS
@given(units, units, st.floats(0.0, 1.0))
def test_slerp(a, b, t):
    r = quat.slerp_s(a, b, t)
    assert is_float_tuple(r, 4)
    close(r, batch(quat.slerp, a, b, t), atol=1e-14)


def test_slerp_nearly_coincident_and_endpoints():
    a = quat.normalize_s((0.9, 0.1, -0.3, 0.2))
    b = quat.mul_s(a, quat.from_rotvec_s((1e-9, 0.0, 0.0)))
    for t in (0.0, 0.3, 1.0):
        r = quat.slerp_s(a, b, t)
        assert all(math.isfinite(c) for c in r)
        close(r, batch(quat.slerp, a, b, t), atol=1e-15)
    far = quat.from_rotvec_s((0.0, 2.0, 1.0))
    assert quat.slerp_s(a, far, 0.0) == a
    close(quat.slerp_s(a, far, 1.0), far if np.dot(a, far) >= 0 else [-c for c in far], atol=1e-16)


@PROPS
@given(units, units)
def test_angle_between(p, q):
    a = quat.angle_between_s(p, q)
    assert type(a) is float
    assert math.isclose(a, float(batch(quat.angle_between, p, q)), abs_tol=1e-15)
