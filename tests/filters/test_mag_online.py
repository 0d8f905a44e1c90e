"""The flagship's online magnetometer calibration (gimbalkit.filters._mag_online): it
recovers a known board's hard and soft iron, holds heading on the gyro until it has
converged, is not fooled by a disturbance, can be switched off or seeded, and its C twin
computes what the Python reference computes."""

from __future__ import annotations

import numpy as np
import pytest

from gimbalkit import backend, quat
from gimbalkit.calibration import CalibrationFile, MagCalibration, save
from gimbalkit.errors import ConfigError
from gimbalkit.filters._mag_online import MagCalibrationState, OnlineMagCalibration

#: Equality bar per quaternion component between the C twin and the reference (as
#: tests/ccore/test_filters_equal.py).
TOL = 1e-9


def _reference():
    with backend.using("python"):
        from gimbalkit import filters

        return filters.filter_class("robust")


def _heading_deg(q_est, q_ref):
    e = quat.multiply(np.atleast_2d(q_est), quat.conjugate(np.atleast_2d(q_ref)))
    return np.degrees(2 * np.arctan(np.abs(e[:, 3] / e[:, 0])))


@pytest.fixture(scope="module")
def board_run():
    """90 s of hand-held-like motion at 100 Hz through a MEMS IMU whose magnetometer sits
    on a board with 25 µT of hard iron and 12 % soft iron (gimbalsim.board_iron)."""
    from gimbalsim.board_iron import random_board
    from gimbalsim.imu_model import ImuModel
    from gimbalsim.motion import random_motion

    truth = random_motion(90.0, rate=100.0, seed=12, rms_rate=1.0, max_frequency=0.6)
    meas = ImuModel.typical_mems(seed=4).measure(truth)
    board = random_board(5)
    return truth, meas, board, board.distort(np.asarray(meas.mag, float))


def _run(f, meas, mag, every=None, chunk=1):
    """Run in chunks of ``chunk`` samples (run continues from the state); ``every(i, f)``
    after each chunk ending at sample ``i``."""
    n = len(meas.gyr)
    q = np.empty((n, 4))
    for i in range(0, n, chunk):
        j = min(n, i + chunk)
        q[i:j] = f.run(meas.gyr[i:j], meas.acc[i:j], mag[i:j])
        if every is not None:
            every(j - 1, f)
    return q


def test_converges_to_the_board_and_then_gives_an_accurate_heading(board_run):
    truth, meas, board, raw = board_run
    f = _reference()(truth.rate, mag_online=True)
    converged_at = []
    q = _run(f, meas, raw, lambda i, f: converged_at.append(i) if f.mag_calibration.converged else None, 50)
    state = f.mag_calibration
    assert isinstance(state, MagCalibrationState) and state.converged and state.fits > 10
    t_conv = converged_at[0] / truth.rate
    assert t_conv < 30.0, f"converged only at {t_conv:.1f} s"
    # Hard iron within ~2 % of the 50 µT field, the soft iron's shape within 3 %: the
    # estimate times the board's soft iron is the identity up to scale.
    assert np.linalg.norm(state.hard_iron - board.hard) < 1.0
    shape = state.soft_iron @ board.soft
    shape /= np.cbrt(np.linalg.det(shape))
    assert np.linalg.norm(shape - np.eye(3)) < 0.03
    assert abs(np.linalg.det(state.soft_iron) - 1.0) < 1e-9
    assert np.allclose(state.soft_iron, state.soft_iron.T)
    assert 0.0 < state.coverage <= 1.0 and state.calibration.method == "online"
    assert state.sigma_hard_uT < 0.05 * state.calibration.field_uT
    # After convergence (and the heading's running mean), the heading is the calibrated one.
    head = _heading_deg(q, truth.quat)
    late = truth.t > t_conv + 20.0
    assert np.sqrt(np.mean(head[late] ** 2)) < 2.0
    # The raw field, used as given, is far worse.
    g = _reference()(truth.rate, mag_online=False)
    head_raw = _heading_deg(g.run(meas.gyr, meas.acc, raw), truth.quat)
    assert np.sqrt(np.mean(head_raw[late] ** 2)) > 5.0 * np.sqrt(np.mean(head[late] ** 2))


def test_heading_is_held_on_the_gyro_until_converged(board_run):
    truth, meas, _, raw = board_run
    f = _reference()(truth.rate, mag_online=True)
    offsets, converged, turned = [], [], []

    def record(i, f):
        # q9 = q_delta ⊗ q6: the heading correction is q9 ⊗ q6⁻¹.
        d = quat.multiply(f.quaternion, quat.conjugate(f.quaternion_6d))
        offsets.append(d * np.sign(d[0]))
        converged.append(f.mag_calibration.converged)
        turned.append(f._mag_online.turned)

    _run(f, meas, raw, record, 10)
    offsets, converged, turned = np.array(offsets), np.array(converged), np.array(turned)
    first = int(np.argmax(converged))
    held = int(np.argmax(turned))  # the first chunk ending after the sensor turned
    assert 0 < held and first - held > 3, "converged as the sensor turned: nothing was held"
    before = offsets[held:first]
    assert np.max(np.abs(before - before[0])) < 1e-12  # frozen: the gyro alone turns q9
    assert np.max(np.abs(offsets[first + 1 :] - before[0])) > 1e-3  # the field is used after


def test_field_is_used_as_given_until_the_sensor_turns():
    """While the sensor has not turned, every hard iron fits its readings alike: the filter
    follows the field as given, exactly as with the calibration off (so a calibrated
    sensor's heading settles at rest instead of staying at its first sample's); once the
    sensor turns, heading is held until the calibration converges."""
    from gimbalsim.imu_model import ImuModel
    from gimbalsim.motion import random_motion

    still = random_motion(20.0, rate=100.0, seed=3, rms_rate=0.0, max_frequency=0.6)
    moving = random_motion(20.0, rate=100.0, seed=3, rms_rate=1.0, max_frequency=0.6)
    for truth, turns in ((still, False), (moving, True)):
        meas = ImuModel.typical_mems(seed=4).measure(truth)
        mag = np.asarray(meas.mag, float)
        on = _reference()(truth.rate, mag_online=True)
        q_on = on.run(meas.gyr, meas.acc, mag)
        q_off = _reference()(truth.rate).run(meas.gyr, meas.acc, mag)
        assert on._mag_online.turned is turns
        if not turns:
            np.testing.assert_array_equal(q_on, q_off)
            assert not on.mag_calibration.converged
        else:
            assert np.max(np.abs(q_on - q_off)) > 1e-6


def _stages(f, meas, raw, rate):
    """Run ``f`` in 0.5 s chunks; the orientations and the first sample (index) of stage 1
    and of stage 2 (None: never)."""
    first = {}

    def record(i, f):
        s = f.mag_calibration
        if s.stage == 1:
            np.testing.assert_array_equal(s.soft_iron, np.eye(3))  # hard iron alone
            first.setdefault(1, i)
        if s.stage == 2 and 2 not in first:
            first[2] = i

    q = _run(f, meas, raw, record, int(rate / 2))
    return q, first.get(1), first.get(2)


def test_hard_iron_stage_first_gives_a_heading_within_seconds(board_run, monkeypatch):
    """Stage 1 (hard iron alone) is accepted within seconds of rotation, long before the
    full fit, and its heading is far better than the raw first sample's held on the gyro
    (what the filter shows when stage 1 is never accepted)."""
    from gimbalkit.filters import _mag_online

    truth, meas, _, raw = board_run
    q, one, two = _stages(_reference()(truth.rate, mag_online=True), meas, raw, truth.rate)
    assert one is not None and two is not None and one < two
    assert one / truth.rate < 5.0, f"stage 1 only at {one / truth.rate:.1f} s"
    window = (truth.t > one / truth.rate + 1.0) & (truth.t < two / truth.rate)
    assert window.sum() > 2 * truth.rate
    head = _heading_deg(q, truth.quat)[window]
    monkeypatch.setattr(_mag_online, "HARD_SIGMA", 0.0)  # stage 1 never accepted
    q_held, one_held, _ = _stages(_reference()(truth.rate, mag_online=True), meas, raw, truth.rate)
    assert one_held is None
    held = _heading_deg(q_held, truth.quat)[window]
    assert np.sqrt(np.mean(head**2)) < 0.5 * np.sqrt(np.mean(held**2))


def _cone_run(rate=100.0, seconds=120.0, amplitude_deg=20.0, seed=3):
    """Raw field and rate of a sensor rocking within a cone of ``amplitude_deg`` about two
    axes (a translation trial's wrist motion): the field's directions cover a small cap."""
    from gimbalsim.board_iron import random_board

    rng = np.random.default_rng(seed)
    n = int(seconds * rate)
    t = np.arange(n) / rate
    a = np.radians(amplitude_deg)
    # Rotation vector (body = world at t = 0) and its rate; the small-angle body rate
    # equals the rotation vector's derivative to first order, exact enough for the test:
    # the field is computed from the same integrated rates.
    w = np.stack([a * 2.1 * np.cos(2.1 * t), a * 1.3 * np.cos(1.3 * t + 1.0), 0.2 * np.cos(0.7 * t)], axis=1)
    q = np.empty((n, 4))
    q[0] = (1.0, 0.0, 0.0, 0.0)
    for i in range(1, n):
        q[i] = quat.normalize(quat.multiply(q[i - 1], quat.from_rotvec(0.5 * (w[i] + w[i - 1]) / rate)))
    h = np.array([0.0, 19.0, -45.0])
    m = quat.rotate(quat.conjugate(q), h) + 0.3 * rng.standard_normal((n, 3))
    return random_board(7).distort(m), w


def test_full_fit_needs_coverage(monkeypatch):
    """Rocking within a cone: the kinematic fit alone would take a soft iron from ~0.1 of
    the sphere; the coverage gate keeps the estimate at the hard iron."""
    from gimbalkit.filters import _mag_online

    raw, w = _cone_run()

    def final(c):
        for (mx, my, mz), (wx, wy, wz) in zip(raw.tolist(), w.tolist()):
            c.step(mx, my, mz, wx, wy, wz, 0.01, False)
        return c

    c = final(OnlineMagCalibration())
    assert c.stage < 2 and c.coverage < _mag_online.FULL_MIN_COVERAGE
    monkeypatch.setattr(_mag_online, "FULL_MIN_COVERAGE", 0.0)
    assert final(OnlineMagCalibration()).stage == 2  # what the gate stops


def test_covariance_says_heading_unknown_until_converged(board_run):
    """Before the calibration converges the heading variance is π²/3 (unknown, as in 6D)
    and uncorrelated with the tilt; at stage 1 it shrinks to a disturbed field's; with
    the full fit, to an undisturbed one's, and the heading error stays within it."""
    from gimbalkit.filters._covariance import HEADING_VARIANCE_CAP, CovarianceParams

    truth, meas, _, raw = board_run
    _, one, two = _stages(_reference()(truth.rate, mag_online=True), meas, raw, truth.rate)
    f = _reference()(truth.rate, mag_online=True)
    q, P = f.run(meas.gyr, meas.acc, raw, with_covariance=True)
    floor = CovarianceParams().heading_sigma_floor ** 2
    before = slice(0, one - int(truth.rate))  # the stage is seen at 0.5 s chunks
    np.testing.assert_allclose(P[before, 2, 2], HEADING_VARIANCE_CAP + floor, rtol=0, atol=1e-12)
    assert np.all(P[before, 2, :2] == 0.0) and np.all(P[before, :2, 2] == 0.0)
    sigma = np.degrees(np.sqrt(P[:, 2, 2]))
    stage1 = slice(one + int(2 * truth.rate), two)
    stage2 = slice(two + int(20 * truth.rate), None)
    assert 3.0 < np.median(sigma[stage1]) < 40.0
    assert np.median(sigma[stage2]) < 3.0
    head = _heading_deg(q, truth.quat)
    for part in (stage1, stage2):
        assert np.mean(head[part] <= 3.0 * sigma[part]) > 0.95


def test_not_fooled_by_a_magnetic_disturbance(board_run):
    """A magnet near the path after convergence: the calibration stays where it was."""
    from gimbalsim.imu_model import ImuModel
    from gimbalsim.motion import MagneticDisturbance, apply_magnetic_disturbances

    truth, _, board, _ = board_run
    dist = apply_magnetic_disturbances(
        truth, [MagneticDisturbance(60.0, 75.0, (25.0, 0.0, 15.0), frame="world")]
    )
    meas = ImuModel.typical_mems(seed=4).measure(dist)
    raw = board.distort(np.asarray(meas.mag, float))
    f = _reference()(truth.rate, mag_online=True)
    hard = {}

    def record(i, f):
        if i in (int(59.5 * truth.rate) - 1, len(truth) - 1):
            hard[i] = f.mag_calibration.hard_iron.copy()

    _run(f, meas, raw, record, 50)
    before, after = hard.values()
    assert np.linalg.norm(before - board.hard) < 1.5
    assert np.linalg.norm(after - before) < 0.5


def test_switched_off_and_seeded(board_run, tmp_path):
    truth, meas, board, raw = board_run
    cls = _reference()
    assert cls(truth.rate).mag_calibration is None  # off by default
    assert cls(truth.rate, mag_online=False).mag_calibration is None
    # Seeded with the board's true calibration: converged from the first sample, and
    # the heading is right from the start.
    w = np.linalg.inv(board.soft)
    seed = MagCalibration(board.hard, w / np.cbrt(np.linalg.det(w)), 50.0)
    f = cls(truth.rate, mag_online=True, mag_seed=seed)
    assert f.mag_calibration.converged and f.mag_calibration.fits == 0
    head = _heading_deg(f.run(meas.gyr, meas.acc, raw), truth.quat)
    assert np.sqrt(np.mean(head[truth.t < 20.0] ** 2)) < 2.0
    # The same from a calibration file; reset returns to the seed.
    path = save(tmp_path / "cal.toml", CalibrationFile(chip="sim", mag=seed))
    g = cls(truth.rate, mag_online=True, mag_seed=path)
    np.testing.assert_allclose(g.mag_calibration.hard_iron, board.hard, atol=1e-12)
    g.run(meas.gyr[:3000], meas.acc[:3000], raw[:3000])
    g.reset()
    np.testing.assert_allclose(g.mag_calibration.hard_iron, board.hard, atol=1e-12)
    assert g.mag_calibration.converged
    # Bad seeds are clear errors.
    no_mag = save(tmp_path / "gyro.toml", CalibrationFile(chip="sim"))
    with pytest.raises(ConfigError, match="no \\[mag\\]"):
        cls(truth.rate, mag_seed=no_mag)
    with pytest.raises(ConfigError, match="not found"):
        cls(truth.rate, mag_seed=tmp_path / "missing.toml")
    with pytest.raises(ConfigError, match="mag_seed"):
        cls(truth.rate, mag_seed=42)


def test_reset_forgets_the_estimate(board_run):
    truth, meas, _, raw = board_run
    f = _reference()(truth.rate, mag_online=True)
    f.run(meas.gyr, meas.acc, raw)
    assert f.mag_calibration.converged
    f.reset()
    s = f.mag_calibration
    assert not s.converged and s.fits == 0 and s.coverage == 0.0
    np.testing.assert_array_equal(s.soft_iron, np.eye(3))


def test_estimator_needs_rotation():
    """At rest nothing enters the fit: no rotation, no calibration."""
    c = OnlineMagCalibration()
    for _ in range(20000):
        c.step(20.0, 5.0, -40.0, 0.0, 0.0, 0.0, 0.01, False)
    assert not c.converged and c.coverage == 0.0 and c.state().fits == 0


# ------------------------------------------------------------------ the C twin
@pytest.fixture(scope="module")
def core():
    """The compiled core; skip only where no C compiler could have built it."""
    import shutil

    try:
        from gimbalkit import _ccore
    except ImportError:
        if any(shutil.which(c) for c in ("cc", "gcc", "clang")):
            pytest.fail("a C compiler is present but gimbalkit._ccore is not built")
        pytest.skip("no C compiler: the compiled core is not built")
    return _ccore


def _twin(core):
    from gimbalkit.filters.compiled import compiled_class

    return compiled_class(_reference())


def _assert_same_state(a, b, where):
    sa, sb = a.mag_calibration, b.mag_calibration
    assert sa.converged == sb.converged and sa.fits == sb.fits and sa.stage == sb.stage, where
    np.testing.assert_array_equal(sa.calibration.region_counts, sb.calibration.region_counts, err_msg=where)
    for x, y in (
        (sa.hard_iron, sb.hard_iron),
        (sa.soft_iron, sb.soft_iron),
        (sa.calibration.field_uT, sb.calibration.field_uT),
        (sa.calibration.residual_pct, sb.calibration.residual_pct),
    ):
        np.testing.assert_allclose(x, y, rtol=0, atol=TOL, err_msg=where)


@pytest.mark.slow
def test_twin_equals_reference_on_a_distorted_run(core, board_run):
    truth, meas, _, raw = board_run
    ref, c = _reference()(truth.rate, mag_online=True), _twin(core)(truth.rate, mag_online=True)
    qr, qc = ref.run(meas.gyr, meas.acc, raw), c.run(meas.gyr, meas.acc, raw)
    assert np.max(np.abs(qr - qc)) <= TOL
    _assert_same_state(ref, c, "whole run")
    assert c.mag_calibration.converged
    # run_both, off, and seeded, the same.
    w9r, w6r = _reference()(truth.rate, mag_online=True).run_both(meas.gyr, meas.acc, raw)
    w9c, w6c = _twin(core)(truth.rate, mag_online=True).run_both(meas.gyr, meas.acc, raw)
    assert max(np.max(np.abs(w9r - w9c)), np.max(np.abs(w6r - w6c))) <= TOL
    assert _twin(core)(truth.rate, mag_online=False).mag_calibration is None
    seed = ref.mag_calibration.calibration
    a = _reference()(truth.rate, mag_online=True, mag_seed=seed)
    b = _twin(core)(truth.rate, mag_online=True, mag_seed=seed)
    assert np.max(np.abs(a.run(meas.gyr, meas.acc, raw) - b.run(meas.gyr, meas.acc, raw))) <= TOL
    _assert_same_state(a, b, "seeded")


def test_twin_equals_reference_sample_by_sample(core, board_run):
    """Per-sample updates with jittered, duplicate and gap steps and NaN samples."""
    truth, meas, _, raw = board_run
    ref, c = _reference()(truth.rate, mag_online=True), _twin(core)(truth.rate, mag_online=True)
    rng = np.random.default_rng(3)
    n = len(meas.gyr)
    dts = (1.0 / truth.rate) * (1.0 + 0.2 * rng.standard_normal(n)).clip(0.5, 1.5)
    for i in range(n):
        g, a, m = meas.gyr[i], meas.acc[i], raw[i]
        if i % 211 == 7:
            m = np.full(3, np.nan)
        if i % 97 == 5:
            g = np.array([np.nan, 0.0, 0.0])
        dt = 0.0 if i % 331 == 3 else (1.0 if i == 4000 else float(dts[i]))
        qr, qc = ref.update(g, a, m, dt=dt), c.update(g, a, m, dt=dt)
        assert np.max(np.abs(qr - qc)) <= TOL, f"sample {i} differs"
        if i % 500 == 0:
            _assert_same_state(ref, c, f"sample {i}")
    assert c.mag_calibration.converged
    _assert_same_state(ref, c, "end")


def test_twin_equals_reference_with_the_covariance(core, board_run):
    """The heading-unknown and stage-1 hooks of the covariance, C = Python."""
    truth, meas, _, raw = board_run
    n = int(40 * truth.rate)
    ref, c = _reference()(truth.rate, mag_online=True), _twin(core)(truth.rate, mag_online=True)
    qr, pr = ref.run(meas.gyr[:n], meas.acc[:n], raw[:n], with_covariance=True)
    qc, pc = c.run(meas.gyr[:n], meas.acc[:n], raw[:n], with_covariance=True)
    assert np.max(np.abs(qr - qc)) <= TOL
    assert np.max(np.abs(pr - pc)) <= TOL
    assert ref.mag_calibration.stage == 2
    _assert_same_state(ref, c, "with the covariance")


def test_a_calibrated_sensor_keeps_its_field(board_run, monkeypatch):
    """No hard iron in the field: stage 1 takes zero, not a small hard iron made of noise
    and the soft iron it ignores (which it does without the HARD_ZERO_SIGMAS test)."""
    from gimbalkit.filters import _mag_online

    truth, meas, _, _ = board_run
    clean = np.asarray(meas.mag, float)

    def stage1_hard():
        hard = []
        f = _reference()(truth.rate, mag_online=True)
        _run(
            f,
            meas,
            clean,
            lambda i, f: (
                hard.append(f.mag_calibration.hard_iron.copy()) if f.mag_calibration.stage == 1 else None
            ),
            50,
        )
        return np.array(hard)

    hard = stage1_hard()
    assert len(hard) and np.all(hard == 0.0)
    monkeypatch.setattr(_mag_online, "HARD_ZERO_SIGMAS", 0.0)
    hard = stage1_hard()
    assert len(hard) and np.all(np.linalg.norm(hard, axis=1) > 0.0)


def test_a_calibrated_sensor_keeps_its_soft_iron(board_run, monkeypatch):
    """On a sensor with no hard or soft iron the full fit's soft iron is within 3 standard
    errors of the identity: stage 2 is never entered, the estimate stays the field as
    given (stage 1, zero hard iron), and its acceptance restarts nothing (the heading's
    running mean goes on). Without the 3σ rule the fit's soft iron is taken."""
    from gimbalkit.filters import _mag_online

    truth, meas, _, _ = board_run
    mag = np.asarray(meas.mag, float)
    f = _reference()(truth.rate, mag_online=True)
    counts = []

    def record(i, f):
        counts.append((i, f.mag_calibration.stage, f._mag_n))

    _run(f, meas, mag, record, 10)
    s = f.mag_calibration
    assert s.stage == 1 and s.fits > 10
    np.testing.assert_array_equal(s.hard_iron, np.zeros(3))
    np.testing.assert_array_equal(s.soft_iron, np.eye(3))
    # The first record at stage 1: the running mean counts samples from before it.
    i1, _, n1 = next(c for c in counts if c[1] == 1)
    i0 = max(c[0] for c in counts if c[1] == 0)
    assert n1 > i1 - i0

    monkeypatch.setattr(_mag_online, "SOFT_IDENTITY_SIGMAS", 0.0)
    g = _reference()(truth.rate, mag_online=True)
    g.run(meas.gyr, meas.acc, mag)
    assert g.mag_calibration.stage == 2
    assert np.max(np.abs(g.mag_calibration.soft_iron - np.eye(3))) > 0.0
