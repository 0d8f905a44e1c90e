"""World-frame converters between ENU, NED and NWU."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from gimbalkit import quat

V = np.array([1.0, 2.0, 3.0])  # in ENU: 1 East, 2 North, 3 Up


def test_vector_conversions_by_hand():
    np.testing.assert_array_equal(quat.enu_to_ned_vector(V), [2.0, 1.0, -3.0])
    np.testing.assert_array_equal(quat.enu_to_nwu_vector(V), [2.0, -1.0, 3.0])
    ned = np.array([2.0, 1.0, -3.0])
    np.testing.assert_array_equal(quat.ned_to_nwu_vector(ned), [2.0, -1.0, 3.0])
    np.testing.assert_array_equal(quat.ned_to_enu_vector(ned), V)
    np.testing.assert_array_equal(quat.nwu_to_enu_vector([2.0, -1.0, 3.0]), V)
    np.testing.assert_array_equal(quat.nwu_to_ned_vector([2.0, -1.0, 3.0]), ned)


@pytest.mark.parametrize("src, dst", list(itertools.product(quat.FRAMES, repeat=2)))
def test_round_trips_and_rotation_consistency(src, dst, unit_quats):
    v = np.random.default_rng(5).normal(size=(len(unit_quats), 3))
    np.testing.assert_array_equal(quat.convert_vector(quat.convert_vector(v, src, dst), dst, src), v)
    # Rotating in src then converting equals converting the orientation and rotating.
    q_dst = quat.convert_orientation(unit_quats, src, dst)
    np.testing.assert_allclose(
        quat.rotate(q_dst, v), quat.convert_vector(quat.rotate(unit_quats, v), src, dst), atol=1e-14
    )
    np.testing.assert_allclose(quat.norm(q_dst), 1.0, rtol=1e-15)
    r = quat.frame_rotation(src, dst)
    np.testing.assert_allclose(quat.rotate(r, v), quat.convert_vector(v, src, dst), atol=1e-14)


def test_level_sensor_facing_north_in_each_frame():
    # Sensor x along North, z up: in ENU that is a 90° yaw.
    q_enu = quat.from_axis_angle([0, 0, 1], np.pi / 2)
    q_ned = quat.enu_to_ned_orientation(q_enu)
    q_nwu = quat.enu_to_nwu_orientation(q_enu)
    np.testing.assert_allclose(quat.rotate(q_ned, [1, 0, 0]), [1, 0, 0], atol=1e-15)  # North
    np.testing.assert_allclose(quat.rotate(q_ned, [0, 0, 1]), [0, 0, -1], atol=1e-15)  # Up = −D
    np.testing.assert_allclose(quat.rotate(q_nwu, [1, 0, 0]), [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(quat.rotate(q_nwu, [0, 0, 1]), [0, 0, 1], atol=1e-15)
    for back, q in ((quat.ned_to_enu_orientation, q_ned), (quat.nwu_to_enu_orientation, q_nwu)):
        assert quat.angle_between(back(q), q_enu) < 1e-15
    assert quat.angle_between(quat.nwu_to_ned_orientation(q_nwu), q_ned) < 1e-15
    assert quat.angle_between(quat.ned_to_nwu_orientation(q_ned), q_nwu) < 1e-15


def test_frame_names_case_insensitive_and_unknown_rejected():
    np.testing.assert_array_equal(quat.convert_vector(V, "enu", "ned"), [2.0, 1.0, -3.0])
    with pytest.raises(ValueError, match="dst must be one of"):
        quat.convert_vector(V, "ENU", "NEU")
    with pytest.raises(ValueError, match="src must be one of"):
        quat.convert_orientation(quat.identity(), 1, "ENU")
