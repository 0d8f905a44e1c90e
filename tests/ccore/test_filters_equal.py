"""Every compiled filter equals its Python reference: whole runs, per-sample updates,
odd samples, state properties, and whole BROAD trials (1e-9 per quaternion component)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

NAMES = ("madgwick", "mahony", "complementary", "robust")
#: Equality bar per quaternion component (issue 7). Madgwick and the complementary filter
#: agree bit for bit; Mahony (small-angle series) to ~5e-15 and the flagship (equal forms
#: that shorten its serial chain, csrc/gk_robust.h) to ~1e-12 over all 20 BROAD trials.
TOL = 1e-9
#: The trial run whole in the default suite: disturbed, so the flagship's magnetic
#: rejection and recovery paths run too.
DEFAULT_TRIAL = "28_disturbed_stationary_magnet_A.mat"


def assert_equal_runs(a, b, what):
    assert a.shape == b.shape, what
    err = float(np.max(np.abs(a - b))) if a.size else 0.0
    assert err <= TOL, f"{what}: max |C - Python| = {err:.3g} > {TOL}"


def both(name, reference_class, twin_class, rate, **params):
    return reference_class(name)(rate, **params), twin_class(name)(rate, **params)


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("mode", ["9d", "6d"])
def test_run_equals_reference_on_the_committed_excerpt(name, mode, excerpt_rec, reference_class, twin_class):
    rec = excerpt_rec
    mag = rec.mag if mode == "9d" else None
    ref, c = both(name, reference_class, twin_class, rec.rate)
    assert_equal_runs(ref.run(rec.gyr, rec.acc, mag), c.run(rec.gyr, rec.acc, mag), f"{name} {mode}")
    # Continuing from the current state, as run() promises.
    assert_equal_runs(
        ref.run(rec.gyr[:500], rec.acc[:500], None if mag is None else mag[:500]),
        c.run(rec.gyr[:500], rec.acc[:500], None if mag is None else mag[:500]),
        f"{name} {mode} continued",
    )


def simulated(seed=7, disturb=True):
    """60 s at 200 Hz of smooth motion with rests through a typical MEMS IMU, with a
    magnet fixed to the sensor for 35 s when ``disturb``."""
    from gimbalsim.imu_model import ImuModel
    from gimbalsim.motion import random_motion

    truth = random_motion(60.0, rate=200.0, seed=seed, rms_rate=1.0, max_frequency=0.8)
    meas = ImuModel.typical_mems(seed=seed + 1).measure(truth)
    mag = np.array(meas.mag, dtype=float)
    if disturb:
        mag[3000:10000] += np.array([30.0, -20.0, 15.0])  # long enough for the hard-iron path
    return meas.rate, np.asarray(meas.gyr, float), np.asarray(meas.acc, float), mag


@pytest.fixture(scope="module")
def sim():
    return simulated()


@pytest.mark.parametrize("name", NAMES)
def test_run_equals_reference_on_simulated_motion(name, sim, reference_class, twin_class):
    rate, gyr, acc, mag = sim
    ref, c = both(name, reference_class, twin_class, rate)
    assert_equal_runs(ref.run(gyr, acc, mag), c.run(gyr, acc, mag), f"{name} sim 9d")
    if name == "robust":
        o9, o6 = ref.run_both(gyr, acc, mag)
        ref2, c2 = both(name, reference_class, twin_class, rate)
        p9, p6 = ref2.run_both(gyr, acc, mag)
        q9, q6 = c2.run_both(gyr, acc, mag)
        assert_equal_runs(p9, q9, "robust run_both 9d")
        assert_equal_runs(p6, q6, "robust run_both 6d")
        for attr in ("gyro_bias", "gyro_bias_sigma", "gyro_scale", "gyro_scale_sigma", "quaternion_6d"):
            np.testing.assert_allclose(getattr(c2, attr), getattr(ref2, attr), rtol=0, atol=TOL)


@pytest.mark.parametrize("name", NAMES)
def test_run_reads_any_layout(name, sim, reference_class, twin_class):
    """Transposed, strided and float32 inputs give the result of contiguous float64 ones."""
    rate, gyr, acc, mag = sim
    gyr, acc, mag = gyr[:2000], acc[:2000], mag[:2000]
    want = reference_class(name)(rate).run(gyr, acc, mag)
    wide = np.zeros((2000, 7))
    wide[:, 2:5] = acc
    layouts = [
        (np.asfortranarray(gyr), wide[:, 2:5], np.ascontiguousarray(mag[:, ::-1])[:, ::-1]),
        (gyr, acc, mag.tolist()),
    ]
    for g, a, m in layouts:
        assert_equal_runs(want, twin_class(name)(rate).run(g, a, m), f"{name} layout")
    got32 = twin_class(name)(rate).run(gyr.astype(np.float32), acc, mag)
    assert_equal_runs(
        reference_class(name)(rate).run(gyr.astype(np.float32), acc, mag), got32, f"{name} float32"
    )


@pytest.mark.parametrize("mag_online", [False, True])
def test_flagship_equal_with_a_held_magnetometer(mag_online, sim, reference_class, twin_class):
    """A magnetometer slower than the IMU repeats its rows (robust.py _mag_step places a
    repeat with the orientation of when it came), also through the magnet's stretch and
    the online calibration; whole runs and a per-sample loop."""
    rate, gyr, acc, mag = sim
    rng = np.random.default_rng(3)
    new = rng.random(mag.shape[0]) < 0.6  # ~40 % of the rows repeat the one before
    new[0] = True
    held = mag[np.maximum.accumulate(np.where(new, np.arange(mag.shape[0]), 0))]
    ref, c = both("robust", reference_class, twin_class, rate, mag_online=mag_online)
    assert_equal_runs(ref.run(gyr, acc, held), c.run(gyr, acc, held), f"held field, online {mag_online}")
    ref, c = both("robust", reference_class, twin_class, rate, mag_online=mag_online)
    for i in range(3000, 3600):  # per sample, into the magnet's stretch
        qr, qc = ref.update(gyr[i], acc[i], held[i]), c.update(gyr[i], acc[i], held[i])
        assert np.max(np.abs(qr - qc)) <= TOL, f"held field: sample {i} differs"


@pytest.mark.parametrize("name", NAMES)
def test_update_loop_equals_reference(name, sim, reference_class, twin_class):
    """Per-sample update with jittered dt, every input form, NaN and zero samples, and
    the state properties after each sample."""
    rate, gyr, acc, mag = sim
    n = 9000  # into the magnet's stretch, so the flagship's hard-iron path runs too
    rng = np.random.default_rng(1)
    dts = (1.0 / rate) * (1.0 + 0.2 * rng.standard_normal(n)).clip(0.5, 1.5)
    ref, c = both(name, reference_class, twin_class, rate)
    names = ("gyro_bias", "gyro_bias_sigma", "at_rest", "mag_disturbed", "hard_iron", "quaternion_6d")
    props = [p for p in names if hasattr(ref, p)]
    assert props == [p for p in names if hasattr(c, p)]
    hard_iron_seen = False
    for i in range(n):
        g, a, m = gyr[i], acc[i], mag[i]
        if i % 97 == 5:
            g = g.copy()
            g[1] = np.nan  # skipped sample
        if i % 211 == 7:
            m = np.full(3, np.nan)  # NaN field
        if i % 389 == 11:
            a = np.zeros(3)  # no gravity direction
        form = i % 4
        args = [
            (g, a, m),
            (tuple(g), tuple(a), tuple(m)),
            (list(g), list(a), None),
            (g.astype(np.float32), a, m),
        ][form]
        dt = None if i % 3 == 0 else float(dts[i])
        qr = ref.update(*args, dt=dt)
        qc = c.update(*args, dt=dt)
        assert np.max(np.abs(qr - qc)) <= TOL, f"{name}: sample {i} differs"
        for p in props:
            assert (
                np.all(np.asarray(getattr(ref, p)) == np.asarray(getattr(c, p)))
                or np.max(np.abs(np.asarray(getattr(ref, p), float) - np.asarray(getattr(c, p), float)))
                <= TOL
            ), f"{name}: {p} differs at sample {i}"
        hard_iron_seen |= name == "robust" and bool(np.any(c.hard_iron != 0))
    assert hard_iron_seen == (name == "robust")
    np.testing.assert_allclose(c.quaternion, ref.quaternion, rtol=0, atol=TOL)


def test_flagship_run_gives_its_update_loops_bits(sim, twin_class):
    """The compiled 9D run defers each sample's magnetometer step until after the next
    sample's 6D part (gk_robust_update_deferred): the bits must still be the per-sample
    update's, through skipped samples (also the first and the last), NaN fields, samples
    without gravity, and a run that continues a filter's state."""
    rate, gyr, acc, mag = sim
    n = 9000  # into the magnet's stretch: rejection and the hard-iron path run too
    gyr, acc, mag = gyr[:n].copy(), acc[:n].copy(), mag[:n].copy()
    gyr[5::97, 1] = np.nan
    gyr[[0, n - 1], 0] = np.nan
    mag[7::211] = np.nan
    mag[2] = np.nan  # the first usable sample has no field
    acc[11::389] = 0.0
    loop = twin_class("robust")(rate)
    q9 = np.empty((n, 4))
    q6 = np.empty((n, 4))
    for i in range(n):
        q9[i] = loop.update(gyr[i], acc[i], mag[i])
        q6[i] = loop.quaternion_6d
    run = twin_class("robust")(rate)
    cut = 4000
    a9, a6 = run.run_both(gyr[:cut], acc[:cut], mag[:cut])
    b9 = run.run(gyr[cut:], acc[cut:], mag[cut:])
    np.testing.assert_array_equal(np.vstack([a9, b9]), q9)
    np.testing.assert_array_equal(a6, q6[:cut])
    for p in (
        "quaternion",
        "quaternion_6d",
        "gyro_bias",
        "gyro_bias_sigma",
        "hard_iron",
        "mag_disturbed",
        "at_rest",
    ):
        np.testing.assert_array_equal(np.asarray(getattr(run, p)), np.asarray(getattr(loop, p)), err_msg=p)
    one = twin_class("robust")(rate)
    np.testing.assert_array_equal(one.run(gyr[1:2], acc[1:2], mag[1:2]), q9[1:2])


@pytest.mark.parametrize("name", NAMES)
def test_reset_and_first_samples(name, reference_class, twin_class):
    ref, c = both(name, reference_class, twin_class, 100.0)
    np.testing.assert_array_equal(c.quaternion, ref.quaternion)  # identity before any sample
    for f in (ref, c):
        f.update([0.1, 0.0, 0.0], [0.0, 0.0, 0.0])  # zero acc: stays uninitialised
        f.update([0.1, 0.2, -0.1], [0.0, -9.81, 0.1], [20.0, 0.0, -40.0])
        f.update([0.1, 0.2, -0.1], [0.3, -9.8, 0.1], [20.0, 1.0, -40.0])
    np.testing.assert_allclose(c.quaternion, ref.quaternion, rtol=0, atol=TOL)
    ref.reset()
    c.reset()
    np.testing.assert_array_equal(c.quaternion, ref.quaternion)
    g = np.tile([0.01, -0.02, 0.03], (50, 1))
    a = np.tile([0.0, 0.0, 9.81], (50, 1))
    assert_equal_runs(ref.run(g, a), c.run(g, a), f"{name} after reset")


@pytest.mark.parametrize("name", NAMES)
def test_parameters_reach_the_core(name, excerpt_rec, reference_class, twin_class):
    """Non-default parameters change the C result exactly as the reference's."""
    override = {
        "madgwick": {"beta": 0.3},
        "mahony": {"k_p": 2.0, "k_i": 0.05},
        "complementary": {"tau_acc": 0.5, "tau_mag": 2.0},
        "robust": {"tau_acc": 1.0, "tau_mag": 3.0, "rest_min_time": 0.5},
    }[name]
    rec = excerpt_rec
    ref, c = both(name, reference_class, twin_class, rec.rate, **override)
    default = twin_class(name)(rec.rate).run(rec.gyr[:2000], rec.acc[:2000], rec.mag[:2000])
    a = ref.run(rec.gyr[:2000], rec.acc[:2000], rec.mag[:2000])
    b = c.run(rec.gyr[:2000], rec.acc[:2000], rec.mag[:2000])
    assert_equal_runs(a, b, f"{name} {override}")
    assert np.max(np.abs(default - b)) > 1e-6  # the override did something


@pytest.mark.parametrize("name", NAMES)
def test_bad_input_is_refused_like_the_reference(name, twin_class, reference_class):
    c = twin_class(name)(100.0)
    with pytest.raises(ValueError, match="3 numbers"):
        c.update([0, 0], [0, 0, 9.81])
    with pytest.raises(ValueError, match="mag must have the shape"):
        c.run(np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="acc must have the shape"):
        c.run(np.zeros((4, 3)), np.zeros((3, 3)))
    if name != "robust":  # the classics refuse a bad dt; the flagship skips the sample
        with pytest.raises(ValueError, match="dt"):
            c.update([0, 0, 0], [0, 0, 9.81], dt=-0.01)
    assert isinstance(c, reference_class(name))


finite = st.floats(-30.0, 30.0, allow_nan=False)
sample = st.tuples(
    st.tuples(finite, finite, finite),
    st.tuples(finite, finite, finite),
    st.one_of(st.none(), st.tuples(finite, finite, finite)),
    st.sampled_from([None, 0.001, 0.01, 0.05]),
)


@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=40, deadline=None)
@given(samples=st.lists(sample, min_size=1, max_size=60))
def test_arbitrary_sample_streams(name, samples, reference_class, twin_class):
    ref, c = both(name, reference_class, twin_class, 100.0)
    for g, a, m, dt in samples:
        np.testing.assert_allclose(c.update(g, a, m, dt), ref.update(g, a, m, dt), rtol=0, atol=TOL)


def whole_trial(path, name, reference_class, twin_class):
    from gimbalkit.logs.broad import read_broad

    rec = read_broad(path)
    if name == "robust":  # one pass gives the 9D and the 6D estimate
        r9, r6 = reference_class(name)(rec.rate).run_both(rec.gyr, rec.acc, rec.mag)
        c9, c6 = twin_class(name)(rec.rate).run_both(rec.gyr, rec.acc, rec.mag)
        assert_equal_runs(r9, c9, f"{path.name} {name} 9d")
        assert_equal_runs(r6, c6, f"{path.name} {name} 6d")
        return
    for mode, mag in (("9d", rec.mag), ("6d", None)):
        a = reference_class(name)(rec.rate).run(rec.gyr, rec.acc, mag)
        b = twin_class(name)(rec.rate).run(rec.gyr, rec.acc, mag)
        assert_equal_runs(a, b, f"{path.name} {name} {mode}")


def test_flagship_equal_over_a_whole_broad_trial(broad_dir, reference_class, twin_class):
    whole_trial(broad_dir / DEFAULT_TRIAL, "robust", reference_class, twin_class)


#: The BROAD trials by number (01 ... 36), one test each: a whole trial on the Python
#: flagship takes ~30-60 s on a busy core, and twenty of them in one test would outlast the
#: per-test timeout.
TRIALS = (
    "01",
    "02",
    "04",
    "05",
    "06",
    "08",
    "10",
    "11",
    "14",
    "15",
    "18",
    "24",
    "26",
    "28",
    "29",
    "30",
    "32",
    "33",
    "35",
    "36",
)


@pytest.mark.slow
@pytest.mark.parametrize("trial", TRIALS)
@pytest.mark.parametrize("name", NAMES)
def test_equal_over_every_broad_trial(name, trial, broad_dir, reference_class, twin_class):
    (path,) = sorted(broad_dir.glob(f"{trial}_*.mat"))
    whole_trial(path, name, reference_class, twin_class)


def test_filters_create_uses_the_twin_whenever_the_c_backend_is_active(core):
    """The choice is the backend's alone: every ported filter is its twin under C, the
    reference under Python (equality is what the tests above prove)."""
    from gimbalkit import backend, filters

    with backend.using("python"):
        references = {n: filters.filter_class(n) for n in NAMES}
    assert all(c.__module__.startswith("gimbalkit.filters") for c in references.values())
    with backend.using("c"):
        for n in NAMES:
            cls = filters.filter_class(n)
            assert cls.__mro__[1] is backend.core().Filter and issubclass(cls, references[n])


def test_twin_choice_does_not_read_source_code(core):
    """Installed from bytecode only, the twin is still chosen: nothing inspects sources."""
    import subprocess
    import sys

    code = (
        "import inspect\n"
        "def refuse(*a, **k): raise OSError('could not get source code')\n"
        "inspect.getsource = inspect.getsourcelines = inspect.findsource = refuse\n"
        "from gimbalkit import backend, filters\n"
        "backend.use('c')\n"
        "print(*(filters.filter_class(n).__mro__[1].__name__ for n in filters.names()))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["Filter"] * len(NAMES)
