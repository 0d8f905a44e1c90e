"""Clock unwrapping and device→host time mapping (minimum delay with drift)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from gimbalkit.devices.bridge.clock import ClockUnwrapper, DeviceClockMapper, lower_envelope_line


def test_unwrap_across_the_32_bit_wrap():
    u = ClockUnwrapper(32)
    raw = [2**32 - 2000, 2**32 - 1000, 0, 1000, 2000]
    assert [u.unwrap(r) for r in raw] == [2**32 - 2000, 2**32 - 1000, 2**32, 2**32 + 1000, 2**32 + 2000]


def test_unwrap_small_backstep_and_reset():
    u = ClockUnwrapper(32)
    assert u.unwrap(10) == 10
    assert u.unwrap(2**32 - 5) == -5  # 15 µs back across zero, not 71 minutes forward
    u.reset()
    assert u.unwrap(7) == 7


@given(st.integers(0, 2**32 - 1), st.lists(st.integers(0, 2**31 - 1), max_size=50))
def test_unwrap_recovers_any_forward_steps(start, steps):
    u = ClockUnwrapper(32)
    t = start
    assert u.unwrap(t) == t
    for s in steps:
        t += s
        assert u.unwrap(t % 2**32) == t


def test_lower_envelope_line_spans_the_mean():
    pts = [(0.0, 5.0), (1.0, 1.0), (2.0, 4.0), (3.0, 2.0), (4.0, 6.0)]
    a, b = lower_envelope_line(pts)
    assert all(y >= a * x + b - 1e-12 for x, y in pts)
    # Hull edge from (1, 1) to (3, 2) contains the mean x = 2.
    assert a == pytest.approx(0.5) and b == pytest.approx(0.5)


def simulate(n=8000, rate=1000.0, drift=150e-6, burst_s=0.016, seed=1, offset=123.4):
    """Device stamps at 1/rate; the host receives in bursts (an FTDI latency timer), each
    burst after its own exponential scheduling delay; returns device s, true host s and
    receive host s."""
    rng = np.random.default_rng(seed)
    dev = np.arange(n) / rate
    true_host = offset + dev * (1 + drift)
    burst = np.ceil(true_host / burst_s).astype(int)  # delivered at the next flush
    first = burst.min()
    late = 0.0002 + rng.exponential(0.0015, burst.max() - first + 1)
    rx = burst * burst_s + late[burst - first]
    rx = np.maximum.accumulate(rx)  # a byte stream arrives in order
    return dev, true_host, rx


@pytest.mark.parametrize("drift", [0.0, 150e-6, -3000e-6])
def test_mapping_is_smooth_and_close_under_bursts(drift):
    dev, true_host, rx = simulate(drift=drift)
    m = DeviceClockMapper()
    out = np.array([m.map(d, r) for d, r in zip(dev, rx)])
    assert np.all(np.diff(out) >= 0)
    assert np.all(out <= rx + 1e-12)  # never after the frame arrived
    settled = slice(3000, None)  # after 3 s
    err = out[settled] - true_host[settled]
    dt = np.diff(out[settled])
    raw_dt = np.diff(rx[settled])
    assert raw_dt.max() > 0.010  # the input really is bursty
    assert np.abs(err).max() < 0.0015  # within the smallest transport delay seen
    assert dt.std() < 5e-6 and abs(dt.mean() - (1 + drift) / 1000.0) < 1e-6


@pytest.mark.parametrize("drift", [80e-6, -2500e-6])
def test_drift_estimate(drift):
    # 1 kHz samples into a 16 ms burst grid stay in step for seconds (the minimum delay
    # then wanders with their phase); at 200 Hz over a minute the phases are diverse.
    dev, true_host, rx = simulate(n=12000, rate=200.0, drift=drift, seed=3)
    m = DeviceClockMapper()
    out = np.array([m.map(d, r) for d, r in zip(dev, rx)])
    assert m.drift == pytest.approx(drift, abs=20e-6)
    assert np.abs(out[4000:] - true_host[4000:]).max() < 0.0015


def test_reset_forgets_the_old_mapping():
    m = DeviceClockMapper()
    for i in range(100):
        m.map(i * 0.01, 50.0 + i * 0.01 + 0.001)
    m.reset()
    assert not m.ready
    assert m.map(0.0, 80.0) == 80.0
