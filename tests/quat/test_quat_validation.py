"""Bad input: ValueError naming the argument and what was expected."""

from __future__ import annotations

import numpy as np
import pytest

from gimbalkit import quat

Q = quat.from_euler("ZYX", [0.1, 0.2, 0.3])


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: quat.multiply([1, 0, 0], Q), r"p must have shape \(\.\.\., 4\)"),
        (lambda: quat.multiply(Q, np.ones((2, 5))), r"q must have shape \(\.\.\., 4\).*\(2, 5\)"),
        (lambda: quat.multiply(Q, 1.0), r"q must have shape"),
        (lambda: quat.multiply(Q, "abcd"), r"q must be array_like of real numbers.*dtype <U4"),
        (lambda: quat.multiply(Q, [1, 2, 3, "x"]), r"q must be array_like of real numbers"),
        (lambda: quat.multiply(Q, np.ones(4) * 1j), r"q must be array_like of real numbers.*complex"),
        (lambda: quat.multiply(Q, [[1, 0, 0, 0], [1, 0]]), r"q must be array_like of real numbers"),
        (lambda: quat.slerp(Q, Q, "0.5"), r"t must be a real number"),
        (lambda: quat.from_matrix([["a"] * 3] * 3), r"m must be array_like of real numbers"),
        (lambda: quat.multiply(np.ones((3, 4)), np.ones((2, 4))), r"broadcast|shape"),
        (lambda: quat.rotate(Q, [1, 2]), r"v must have shape \(\.\.\., 3\)"),
        (lambda: quat.to_matrix(np.ones(3)), r"q must have shape"),
        (lambda: quat.from_matrix(np.eye(4)), r"m must have shape \(\.\.\., 3, 3\)"),
        (lambda: quat.from_matrix(np.ones(3)), r"m must have shape"),
        (lambda: quat.from_axis_angle([1, 0], 0.3), r"axis must have shape"),
        (lambda: quat.from_rotvec(np.ones((4, 2))), r"r must have shape"),
    ],
)
def test_wrong_shapes(call, match):
    with pytest.raises(ValueError, match=match):
        call()


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: quat.multiply([np.nan, 0, 0, 0], Q), r"p must be finite.*index \(0,\)"),
        (lambda: quat.normalize(np.array([[1, 0, 0, 0], [0, np.inf, 0, 0]])), r"q must be finite.*\(1, 1\)"),
        (lambda: quat.rotate(Q, [0, np.nan, 0]), r"v must be finite"),
        (lambda: quat.from_matrix(np.full((3, 3), np.nan)), r"m must be finite"),
        (lambda: quat.from_axis_angle([1, 0, 0], np.nan), r"angle must be finite"),
        (lambda: quat.to_euler([1, 0, np.nan, 0], "ZYX"), r"q must be finite"),
    ],
)
def test_non_finite(call, match):
    with pytest.raises(ValueError, match=match):
        call()


@pytest.mark.parametrize(
    "fn",
    [
        quat.normalize,
        quat.inverse,
        quat.to_matrix,
        quat.to_axis_angle,
        quat.to_rotvec,
        quat.log,
        lambda q: quat.rotate(q, [1.0, 0.0, 0.0]),
        lambda q: quat.angle_between(Q, q),
        lambda q: quat.to_euler(q, "XYZ"),
    ],
)
def test_zero_norm_quaternion(fn):
    q = np.array([[1.0, 0, 0, 0], [0.0, 0, 0, 0]])
    with pytest.raises(ValueError, match=r"q must be non-zero quaternions.*index \(1,\)"):
        fn(q)


def test_zero_axis_and_zero_scalar_norm():
    with pytest.raises(ValueError, match="axis must be non-zero"):
        quat.from_axis_angle([0, 0, 0], 1.0)
    with pytest.raises(ValueError, match="non-zero, finite"):
        quat.normalize_s((0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="non-zero, finite"):
        quat.normalize_s((float("nan"), 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="non-zero, finite"):
        quat.normalize_s((float("inf"), 0.0, 0.0, 0.0))


def test_integer_and_boolean_input_is_accepted_as_float():
    np.testing.assert_array_equal(quat.multiply([1, 0, 0, 0], np.array([0, 1, 0, 0])), [0.0, 1.0, 0.0, 0.0])
    assert quat.rotate([1, 0, 0, 0], [True, False, False]).dtype == np.float64


@pytest.mark.parametrize(
    "fn",
    [
        lambda e: quat.multiply(e, e),
        lambda e: quat.rotate(e, np.zeros((0, 3))),
        quat.to_matrix,
        lambda e: quat.from_matrix(np.zeros((0, 3, 3))),
        lambda e: quat.to_euler(e, "ZYX"),
        lambda e: quat.from_euler("zyx", np.zeros((0, 3))),
        lambda e: quat.slerp(e, e, 0.5),
        lambda e: quat.angle_between(e, e),
        quat.normalize,
        lambda e: quat.integrate(e, np.zeros((0, 3)), 0.1),
    ],
)
def test_empty_batches_give_empty_results(fn):
    out = fn(np.zeros((0, 4)))
    assert out.shape[0] == 0
