"""Explicit conversions to ROS / Eigen / scipy order, scipy Rotation, and ROS roll/pitch/yaw."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from gimbalkit import quat

Rotation = pytest.importorskip("scipy.spatial.transform").Rotation

components = st.floats(-1.0, 1.0, allow_nan=False)
quats = arrays(np.float64, 4, elements=components).filter(lambda q: np.linalg.norm(q) > 1e-3)
angle = st.floats(-math.pi, math.pi, allow_nan=False)


def tf2_set_rpy(roll, pitch, yaw):
    """tf2 ``Quaternion::setRPY`` (tf2/LinearMath/Quaternion.h), returned as (x, y, z, w)."""
    hr, hp, hy = roll / 2, pitch / 2, yaw / 2
    cr, sr, cp, sp, cy, sy = (
        math.cos(hr),
        math.sin(hr),
        math.cos(hp),
        math.sin(hp),
        math.cos(hy),
        math.sin(hy),
    )
    return (
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
        cr * cp * cy + sr * sp * sy,
    )


def same_rotation(p, q):
    p, q = p / np.linalg.norm(p), q / np.linalg.norm(q)
    return min(np.abs(p - q).max(), np.abs(p + q).max()) < 1e-9


@given(quats)
def test_xyzw_round_trip(q):
    np.testing.assert_array_equal(quat.from_xyzw(quat.to_xyzw(q)), q)
    x, y, z, w = quat.to_xyzw(q)
    assert (w, x, y, z) == tuple(q)


def test_xyzw_on_stacks_and_bad_shapes():
    q = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0]])
    np.testing.assert_array_equal(quat.to_xyzw(q), [[0, 0, 0, 1.0], [1.0, 0, 0, 0]])
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 4\)"):
        quat.from_xyzw([0.0, 0.0, 1.0])


@given(quats)
def test_scipy_round_trip_is_the_same_rotation(q):
    r = quat.to_scipy(q)
    np.testing.assert_allclose(r.as_matrix(), quat.to_matrix(quat.normalize(q)), atol=1e-12)
    assert same_rotation(quat.from_scipy(r), q)


def test_from_scipy_matches_scipy_scalar_first():
    r = Rotation.from_euler("zyx", [[0.3, -0.2, 1.1], [2.0, 0.1, -0.5]])
    np.testing.assert_allclose(quat.from_scipy(r), r.as_quat(scalar_first=True), atol=0)
    with pytest.raises(TypeError, match="Rotation"):
        quat.from_scipy([1.0, 0, 0, 0])


@given(angle, st.floats(-1.5, 1.5), angle)
def test_ros_rpy_is_tf2_set_rpy_and_scipy_extrinsic_xyz(roll, pitch, yaw):
    q = quat.from_ros_rpy(roll, pitch, yaw)
    assert same_rotation(q, quat.from_xyzw(tf2_set_rpy(roll, pitch, yaw)))
    assert same_rotation(q, quat.from_scipy(Rotation.from_euler("xyz", [roll, pitch, yaw])))
    assert same_rotation(q, quat.from_euler("ZYX", [yaw, pitch, roll]))
    np.testing.assert_allclose(quat.to_ros_rpy(q), [roll, pitch, yaw], atol=1e-9)


def test_ros_rpy_known_values():
    # yaw 90° turns x (forward) to y (left), REP 103
    q = quat.from_ros_rpy(0.0, 0.0, math.pi / 2)
    np.testing.assert_allclose(quat.rotate(q, [1.0, 0, 0]), [0, 1.0, 0], atol=1e-15)
    np.testing.assert_allclose(
        quat.to_xyzw(quat.from_ros_rpy(math.pi / 2, 0, 0)), [math.sqrt(0.5), 0, 0, math.sqrt(0.5)]
    )


def test_to_scipy_without_scipy_says_what_to_install():
    code = (
        "import sys; sys.modules['scipy'] = None\n"
        "from gimbalkit import quat\n"
        "try:\n    quat.to_scipy([1.0, 0, 0, 0])\n"
        "except ImportError as e:\n    print(e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert "needs scipy" in out.stdout and "pip install scipy" in out.stdout, out.stderr
