"""Euler angles beyond the scipy oracle: meaning, precision near lock, the warning."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest

from gimbalkit import quat

#: The 12 axis sequences, lowercase (extrinsic); .upper() gives the intrinsic ones.
SEQUENCES = ["".join(p) for p in itertools.product("xyz", repeat=3) if p[0] != p[1] != p[2]]


ALL = SEQUENCES + [s.upper() for s in SEQUENCES]


def test_there_are_twelve_sequences_of_each_kind():
    assert len(set(SEQUENCES)) == 12
    assert sorted(s for s in SEQUENCES if s[0] == s[2]) == ["xyx", "xzx", "yxy", "yzy", "zxz", "zyz"]


def test_zyx_is_yaw_pitch_roll_about_moving_axes():
    yaw, pitch, roll = 0.7, -0.4, 1.2
    e = lambda axis, a: quat.from_axis_angle(axis, a)  # noqa: E731
    expected = quat.multiply(quat.multiply(e([0, 0, 1], yaw), e([0, 1, 0], pitch)), e([1, 0, 0], roll))
    np.testing.assert_allclose(quat.from_euler("ZYX", [yaw, pitch, roll]), expected, atol=1e-16)
    # Extrinsic spelling with the angles reversed is the same rotation.
    np.testing.assert_allclose(quat.from_euler("xyz", [roll, pitch, yaw]), expected, atol=1e-16)
    np.testing.assert_allclose(quat.to_euler(expected, "ZYX"), [yaw, pitch, roll], atol=1e-15)


@pytest.mark.parametrize("seq", ALL)
@pytest.mark.parametrize("delta", [1e-4, 1e-6, 1e-7 * 1.5])
def test_middle_angle_precision_survives_near_lock(seq, delta):
    # A bare asin would lose ~1e-16/delta of the middle angle here (1e-10 at 1e-6);
    # the atan2 form keeps it to rounding.
    proper = seq[0].lower() == seq[2].lower()
    for middle in [delta, np.pi - delta] if proper else [np.pi / 2 - delta, -np.pi / 2 + delta]:
        angles = np.array([0.9, middle, -0.6])
        with warnings.catch_warnings():
            warnings.simplefilter("error", quat.GimbalLockWarning)  # outside the band
            got = quat.to_euler(quat.from_euler(seq, angles), seq)
        assert abs(got[1] - middle) < 1e-14
        # The rotation comes back to rounding even where the outer angles are ill-conditioned.
        assert quat.angle_between(quat.from_euler(seq, got), quat.from_euler(seq, angles)) < 1e-14
        # ... and the outer angles individually to ~1e-16/delta.
        np.testing.assert_allclose(got[[0, 2]], angles[[0, 2]], atol=5e-16 / delta + 1e-14)


@pytest.mark.parametrize("seq", ALL)
def test_exact_lock_third_angle_zero_round_trip(seq):
    proper = seq[0].lower() == seq[2].lower()
    for middle in [0.0, np.pi] if proper else [np.pi / 2, -np.pi / 2]:
        q = quat.from_euler(seq, [0.4, middle, 1.3])
        with pytest.warns(quat.GimbalLockWarning):
            got = quat.to_euler(q, seq)
        assert got[2] == 0.0
        assert abs(got[1] - middle) < 1e-12
        assert quat.angle_between(quat.from_euler(seq, got), q) < 1e-14


def test_identity_is_proper_euler_lock():
    with pytest.warns(quat.GimbalLockWarning):
        got = quat.to_euler(quat.identity(), "ZXZ")
    np.testing.assert_array_equal(got, [0.0, 0.0, 0.0])


def test_gimbal_lock_warning_is_a_filterable_user_warning():
    assert issubclass(quat.GimbalLockWarning, UserWarning)
    q = quat.from_euler("ZYX", [0.1, np.pi / 2, 0.2])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", quat.GimbalLockWarning)
        quat.to_euler(q, "ZYX")  # silenced, not raised


def test_warning_counts_locked_rotations_once_per_call():
    angles = np.zeros((5, 3))
    angles[:2, 1] = np.pi / 2
    angles[2:, 1] = 0.3
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        got = quat.to_euler(quat.from_euler("ZYX", angles), "ZYX")
    locks = [w for w in caught if issubclass(w.category, quat.GimbalLockWarning)]
    assert len(locks) == 1
    assert "2 of 5" in str(locks[0].message)
    np.testing.assert_array_equal(got[:2, 2], 0.0)
    np.testing.assert_allclose(got[2:], angles[2:], atol=1e-15)


def test_tolerance_keyword_widens_and_narrows_the_band():
    q = quat.from_euler("ZYX", [0.5, np.pi / 2 - 1e-5, 0.2])
    with warnings.catch_warnings():
        warnings.simplefilter("error", quat.GimbalLockWarning)
        quat.to_euler(q, "ZYX")  # default band 1e-7: not locked
    with pytest.warns(quat.GimbalLockWarning):
        wide = quat.to_euler(q, "ZYX", tolerance=1e-4)
    assert wide[2] == 0.0
    assert quat.angle_between(quat.from_euler("ZYX", wide), q) <= 2e-5
    with pytest.raises(ValueError, match="tolerance"):
        quat.to_euler(q, "ZYX", tolerance=-1.0)


def test_shapes_and_degrees():
    angles = np.random.default_rng(1).uniform(-1, 1, size=(2, 3, 3))
    q = quat.from_euler("XYZ", angles)
    assert q.shape == (2, 3, 4)
    assert quat.to_euler(q, "XYZ").shape == (2, 3, 3)
    np.testing.assert_allclose(quat.to_euler(q, "XYZ", degrees=True), np.rad2deg(angles), atol=1e-12)
    assert quat.from_euler("zyx", [90.0, 0.0, 0.0], degrees=True) == pytest.approx(
        [np.sqrt(0.5), 0, 0, np.sqrt(0.5)]
    )


def test_outer_angles_wrap_into_minus_pi_pi():
    q = quat.from_euler("ZYX", [3.0, 0.2, -3.0])
    got = quat.to_euler(-q, "ZYX")  # −q walks the atan2s round by π
    assert np.all(np.abs(got) <= np.pi)
    np.testing.assert_allclose(got, [3.0, 0.2, -3.0], atol=1e-14)


@pytest.mark.parametrize("seq", ["xyzz", "xy", "XyZ", "xxy", "zyy", "abc", "", 3, None, "ZYX "])
def test_unknown_sequence_is_rejected_by_name(seq):
    with pytest.raises(ValueError, match="seq must be"):
        quat.from_euler(seq, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="seq must be"):
        quat.to_euler(quat.identity(), seq)


def test_bad_angles_are_rejected_by_name():
    with pytest.raises(ValueError, match=r"angles must have shape \(\.\.\., 3\)"):
        quat.from_euler("ZYX", [0.0, 0.0])
    with pytest.raises(ValueError, match="angles must be finite"):
        quat.from_euler("ZYX", [0.0, np.nan, 0.0])
    with pytest.raises(ValueError, match="q must be non-zero"):
        quat.to_euler([0.0, 0.0, 0.0, 0.0], "ZYX")
