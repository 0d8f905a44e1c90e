"""Scoring (gimbalkit.accuracy) against hand-computed cases and an independent oracle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalkit import accuracy, quat


def rot(axis, deg):
    return quat.from_axis_angle(np.asarray(axis, float), math.radians(deg))


def random_quats(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_identical_estimate_scores_zero():
    q = random_quats(np.random.default_rng(0), 50)
    s = accuracy.score(q, q)
    assert s.total_rmse_deg == pytest.approx(0.0, abs=1e-6)
    assert s.heading_rmse_deg == pytest.approx(0.0, abs=1e-6)
    assert s.inclination_rmse_deg == pytest.approx(0.0, abs=1e-6)
    assert s.samples == 50


def test_pure_heading_error_is_heading_only():
    # q_est = Rz(10°) ⊗ q_ref: an earth-frame rotation about the vertical.
    ref = random_quats(np.random.default_rng(1), 20)
    est = quat.multiply(rot([0, 0, 1], 10.0), ref)
    s = accuracy.score(est, ref)
    assert s.total_rmse_deg == pytest.approx(10.0, abs=1e-9)
    assert s.heading_rmse_deg == pytest.approx(10.0, abs=1e-9)
    assert s.inclination_rmse_deg == pytest.approx(0.0, abs=1e-6)


def test_pure_tilt_error_is_inclination_only():
    ref = random_quats(np.random.default_rng(2), 20)
    est = quat.multiply(rot([1, 1, 0], 7.0), ref)  # horizontal earth axis
    s = accuracy.score(est, ref)
    assert s.total_rmse_deg == pytest.approx(7.0, abs=1e-9)
    assert s.heading_rmse_deg == pytest.approx(0.0, abs=1e-6)
    assert s.inclination_rmse_deg == pytest.approx(7.0, abs=1e-9)


def test_sensor_frame_error_is_not_what_is_scored():
    # An error applied on the right (sensor frame) of a tilted reference mixes heading
    # and inclination: the score must use the earth-frame error q_est ⊗ conj(q_ref).
    ref = rot([1, 0, 0], 90.0)[None, :]  # sensor z lies horizontal
    est = quat.multiply(ref, rot([0, 0, 1], 10.0))  # 10° about the sensor's z
    total, heading, incl = (np.degrees(a) for a in accuracy.error_angles(accuracy.error_quaternion(est, ref)))
    assert total[0] == pytest.approx(10.0)
    assert heading[0] == pytest.approx(0.0, abs=1e-9)  # sensor z is the earth's -y here
    assert incl[0] == pytest.approx(10.0)


def test_rmse_by_hand_with_movement_mask_and_nan_reference():
    ref = np.tile([1.0, 0, 0, 0], (5, 1))
    est = np.stack([rot([0, 0, 1], d) for d in (3.0, 4.0, 50.0, 1.0, 2.0)])
    ref[3] = np.nan  # occluded: dropped
    movement = np.array([1, 1, 0, 1, 1])  # sample 2 not scored
    s = accuracy.score(est, ref, movement)
    assert s.samples == 3
    assert s.total_rmse_deg == pytest.approx(math.sqrt((9 + 16 + 4) / 3))
    assert s.heading_rmse_deg == pytest.approx(math.sqrt((9 + 16 + 4) / 3))


def test_angle_formulas_match_readme_definitions():
    rng = np.random.default_rng(3)
    q = random_quats(rng, 200)
    total, heading, incl = accuracy.error_angles(q)
    w, z = q[:, 0], q[:, 3]
    np.testing.assert_allclose(total, 2 * np.arccos(np.abs(w)), atol=1e-12)
    np.testing.assert_allclose(heading, 2 * np.arctan(np.abs(z / w)), atol=1e-12)
    np.testing.assert_allclose(incl, 2 * np.arccos(np.sqrt(w * w + z * z)), atol=1e-7)


def test_total_error_matches_scipy_rotation_oracle():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(4)
    est, ref = random_quats(rng, 100), random_quats(rng, 100)
    total = accuracy.error_angles(accuracy.error_quaternion(est, ref))[0]
    r_est = Rotation.from_quat(est[:, [1, 2, 3, 0]])
    r_ref = Rotation.from_quat(ref[:, [1, 2, 3, 0]])
    np.testing.assert_allclose(total, (r_est * r_ref.inv()).magnitude(), atol=1e-9)


def test_error_quaternion_composes_back_to_the_estimate():
    rng = np.random.default_rng(5)
    est, ref = random_quats(rng, 30), random_quats(rng, 30)
    back = quat.multiply(accuracy.error_quaternion(est, ref), ref)
    np.testing.assert_allclose(np.abs(np.sum(back * est, axis=1)), 1.0, atol=1e-12)


def test_6d_scoring_removes_a_constant_heading_offset_exactly():
    rng = np.random.default_rng(6)
    ref = random_quats(rng, 400)
    tilt = np.stack([rot([1, 0, 0], d) for d in rng.normal(0, 1.0, 400)])
    est = quat.multiply(rot([0, 0, 1], 123.0), quat.multiply(tilt, ref))
    s9 = accuracy.score(est, ref)
    s6 = accuracy.score(est, ref, remove_heading=True)
    assert s9.heading_rmse_deg > 100
    assert s6.heading_offset_deg == pytest.approx(123.0, abs=0.1)
    assert s6.heading_rmse_deg < 0.1
    # inclination does not change with the offset removal
    assert s6.inclination_rmse_deg == pytest.approx(s9.inclination_rmse_deg, rel=1e-9)


def test_heading_offset_wraps_around_pi():
    # Heading errors straddling ±180°: the naive arithmetic mean (≈0°) is the worst answer.
    ref = np.tile([1.0, 0, 0, 0], (4, 1))
    est = np.stack([rot([0, 0, 1], d) for d in (178.0, 179.0, -179.0, -178.0)])
    off = math.degrees(accuracy.heading_offset(est, ref))
    assert abs(abs(off) - 180.0) < 1e-9
    s = accuracy.score(est, ref, remove_heading=True)
    assert s.heading_rmse_deg == pytest.approx(math.sqrt((4 + 1 + 1 + 4) / 4), abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-math.pi, math.pi, allow_nan=False), min_size=1, max_size=25))
def test_circular_mean_is_the_exact_minimiser(angles):
    psi = np.array(angles)
    d = accuracy.circular_least_squares_mean(psi)

    def cost(delta):
        e = (psi - delta + np.pi) % (2 * np.pi) - np.pi
        return float(np.sum(e * e))

    grid = np.linspace(-np.pi, np.pi, 20001)
    best_grid = min(cost(g) for g in grid[::50])
    fine = grid[np.abs(((grid - d + np.pi) % (2 * np.pi)) - np.pi) < 0.01]
    assert cost(d) <= best_grid + 1e-9
    assert cost(d) <= min(cost(g) for g in fine) + 1e-9


def test_heading_offset_matches_brute_force_on_random_data():
    rng = np.random.default_rng(7)
    ref = random_quats(rng, 300)
    noise = np.stack([rot(rng.normal(size=3), abs(d)) for d in rng.normal(0, 20, 300)])
    est = quat.multiply(noise, ref)
    mask = rng.random(300) > 0.3
    off = accuracy.heading_offset(est, ref, mask)
    grid = np.radians(np.arange(-180.0, 180.0, 0.01))

    def heading_ms(delta):
        e = accuracy.error_angles(accuracy.error_quaternion(accuracy.remove_heading_offset(est, delta), ref))[
            1
        ]
        return float(np.mean(e[mask] ** 2))

    brute = grid[int(np.argmin([heading_ms(g) for g in grid[::10]]))]
    assert heading_ms(off) <= heading_ms(brute) + 1e-12


def test_score_rejects_nan_in_scored_estimate_and_bad_shapes():
    ref = np.tile([1.0, 0, 0, 0], (3, 1))
    est = ref.copy()
    est[1] = np.nan
    with pytest.raises(ValueError, match="non-finite rows"):
        accuracy.score(est, ref)
    # not scored: fine
    s = accuracy.score(est, ref, movement=[1, 0, 1])
    assert s.samples == 2
    with pytest.raises(ValueError, match="must both be"):
        accuracy.score(est[:2], ref)
    with pytest.raises(ValueError, match="movement has"):
        accuracy.score(ref, ref, movement=[1, 1])


def test_no_scorable_sample_gives_nan_not_an_exception():
    ref = np.full((3, 4), np.nan)
    s = accuracy.score(np.tile([1.0, 0, 0, 0], (3, 1)), ref, remove_heading=True)
    assert s.samples == 0 and math.isnan(s.total_rmse_deg)
