"""fit_magnetometer against known distortions, degenerate data and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalkit.calibration import InsufficientCoverage, MagCalibration, algebraic_fit, fit_magnetometer
from gimbalkit.errors import GimbalkitError

from .conftest import distortion, tumble_field


def shape_error(cal: MagCalibration, s: np.ndarray, field: float) -> float:
    """Relative Frobenius error of the rotation-invariant shape A = WᵀW / B²."""
    w_true = np.linalg.inv(s)
    a_true = w_true.T @ w_true / field**2
    a = cal.soft_iron.T @ cal.soft_iron / cal.field_uT**2
    return float(np.linalg.norm(a - a_true) / np.linalg.norm(a_true))


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), noise=st.floats(0.05, 1.0))
def test_recovers_random_distortions_within_noise(seed, noise):
    rng = np.random.default_rng(seed)
    s, b = distortion(rng)
    m, _ = tumble_field(rng, 2000)
    raw = m @ s.T + b + rng.normal(scale=noise, size=m.shape)
    cal = fit_magnetometer(raw)
    # Noise-limited: ~noise/sqrt(N/9) per parameter; bounds at ~10x that.
    assert np.linalg.norm(cal.hard_iron - b) < 0.5 * noise + 0.05
    assert shape_error(cal, s, 50.0) < 0.01 * noise + 0.002
    assert np.allclose(cal.soft_iron, cal.soft_iron.T)
    assert np.all(np.linalg.eigvalsh(cal.soft_iron) > 0)
    assert cal.coverage > 0.9
    norms = np.linalg.norm(cal.apply(raw), axis=1)
    assert abs(np.mean(norms) - cal.field_uT) < 0.1 and cal.residual_pct < 3 * noise


def test_field_uT_scales_the_output_and_det_one_by_default():
    rng = np.random.default_rng(3)
    s, b = distortion(rng)
    m, _ = tumble_field(rng, 1500, field_uT=47.0)
    raw = m @ s.T + b + rng.normal(scale=0.2, size=m.shape)
    assert abs(np.linalg.det(fit_magnetometer(raw).soft_iron) - 1.0) < 1e-9
    cal = fit_magnetometer(raw, field_uT=47.0)
    assert abs(cal.field_uT - 47.0) < 0.05
    # with the true magnitude given, the symmetric correction is S^-1 up to its polar rotation
    w = np.linalg.inv(s)
    assert np.allclose(cal.soft_iron.T @ cal.soft_iron, w.T @ w, atol=2e-3)


def test_outliers_are_rejected_and_counted():
    rng = np.random.default_rng(5)
    s, b = distortion(rng)
    m, _ = tumble_field(rng, 2000)
    raw = m @ s.T + b + rng.normal(scale=0.3, size=m.shape)
    raw[100:180] += np.array([40.0, -25.0, 10.0])  # a magnet near the board during the dance
    cal = fit_magnetometer(raw)
    assert cal.outliers >= 75
    assert np.linalg.norm(cal.hard_iron - b) < 0.2


def test_beats_a_plain_algebraic_fit():
    rng = np.random.default_rng(11)
    errs_ours, errs_plain = [], []
    for _ in range(10):
        s, b = distortion(rng)
        m, _ = tumble_field(rng, 800)
        raw = m @ s.T + b + rng.normal(scale=1.0, size=m.shape)
        raw[:20] += rng.normal(scale=30.0, size=(20, 3))
        errs_ours.append(np.linalg.norm(fit_magnetometer(raw).hard_iron - b))
        c, _ = algebraic_fit(raw)
        errs_plain.append(np.linalg.norm(c - b))
    assert np.mean(errs_ours) <= np.mean(errs_plain)


def test_nan_rows_dropped_and_counted():
    rng = np.random.default_rng(2)
    s, b = distortion(rng)
    m, _ = tumble_field(rng, 1000)
    raw = m @ s.T + b
    raw[::10, 1] = np.nan
    cal = fit_magnetometer(raw)
    assert cal.dropped_nan == 100 and cal.samples == 900


def test_dip_from_the_accelerometer_and_gyro_consistency():
    rng = np.random.default_rng(4)
    s, b = distortion(rng)
    m, a = tumble_field(rng, 1500, dip_deg=64.0)
    raw = m @ s.T + b + rng.normal(scale=0.2, size=m.shape)
    # The symmetric correction leaves a small rotation between the magnetometer and the
    # accelerometer (the polar factor of S): the dip agrees to a few degrees.
    cal = fit_magnetometer(raw, acc=a)
    assert cal.dip_deg is not None and abs(cal.dip_deg - 64.0) < 6.0


def test_gyro_consistency_small_for_a_smooth_turn():
    from gimbalkit import quat

    rate, n = 100.0, 6000
    t = np.arange(n) / rate
    # A tumble about a slowly moving axis (rates about two axes): smooth, full coverage.
    w = np.column_stack([0.9 * np.sin(0.31 * t), 0.7 * np.cos(0.17 * t), 0.5 + 0.0 * t])
    q = np.empty((n, 4))
    q[0] = [1.0, 0.0, 0.0, 0.0]
    for k in range(1, n):
        q[k] = quat.integrate(q[k - 1], w[k - 1], 1.0 / rate)
    h = 50.0 * np.array([0.0, 0.5, -0.866])
    m = quat.rotate(quat.conjugate(q), np.broadcast_to(h, (n, 3)))
    rng = np.random.default_rng(0)
    s, b = distortion(rng)
    raw = m @ s.T + b
    cal = fit_magnetometer(raw, gyr=w, rate=rate, field_uT=50.0)
    ideal = MagCalibration(b, np.linalg.inv(s), 50.0)
    assert cal.gyro_consistency_uT_s is not None
    # The symmetric fit differs from the truth by a rotation, which the check sees; it
    # still stays within a few per cent of the field's turning rate (~50 µT/s here).
    assert cal.gyro_consistency_uT_s < 5.0
    assert np.allclose(ideal.apply(raw), m, atol=1e-9)


def test_table_top_spin_is_insufficient_coverage_naming_the_axis():
    rng = np.random.default_rng(9)
    ang = np.linspace(0.0, 12.0, 2000)
    m = np.column_stack([25 * np.cos(ang), 25 * np.sin(ang), np.full_like(ang, -40.0)])
    raw = m + np.array([10.0, -5.0, 3.0]) + rng.normal(scale=0.2, size=m.shape)
    with pytest.raises(InsufficientCoverage, match="z axis") as err:
        fit_magnetometer(raw)
    assert isinstance(err.value, ValueError) and isinstance(err.value, GimbalkitError)


def test_too_narrow_cap_is_insufficient_coverage_listing_missing_directions():
    rng = np.random.default_rng(8)
    n = 2000
    d = rng.normal(size=(n, 3)) * [0.25, 0.25, 0.0] + [0.0, 0.0, 1.0]  # within ~15° of +z
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    raw = 50.0 * d + rng.normal(scale=0.2, size=d.shape)
    with pytest.raises(InsufficientCoverage) as err:
        fit_magnetometer(raw)
    assert "-z" in err.value.missing and err.value.coverage < 0.3


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.zeros((0, 3)), "mag is empty"),
        (np.zeros((10, 2)), r"mag must have shape \(N, 3\)"),
        (np.full((300, 3), np.nan), "all 300 rows contain NaN"),
        (np.ones((20, 3)), "at least 150"),
        ("abc", "mag must"),
    ],
)
def test_bad_input_names_the_argument(bad, match):
    with pytest.raises(ValueError, match=match):
        fit_magnetometer(bad)


def test_misaligned_gyro_is_named():
    rng = np.random.default_rng(1)
    m, a = tumble_field(rng, 400)
    with pytest.raises(ValueError, match="acc has 10 rows but mag has 400"):
        fit_magnetometer(m, acc=a[:10])


def smooth_tumble(rate=100.0, n=9000):
    """Orientation, body rates and specific force of a slow tumble about a wandering axis."""
    from gimbalkit import quat

    t = np.arange(n) / rate
    w = np.column_stack([0.9 * np.sin(0.31 * t), 0.7 * np.cos(0.17 * t), 0.5 + 0.3 * np.sin(0.05 * t)])
    q = np.empty((n, 4))
    q[0] = [1.0, 0.0, 0.0, 0.0]
    for k in range(1, n):
        q[k] = quat.integrate(q[k - 1], w[k - 1], 1.0 / rate)
    acc = quat.rotate(quat.conjugate(q), np.broadcast_to([0.0, 0.0, 9.80665], (n, 3)))
    return q, w, acc


def test_inertial_refinement_ignores_a_field_whose_strength_varies():
    """A room whose field strength changes as the sensor moves (here with its attitude)
    bends a norm-only fit; the direction fit with gyro and accelerometer does not."""
    from gimbalkit import quat

    rate = 100.0
    q, w, acc = smooth_tumble(rate)
    h = np.array([0.0, 25.0, -43.3])
    m_world = np.broadcast_to(h, (len(q), 3))
    m = quat.rotate(quat.conjugate(q), m_world)
    m *= 1.0 + 0.03 * (m[:, :1] / 50.0) ** 2  # up to 3 % stronger when the field lies along ±x
    rng = np.random.default_rng(12)
    s, b = distortion(rng)
    raw = m @ s.T + b + rng.normal(scale=0.1, size=m.shape)
    plain = fit_magnetometer(raw)
    aided = fit_magnetometer(raw, gyr=w, acc=acc, rate=rate)
    assert plain.method == "ellipsoid" and aided.method == "ellipsoid+inertial"
    w_true = np.linalg.inv(s)

    def shape_err(cal):
        a = cal.soft_iron / np.cbrt(np.linalg.det(cal.soft_iron))
        return np.linalg.norm(a - w_true / np.cbrt(np.linalg.det(w_true)))

    assert shape_err(aided) < 0.5 * shape_err(plain)
    assert np.linalg.norm(aided.hard_iron - b) < 0.2  # µT; both fits find the offset
    assert aided.dip_deg == pytest.approx(60.0, abs=1.0)
