"""Hypothesis properties of the quaternion algebra."""

from __future__ import annotations

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from gimbalkit import quat

_comp = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
#: Quaternions of norm in [0.1, 2]: general (non-unit) ones for the algebra.
quats = st.tuples(_comp, _comp, _comp, _comp).map(np.array).filter(lambda q: 0.1 <= np.linalg.norm(q) <= 2.0)
units = quats.map(lambda q: q / np.linalg.norm(q))
vecs = st.tuples(*(st.floats(-10.0, 10.0, allow_nan=False),) * 3).map(np.array)

PROPS = settings(max_examples=60, deadline=None)


@PROPS
@given(quats, quats, quats)
def test_associativity(p, q, r):
    left = quat.multiply(quat.multiply(p, q), r)
    right = quat.multiply(p, quat.multiply(q, r))
    np.testing.assert_allclose(left, right, atol=1e-14)


@PROPS
@given(quats)
def test_inverse_both_sides(q):
    e = quat.identity()
    np.testing.assert_allclose(quat.multiply(q, quat.inverse(q)), e, atol=1e-14)
    np.testing.assert_allclose(quat.multiply(quat.inverse(q), q), e, atol=1e-14)


@PROPS
@given(quats, quats)
def test_norm_is_multiplicative(p, q):
    assert np.isclose(quat.norm(quat.multiply(p, q)), quat.norm(p) * quat.norm(q), rtol=1e-14)


@PROPS
@given(units, vecs)
def test_rotation_preserves_length(q, v):
    assert np.isclose(np.linalg.norm(quat.rotate(q, v)), np.linalg.norm(v), rtol=1e-13, atol=1e-13)


@PROPS
@given(quats, vecs)
def test_rotation_is_scale_invariant(q, v):
    # q v q⁻¹ does not depend on |q|.
    np.testing.assert_allclose(quat.rotate(q, v), quat.rotate(quat.normalize(q), v), atol=1e-12)


@PROPS
@given(units, units)
def test_matrix_homomorphism(p, q):
    np.testing.assert_allclose(
        quat.to_matrix(quat.multiply(p, q)), quat.to_matrix(p) @ quat.to_matrix(q), atol=1e-14
    )


@PROPS
@given(units, units, vecs)
def test_rotate_composes_like_multiply(p, q, v):
    np.testing.assert_allclose(
        quat.rotate(quat.multiply(p, q), v), quat.rotate(p, quat.rotate(q, v)), atol=1e-12
    )


@PROPS
@given(units, vecs)
def test_double_cover(q, v):
    # q and −q are the same rotation everywhere a rotation is read.
    np.testing.assert_allclose(quat.to_matrix(q), quat.to_matrix(-q), atol=1e-15)
    np.testing.assert_allclose(quat.rotate(q, v), quat.rotate(-q, v), atol=1e-13)
    assert quat.angle_between(q, -q) < 1e-7
    a1, t1 = quat.to_axis_angle(q)
    a2, t2 = quat.to_axis_angle(-q)
    assert t1 == t2
    if q[0] != 0.0:
        np.testing.assert_allclose(quat.to_rotvec(q), quat.to_rotvec(-q), atol=1e-15)
        np.testing.assert_allclose(a1, a2, atol=1e-15)
    else:  # a half turn: n and −n are the same rotation
        np.testing.assert_allclose(np.abs(a1 @ a2), 1.0, atol=1e-15)


@PROPS
@given(units)
def test_matrix_round_trip(q):
    back = quat.from_matrix(quat.to_matrix(q))
    assert back[0] >= 0.0
    # Equal up to the double cover (both signs are possible for a half turn, w = 0).
    err = min(np.abs(back - q).max(), np.abs(back + q).max())
    assert err < 1e-14


def test_axis_angle_of_subnormal_rotations_is_unit():
    """1 / |v| overflows for a subnormal vector part (found by hypothesis: [1, 0, 0, 2.2e-311])."""
    for tiny in (2.2e-311, 5e-324, 1e-308):
        axis, angle = quat.to_axis_angle(np.array([1.0, 0.0, 0.0, tiny]))
        assert np.array_equal(axis, [0.0, 0.0, 1.0]) and angle == 2 * tiny


@PROPS
@example(np.array([1.0, 2.95298871e-161, 0.0, 0.0]))  # squares of |v| underflow (hypothesis found it)
@example(np.array([1.0, 0.0, 0.0, 2.2e-311]))  # 1 / |v| overflows (hypothesis found it)
@given(units)
def test_axis_angle_round_trip(q):
    axis, angle = quat.to_axis_angle(q)
    assert 0.0 <= angle <= np.pi
    assert np.isclose(np.linalg.norm(axis), 1.0, rtol=1e-14)
    assert quat.angle_between(quat.from_axis_angle(axis, angle), q) < 1e-7


@PROPS
@given(units)
def test_rotvec_round_trip(q):
    r = quat.to_rotvec(q)
    assert np.linalg.norm(r) <= np.pi + 1e-15
    back = quat.from_rotvec(r)
    err = min(np.abs(back - q).max(), np.abs(back + q).max())
    assert err < 1e-14


@PROPS
@given(quats)
def test_exp_log_inverse(q):
    np.testing.assert_allclose(quat.exp(quat.log(q)), q, atol=1e-14)


@PROPS
@given(units, units)
def test_angle_between_is_a_metric_on_rotations(p, q):
    a = quat.angle_between(p, q)
    assert 0.0 <= a <= np.pi
    assert np.isclose(a, quat.angle_between(q, p), atol=1e-14)
    _, expected = quat.to_axis_angle(quat.multiply(quat.conjugate(p), q))
    assert np.isclose(a, expected, atol=1e-14)
