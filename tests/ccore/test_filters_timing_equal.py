"""Every compiled filter equals its Python reference with per-sample time: run(..., t=) over
timing faults (drops, duplicates, bursts, gaps, clock jumps) on BROAD and simulated data,
update(..., dt=) at dt = 0 and across gaps, and the same errors for bad times. The bars
are those of test_filters_equal: bit for bit for Madgwick and the complementary filter,
1e-9 per quaternion component for Mahony and the flagship."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

#: The bar of test_filters_equal (issue 7), per quaternion component.
TOL = 1e-9
NAMES = ("madgwick", "mahony", "complementary", "robust")
EXACT = ("madgwick", "complementary")


def both(name, reference_class, twin_class, rate, **params):
    return reference_class(name)(rate, **params), twin_class(name)(rate, **params)


def faults(n: int, rate: float, seed: int):
    """Rows and times with every timing fault at once: 20 % dropped, 10 % duplicated,
    bursts of equal stamps, a 0.5 s gap and a 30 s clock jump."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate
    keep = rng.random(n) >= 0.2
    keep[n // 3 : n // 3 + int(0.5 * rate)] = False  # a gap
    idx = np.flatnonzero(keep)
    idx = np.sort(np.concatenate([idx, rng.choice(idx, len(idx) // 10, replace=False)]), kind="stable")
    tt = t[idx].copy()
    burst = slice(len(idx) // 2, len(idx) // 2 + 40)
    tt[burst] = tt[burst.stop - 1]  # a burst: 40 samples stamped on arrival
    tt = np.maximum.accumulate(tt)
    tt[2 * len(idx) // 3 :] += 30.0  # a clock jump
    return idx, tt


def assert_close(name, a, b, what):
    assert a.shape == b.shape, what
    if name in EXACT:
        np.testing.assert_array_equal(a, b, err_msg=what)
    else:
        err = float(np.max(np.abs(a - b))) if a.size else 0.0
        assert err <= TOL, f"{what}: max |C - Python| = {err:.3g} > {TOL}"


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("mode", ["9d", "6d"])
def test_run_with_t_equals_reference_on_the_excerpt(name, mode, excerpt_rec, reference_class, twin_class):
    rec = excerpt_rec
    idx, t = faults(len(rec), rec.rate, seed=3)
    mag = rec.mag[idx] if mode == "9d" else None
    ref, c = both(name, reference_class, twin_class, rec.rate)
    assert_close(
        name, ref.run(rec.gyr[idx], rec.acc[idx], mag, t=t), c.run(rec.gyr[idx], rec.acc[idx], mag, t=t), name
    )


@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), rate=st.sampled_from([50.0, 200.0, 285.7]))
def test_run_with_t_equals_reference_on_simulated_faults(name, seed, rate, reference_class, twin_class):
    from gimbalsim.imu_model import ImuModel
    from gimbalsim.motion import random_motion

    truth = random_motion(20.0, rate=rate, seed=seed % 1000, rms_rate=1.0, max_frequency=0.8)
    meas = ImuModel.typical_mems(seed=seed % 997).measure(truth)
    gyr, acc, mag = (np.asarray(x, float) for x in (meas.gyr, meas.acc, meas.mag))
    idx, t = faults(len(gyr), rate, seed)
    ref, c = both(name, reference_class, twin_class, rate)
    assert_close(
        name, ref.run(gyr[idx], acc[idx], mag[idx], t=t), c.run(gyr[idx], acc[idx], mag[idx], t=t), name
    )
    for attr in ("gyro_bias", "gyro_bias_sigma", "at_rest", "mag_disturbed"):
        if hasattr(ref, attr):
            np.testing.assert_allclose(getattr(c, attr), getattr(ref, attr), rtol=0, atol=TOL)


def test_flagship_run_both_with_t_equals_reference(excerpt_rec, reference_class, twin_class):
    rec = excerpt_rec
    idx, t = faults(len(rec), rec.rate, seed=5)
    ref, c = both("robust", reference_class, twin_class, rec.rate)
    p9, p6 = ref.run_both(rec.gyr[idx], rec.acc[idx], rec.mag[idx], t=t)
    q9, q6 = c.run_both(rec.gyr[idx], rec.acc[idx], rec.mag[idx], t=t)
    assert_close("robust", p9, q9, "run_both 9d")
    assert_close("robust", p6, q6, "run_both 6d")


@pytest.mark.parametrize("name", NAMES)
def test_update_at_duplicate_times_and_gaps_equals_reference(name, excerpt_rec, reference_class, twin_class):
    rec = excerpt_rec
    ref, c = both(name, reference_class, twin_class, rec.rate)
    steps = [1.0 / rec.rate, 0.0, 0.0, 2.5 / rec.rate, 0.3, 10.0, 1e9, 0.0, 1.0 / rec.rate]
    for i in range(600):
        dt = steps[i % len(steps)]
        g, a, m = rec.gyr[i], rec.acc[i], rec.mag[i]
        assert_close(name, ref.update(g, a, m, dt=dt), c.update(g, a, m, dt=dt), f"{name} sample {i} dt={dt}")


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("dt", [-1e-3, math.nan, -math.inf, math.inf, "x"])
def test_update_refuses_a_bad_dt_with_the_references_message(name, dt, reference_class, twin_class):
    ref, c = both(name, reference_class, twin_class, 100.0)
    messages = []
    for f in (ref, c):
        with pytest.raises(ValueError) as e:
            f.update([0.0, 0.0, 0.0], [0.0, 0.0, 9.81], dt=dt)
        messages.append(str(e.value))
    assert messages[0] == messages[1]


@pytest.mark.parametrize("name", NAMES)
def test_run_refuses_bad_times_with_the_references_message(name, reference_class, twin_class):
    ref, c = both(name, reference_class, twin_class, 100.0)
    g, a = np.zeros((5, 3)), np.tile([0.0, 0.0, 9.81], (5, 1))
    for t in ([0.0, 0.1, 0.05, 0.2, 0.3], [0.0, 0.1, math.nan, 0.2, 0.3]):
        messages = []
        for f in (ref, c):
            with pytest.raises(ValueError) as e:
                f.run(g, a, t=t)
            messages.append(str(e.value))
        assert messages[0] == messages[1]


@pytest.mark.parametrize("rate", [100.0, 285.7])
def test_flagship_gap_restart_equals_reference(rate, reference_class, twin_class):
    """A 1 s gap while turning, then the whole restart (tilt running mean, its hand-over
    to the Butterworth, the heading's running mean, the bias and lead hold of 3 tau_acc):
    C equals the reference in run (deferred magnetometer step) and in an update loop."""
    from gimbalsim.imu_model import ImuModel
    from gimbalsim.motion import random_motion

    truth = random_motion(25.0, rate=rate, seed=11, rms_rate=1.0, max_frequency=0.8)
    meas = ImuModel.typical_mems(seed=12).measure(truth)
    gyr, acc, mag = (np.asarray(x, float) for x in (meas.gyr, meas.acc, meas.mag))
    n, start = len(gyr), int(8.0 * rate)
    idx = np.concatenate([np.arange(start), np.arange(start + int(rate), n)])
    t = idx / rate
    ref, c = both("robust", reference_class, twin_class, rate)
    q_ref = ref.run(gyr[idx], acc[idx], mag[idx], t=t)
    assert_close("robust", q_ref, c.run(gyr[idx], acc[idx], mag[idx], t=t), "run")
    np.testing.assert_allclose(c.gyro_bias, ref.gyro_bias, rtol=0, atol=TOL)
    c2 = twin_class("robust")(rate)
    dts = np.diff(t, prepend=t[0] - 1.0 / rate)
    q_loop = np.array([c2.update(gyr[i], acc[i], mag[i], dt=dt) for i, dt in zip(idx, dts)])
    assert_close("robust", q_ref, q_loop, "update loop")
