"""The flagship's 2nd-order Butterworth low-pass (gimbalkit.filters.robust._LowPass): at a
fixed step it is scipy's pre-warped bilinear Butterworth, and its time constant is a time
in seconds whatever the steps (samples missing, bursts), which is what keeps the tilt
low-pass and the output lead that compensates its delay in agreement (issue 15)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from gimbalkit.filters.robust import _LowPass


def filtered(lp: _LowPass, xs, steps=None):
    out = []
    for k, x in enumerate(xs):
        if steps is not None:
            lp.set_step(float(steps[k]))
        out.append(list(lp.step([float(v) for v in np.atleast_1d(x)])))
    return np.array(out)


@settings(max_examples=30, deadline=None)
@given(
    tau=st.floats(0.02, 5.0),
    rate=st.sampled_from([50.0, 100.0, 285.7, 1000.0]),
    seed=st.integers(0, 2**16),
)
def test_at_a_fixed_step_it_is_scipys_prewarped_bilinear_butterworth(tau, rate, seed):
    # scipy.signal.butter pre-warps a digital filter's cutoff, as _LowPass does.
    fc = math.sqrt(2.0) / (2.0 * math.pi * tau)
    b, a = signal.butter(2, fc, fs=rate)
    x = np.random.default_rng(seed).normal(size=(600, 2)) + [3.0, -1.0]
    zi = signal.lfilter_zi(b, a)[:, None] * x[0]  # steady state at the first sample
    want, _ = signal.lfilter(b, a, x, axis=0, zi=zi)
    got = filtered(_LowPass(tau, 1.0 / rate, 2), x)
    np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-9 * np.abs(x).max())


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**16), level=st.floats(-20.0, 20.0))
def test_a_constant_input_stays_put_whatever_the_steps(seed, level):
    # A state that is not physical (a difference equation's history) jumps when the step
    # changes; the output and its rate do not.
    steps = np.random.default_rng(seed).choice([0.5e-3, 5e-3, 15e-3, 40e-3], 300)
    got = filtered(_LowPass(3.0, 5e-3, 1), np.full(300, level), steps)
    np.testing.assert_allclose(got, level, rtol=1e-13, atol=1e-13)


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**16), drop=st.floats(0.1, 0.6), tau=st.sampled_from([0.5, 3.0]))
def test_the_time_constant_is_a_time_with_samples_missing(seed, drop, tau):
    # The same smooth input at 200 Hz, and with a fraction of the samples dropped (their
    # true steps given): at the samples both have, the outputs agree to the trapezoidal
    # rule's error, far inside the stretch a per-sample filter shows (at 30 % dropped its
    # time constant would be tau / 0.7).
    rate, n = 200.0, 4000
    t = np.arange(n) / rate
    x = np.sin(2 * math.pi * t / (4 * tau)) + np.where(t > 3 * tau, 1.0, 0.0)
    uniform = filtered(_LowPass(tau, 1.0 / rate, 1), x)[:, 0]
    keep = np.flatnonzero(np.random.default_rng(seed).random(n) >= drop)
    keep[0] = 0
    steps = np.diff(t[keep], prepend=t[keep[0]] - 1.0 / rate)
    dropped = filtered(_LowPass(tau, 1.0 / rate, 1), x[keep], steps)[:, 0]
    err = np.abs(dropped - uniform[keep]).max()
    # The step at 3 tau is seen up to a few samples late: its share of the error.
    assert err < 0.03, err  # 0.013 at worst over 150 random draws
    # A per-sample filter (the steps ignored) is far off on the same rows.
    stretched = filtered(_LowPass(tau, 1.0 / rate, 1), x[keep])[:, 0]
    assert np.abs(stretched - uniform[keep]).max() > max(0.1, 3 * err)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**16), tau=st.sampled_from([0.05, 0.5]))
def test_steps_long_against_tau_stay_damped(seed, tau):
    # Steps up to the gap limit (0.25 s at BROAD's rate) are several time constants of
    # the field-norm low-pass (0.05 s). Pre-warped past Nyquist, the tangent would turn
    # negative and undamp such a step; held, the output stays within the input's range
    # but for the Butterworth's few-percent overshoot.
    rng = np.random.default_rng(seed)
    steps = np.where(rng.random(2000) < 0.05, rng.uniform(0.05, 0.25, 2000), 1.0 / 285.7)
    t = np.cumsum(steps)
    x = 50.0 + 5.0 * np.sin(2 * math.pi * 0.5 * t) + rng.normal(0.0, 1.0, 2000)
    y = filtered(_LowPass(tau, 1.0 / 285.7, 1), x, steps)[:, 0]
    assert np.all(np.isfinite(y))
    lo, hi = x.min(), x.max()
    margin = 0.1 * (hi - lo)
    assert lo - margin <= y.min() and y.max() <= hi + margin, (y.min(), y.max(), lo, hi)
