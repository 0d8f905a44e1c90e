"""Per-sample time: run(..., t=), and the documented timing faults (gimbalkit.filters.base,
Time) in update(..., dt=) and run(..., t=) alike, on every filter of the active backend."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalkit import accuracy, filters

NAMES = tuple(filters.names())
RATE = 200.0


@pytest.fixture(scope="module")
def stream():
    """40 s of smooth random motion with rests at 200 Hz through a typical MEMS IMU, and
    the true orientation."""
    from gimbalsim.imu_model import ImuModel
    from gimbalsim.motion import random_motion

    truth = random_motion(40.0, rate=RATE, seed=5, rms_rate=1.0, max_frequency=0.8)
    meas = ImuModel.typical_mems(seed=6).measure(truth)
    return (
        np.asarray(meas.gyr, float),
        np.asarray(meas.acc, float),
        np.asarray(meas.mag, float),
        np.asarray(truth.quat, float),
    )


def perturbed(kind: str, n: int, seed: int, size: float):
    """Rows and times of a timing fault of the clean ``n``-sample stream (times ``i / RATE``).

    ``size`` in [0, 1] scales the fault: the fraction dropped (up to 0.5) or duplicated
    (up to 0.3), the burst period (5-50 ms: host stamps at burst arrival, so runs of equal
    times then a jump), the length of one gap (0.3-1 s of samples missing, true times
    kept), or a forward clock jump (1-100 s) from a random row on.
    """
    rng = np.random.default_rng(seed)
    t0 = np.arange(n) / RATE
    if kind == "drops":
        idx = np.flatnonzero(rng.random(n) >= 0.5 * size)
        return idx, t0[idx]
    if kind == "duplicates":
        extra = rng.choice(n, int(0.3 * size * n), replace=False)
        idx = np.sort(np.concatenate([np.arange(n), extra]), kind="stable")
        return idx, t0[idx]
    if kind == "bursts":
        period = 0.005 + 0.045 * size
        return np.arange(n), np.ceil(t0 / period) * period
    if kind == "gaps":
        length = int((0.3 + 0.7 * size) * RATE)
        start = int(rng.integers(n // 4, n // 2))
        idx = np.concatenate([np.arange(start), np.arange(start + length, n)])
        return idx, t0[idx]
    if kind == "jumps":
        t = t0.copy()
        t[int(rng.integers(1, n)) :] += 1.0 + 99.0 * size
        return np.arange(n), t
    raise AssertionError(kind)


def inclination_deg(q, q_true):
    return np.degrees(accuracy.error_angles(accuracy.error_quaternion(q, q_true))[2])


def assert_consistent(f, q):
    """Finite unit quaternions and a filter state within its documented bounds."""
    assert np.all(np.isfinite(q)), "NaN or infinity in the output"
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-9)
    assert np.all(np.isfinite(f.quaternion))
    if hasattr(f, "gyro_bias"):
        b = f.gyro_bias
        assert np.all(np.isfinite(b))
        clip = f.params.bias_clip
        assert np.all(np.abs(b) <= clip + 1e-15), b
    if hasattr(f, "gyro_bias_sigma"):
        sigma = f.gyro_bias_sigma
        assert np.all(np.isfinite(sigma)) and np.all(sigma <= f.params.bias_sigma_init * (1 + 1e-9)), sigma


# ------------------------------------------------------------------ bad times are errors
@pytest.mark.parametrize("name", NAMES)
def test_run_names_the_index_of_a_time_that_goes_backwards(name, stream):
    gyr, acc, mag, _ = stream
    t = np.arange(40) * 0.1 + 1.7  # t[16] = 3.3
    t[17] = 3.2
    with pytest.raises(ValueError) as e:
        filters.create(name, RATE).run(gyr[:40], acc[:40], mag[:40], t=t)
    assert str(e.value) == "t[17] = 3.2 s is before t[16] = 3.3 s"


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_run_names_the_index_of_a_time_that_is_not_finite(name, bad, stream):
    gyr, acc, _, _ = stream
    t = np.arange(10) / RATE
    t[5] = bad
    with pytest.raises(ValueError) as e:
        filters.create(name, RATE).run(gyr[:10], acc[:10], t=t)
    assert str(e.value) == f"t[5] = {bad} s is not a finite time"


@pytest.mark.parametrize("name", NAMES)
def test_run_refuses_times_of_the_wrong_shape(name, stream):
    gyr, acc, _, _ = stream
    with pytest.raises(ValueError, match=r"t must have shape \(10,\)"):
        filters.create(name, RATE).run(gyr[:10], acc[:10], t=np.arange(9.0))


@pytest.mark.parametrize("name", NAMES)
def test_run_with_t_prev_refuses_a_first_time_before_it(name, stream):
    gyr, acc, _, _ = stream
    with pytest.raises(ValueError, match=r"t\[0\] = 1.0 s is before the previous sample's t = 2.0 s"):
        filters.create(name, RATE).run(gyr[:3], acc[:3], t=[1.0, 1.1, 1.2], t_prev=2.0)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize(
    ("dt", "message"),
    [
        (-0.01, "dt must not be negative (the sample is before the previous one), got -0.01 s"),
        (math.nan, "dt must be a finite time step in s, got nan"),
        (math.inf, "dt must be a finite time step in s, got inf"),
        ("soon", "dt must be a time step in s, got 'soon'"),
    ],
)
def test_update_refuses_a_bad_dt_never_silently(name, dt, message):
    f = filters.create(name, RATE)
    f.update([0.0, 0.0, 0.0], [0.0, 0.0, 9.81])
    before = f.quaternion
    with pytest.raises(ValueError) as e:
        f.update([0.1, 0.0, 0.0], [0.0, 0.0, 9.81], dt=dt)
    assert str(e.value) == message
    np.testing.assert_array_equal(f.quaternion, before)  # the state is untouched


# ------------------------------------------------------------ run(t=) is the update loop
@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("kind", ["drops", "duplicates", "bursts", "gaps", "jumps"])
def test_run_with_t_equals_the_update_loop_with_dt(name, kind, stream):
    gyr, acc, mag, _ = stream
    idx, t = perturbed(kind, 3000, seed=1, size=0.6)
    g, a, m = gyr[idx], acc[idx], mag[idx]
    run = filters.create(name, RATE).run(g, a, m, t=t)
    f = filters.create(name, RATE)
    dts = np.concatenate([[1.0 / RATE], np.diff(t)])
    loop = np.array([f.update(g[i], a[i], m[i], dt=float(dts[i])) for i in range(len(idx))])
    np.testing.assert_array_equal(run, loop)


@pytest.mark.parametrize("name", NAMES)
def test_run_without_t_equals_run_with_uniform_steps(name, stream):
    """``t=None`` is ``1/rate`` per row: the same as times whose steps are exactly that."""
    gyr, acc, mag, _ = stream
    n = 2000
    f = filters.create(name, RATE)
    t = np.cumsum(np.full(n, f.dt)) - f.dt
    dt = np.diff(t)
    t_exact = np.concatenate([[0.0], np.cumsum(np.where(np.abs(dt - f.dt) < 1e-12, dt, f.dt))])
    a = filters.create(name, RATE).run(gyr[:n], acc[:n], mag[:n])
    b = filters.create(name, RATE).run(gyr[:n], acc[:n], mag[:n], t=t_exact)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_chunked_run_with_t_prev_equals_one_run(name, stream):
    gyr, acc, mag, _ = stream
    idx, t = perturbed("drops", 3000, seed=2, size=0.6)
    g, a, m = gyr[idx], acc[idx], mag[idx]
    whole = filters.create(name, RATE).run(g, a, m, t=t)
    f = filters.create(name, RATE)
    k = len(idx) // 2
    first = f.run(g[:k], a[:k], m[:k], t=t[:k])
    second = f.run(g[k:], a[k:], m[k:], t=t[k:], t_prev=float(t[k - 1]))
    np.testing.assert_array_equal(whole, np.concatenate([first, second]))


# ------------------------------------------------------------- what each fault does
def settled(name, stream, n=400):
    gyr, acc, mag, _ = stream
    f = filters.create(name, RATE)
    f.run(gyr[:n], acc[:n], mag[:n])
    return f


@pytest.mark.parametrize("name", NAMES)
def test_a_duplicate_time_applies_the_correction_without_prediction(name, stream):
    """At dt = 0 the gyro is not integrated: the result does not depend on the rate read."""
    gyr, acc, mag, _ = stream
    f1, f2 = settled(name, stream), settled(name, stream)
    q1 = f1.update([2.0, -1.0, 0.5], acc[400], mag[400], dt=0.0)
    q2 = f2.update([0.0, 0.0, 0.0], acc[400], mag[400], dt=0.0)
    np.testing.assert_array_equal(q1, q2)
    # ... and the correction is applied: the estimate moves towards the measurement.
    f3 = settled(name, stream)
    before = f3.quaternion
    tilted = np.array([3.0, 0.0, 9.3])
    after = f3.update([0.0, 0.0, 0.0], tilted, mag[400], dt=0.0)
    assert not np.array_equal(before, after)


@pytest.mark.parametrize("name", NAMES)
def test_a_gap_is_one_nominal_step(name, stream):
    """dt beyond max_dt: no huge integration; the step is taken as 1/rate."""
    gyr, acc, mag, _ = stream
    f1, f2 = settled(name, stream), settled(name, stream)
    assert f1.max_dt == max(0.25, 10.0 / RATE)
    g = [1.5, -0.5, 0.8]
    q_gap = f1.update(g, acc[400], mag[400], dt=10.0)
    q_nominal = f2.update(g, acc[400], mag[400], dt=1.0 / RATE)
    if name == "robust":
        # The flagship also restarts its corrections' start-up (class Notes, Gap), from
        # the estimate itself: the first sample after the gap moves it by a fraction of
        # the sample's own disagreement only.
        assert accuracy.error_angles(accuracy.error_quaternion(q_gap, q_nominal))[0] < math.radians(1.0)
    else:
        np.testing.assert_array_equal(q_gap, q_nominal)
    # Just below the limit the step is integrated in full.
    f3 = settled(name, stream)
    q_long = f3.update(g, acc[400], mag[400], dt=f3.max_dt)
    assert accuracy.error_angles(accuracy.error_quaternion(q_long, q_nominal))[0] > 0.1


def test_flagship_timers_over_a_gap_and_a_duplicate():
    """The flagship's timers (class Notes): a gap restarts rest detection, discards the
    motion-bias window and grows the bias variance by the whole gap; a duplicate time
    advances none of them."""
    f = filters.create("robust", RATE)
    still = ([0.001, -0.002, 0.0005], [0.0, 0.0, 9.81], [20.0, 5.0, -40.0])
    for _ in range(int(3 * RATE)):
        f.update(*still)
    assert f.at_rest
    sigma = f.gyro_bias_sigma.copy()
    f.update(*still, dt=0.0)
    assert f.at_rest
    # No time passed, so no random-walk growth; the sample's rest observation still counts.
    assert np.all(f.gyro_bias_sigma <= sigma)
    f.update(*still, dt=60.0)
    assert not f.at_rest  # rest must be seen again after a gap
    # sigma² grew by sigma_init² · 60 s / bias_forgetting_time (the random walk went on)
    p = f.params
    grown = np.sqrt(sigma**2 + p.bias_sigma_init**2 * 60.0 / p.bias_forgetting_time)
    assert np.all(f.gyro_bias_sigma > 0.9 * grown)
    for _ in range(int(p.rest_min_time * RATE) + 2):
        f.update(*still)
    assert f.at_rest


# ------------------------------------------------------------ timing faults, property
@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=12, deadline=None)
@given(
    kind=st.sampled_from(["drops", "duplicates", "bursts", "gaps", "jumps"]),
    seed=st.integers(0, 2**31 - 1),
    size=st.floats(0.0, 1.0),
)
def test_timing_faults_keep_the_estimate_bounded(name, kind, seed, size, stream):
    """Random drops, duplicates, bursts, gaps and jumps on simulated truth: no NaN, unit
    quaternions, a consistent state, and the inclination error bounded."""
    gyr, acc, mag, q_true = stream
    idx, t = perturbed(kind, len(gyr), seed, size)
    f = filters.create(name, RATE)
    q = f.run(gyr[idx], acc[idx], mag[idx], t=t)
    assert_consistent(f, q)
    incl = inclination_deg(q, q_true[idx])
    late = t >= t[0] + 10.0  # after the start-up
    if kind == "gaps":
        # The motion during a real gap is unknown: the estimate is propagated across it
        # by one nominal step and re-acquired by the corrections, scored from
        # GAP_SCORED_AFTER on (the flagship: 3 tau_acc).
        late &= t >= t[int(np.argmax(np.diff(t))) + 1] + GAP_SCORED_AFTER.get(name, 12.0)
    bound = GAP_BOUND_DEG.get(name, 12.0) if kind == "gaps" else BOUND_DEG[name]
    assert float(np.sqrt(np.mean(incl[late] ** 2))) < bound, (kind, size)


#: RMS inclination error bounds over a perturbed run, degrees: about twice the worst seen
#: over drops, duplicates, bursts and jumps (clean figures on this stream: 0.4-1.4°).
BOUND_DEG = {"robust": 2.5, "madgwick": 4.0, "mahony": 3.0, "complementary": 3.5}
#: After a real gap of up to 1 s at ~1 rad/s the motion in it is unknown: the estimate is
#: off by up to 70° when the samples resume and is re-acquired by the corrections. The
#: flagship restarts its tilt and heading start-up and holds its motion bias updates
#: (class Notes, Gap): from 3 tau_acc = 9 s on, its RMS inclination error is within the
#: clean bound. The classic filters are scored 12 s on (worst seen 3.6°, Mahony).
GAP_SCORED_AFTER = {"robust": 9.0}
GAP_BOUND_DEG = {"robust": BOUND_DEG["robust"]}


def test_flagship_recovers_from_a_gap_with_motion_within_a_tau_acc(stream):
    """A 1 s gap while turning at ~1 rad/s: the tilt is back within 2° three tau_acc after
    the samples resume (5-13° before the restart), and the bias is not corrupted."""
    gyr, acc, mag, q_true = stream
    n = len(gyr)
    t0 = np.arange(n) / RATE
    ref = filters.create("robust", RATE)
    ref.run(gyr, acc, mag)
    for start_s in (15.0, 18.0, 21.0):
        start, length = int(start_s * RATE), int(RATE)
        idx = np.concatenate([np.arange(start), np.arange(start + length, n)])
        f = filters.create("robust", RATE)
        q = f.run(gyr[idx], acc[idx], mag[idx], t=t0[idx])
        after = t0[idx] - t0[start + length]
        incl = inclination_deg(q, q_true[idx])
        assert incl[after >= 9.0].max() < 2.0, start_s
        # 0.06 °/s: with the scale estimated alongside, the bias after the gap differs by
        # up to 0.050 °/s (0.042 °/s with the bias alone, gyro_scale_sigma = 0).
        np.testing.assert_allclose(f.gyro_bias, ref.gyro_bias, atol=math.radians(0.06))


def test_flagship_with_samples_missing_stays_near_its_clean_run(stream):
    """30 % of the samples dropped (true times given): at the rows kept, the flagship's
    estimate stays within 0.19° RMS of its run on every sample (after the first 10 s),
    as the mean over four draws. Its low-passes follow the step; when they kept the
    difference equation of 1/rate, their time constants stretched by 1/0.7 and the
    output lead no longer matched the tilt's delay: 0.22-0.27° per draw, 0.25° mean
    (0.13-0.18°, 0.16° mean now)."""
    gyr, acc, mag, _ = stream
    n = len(gyr)
    t0 = np.arange(n) / RATE
    clean = filters.create("robust", RATE).run(gyr, acc, mag)
    rms = []
    for seed in range(4):
        keep = np.flatnonzero(np.random.default_rng(seed).random(n) >= 0.3)
        q = filters.create("robust", RATE).run(gyr[keep], acc[keep], mag[keep], t=t0[keep])
        d = np.degrees(2.0 * np.arccos(np.clip(np.abs(np.sum(q * clean[keep], axis=1)), 0.0, 1.0)))
        rms.append(np.sqrt(np.mean(d[t0[keep] >= 10.0] ** 2)))
    assert np.mean(rms) < 0.19, rms


@pytest.mark.parametrize("jump", [0.3, 10.0, 1000.0])
def test_flagship_clock_jump_at_rest_keeps_the_estimate_continuous(jump):
    """A forward clock jump while still is a gap (class Notes): the restart starts from the
    estimate's own gravity and heading, so nothing jumps (compared with the same stream
    without the jump)."""
    rng = np.random.default_rng(3)
    n = int(20 * RATE)
    gyr = np.array([0.001, -0.002, 0.0005]) + 0.002 * rng.standard_normal((n, 3))
    acc = np.array([0.5, -0.3, 9.79]) + 0.02 * rng.standard_normal((n, 3))
    mag = np.array([20.0, 5.0, -40.0]) + 0.3 * rng.standard_normal((n, 3))
    t = np.arange(n) / RATE
    q_ref = filters.create("robust", RATE).run(gyr, acc, mag, t=t)
    t[n // 2 :] += jump
    q = filters.create("robust", RATE).run(gyr, acc, mag, t=t)
    e = accuracy.error_angles(accuracy.error_quaternion(q, q_ref))
    # No step: the restarted running means wander by the noise of their few samples only
    # (here 0.19° of heading, 0.05° of inclination; the field's noise is 0.8° a sample).
    assert np.degrees(e[0]).max() < 0.25
    assert np.degrees(e[2]).max() < 0.1


def test_flagship_covariance_after_a_gap_with_motion_covers_the_error(stream):
    """A 1 s gap while turning: the turn in the unseen second is unknown, so P grows by the
    turn at the current rate and the first 3 s after the gap stay consistent (most
    normalized errors within the 95 % χ²(3) bound, where a P grown by gyro noise alone
    put the 5-35° errors far outside it)."""
    from gimbalkit.filters._covariance import CHI2_95_3, normalized_errors

    gyr, acc, mag, q_true = stream
    n = len(gyr)
    t0 = np.arange(n) / RATE
    for start_s in (15.0, 18.0, 21.0):
        start, length = int(start_s * RATE), int(RATE)
        idx = np.concatenate([np.arange(start), np.arange(start + length, n)])
        f = filters.create("robust", RATE)
        q, P = f.run(gyr[idx], acc[idx], mag[idx], t=t0[idx], with_covariance=True)
        after = t0[idx] - t0[start + length]
        window = (after >= 0.0) & (after < 3.0)
        nees3, _ = normalized_errors(q[window], P[window], q_true[idx][window])
        assert np.mean(nees3 <= CHI2_95_3) >= 0.9, start_s
        # and P does say the tilt is uncertain right after the gap: more than 5° per axis
        assert math.degrees(math.sqrt(P[window][0, 0, 0])) > 5.0, start_s
