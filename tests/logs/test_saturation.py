"""Saturation warnings need values pinned at a full scale, or the sensor's known range."""

from __future__ import annotations

import numpy as np

from gimbalkit.logs.recording import GYR_FULL_SCALES, saturated_rows

LSB_2000 = np.radians(1.0 / 16.4)  # MPU-6050 at ±2000 °/s: 16.4 LSB per °/s (PS rev 3.4, 6.1)


def quantised(x: np.ndarray, lsb: float) -> np.ndarray:
    return np.clip(np.round(x / lsb), -32768, 32767) * lsb


def sine(peak_dps: float, n: int = 2000, rate: float = 500.0) -> np.ndarray:
    t = np.arange(n) / rate
    g = np.zeros((n, 3))
    g[:, 2] = np.radians(peak_dps) * np.sin(2 * np.pi * 0.5 * t)
    return g


def test_a_sine_peak_far_from_full_scale_is_not_saturation():
    g = quantised(sine(90.0), LSB_2000)
    assert saturated_rows(g, min_run=3).any()  # the old heuristic: repeats at the peak
    assert not saturated_rows(g, full_scales=GYR_FULL_SCALES).any()
    assert not saturated_rows(g, limit=np.radians(2000.0)).any()


def test_a_signal_clipped_at_the_sensor_range_is_saturation():
    g = quantised(sine(3000.0), LSB_2000)  # beyond ±2000 °/s: pinned at 32767 counts
    rows = saturated_rows(g, full_scales=GYR_FULL_SCALES)
    assert rows.sum() > 100
    assert np.array_equal(rows, saturated_rows(g, limit=np.radians(2000.0)))
