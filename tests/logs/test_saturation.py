"""Saturation warnings need values pinned at a full scale, or the sensor's known range."""

from __future__ import annotations

import numpy as np
import pytest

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


def _mcap_with(path, gyr, metadata):
    from gimbalkit.devices.sample import Sample
    from gimbalkit.logs.mcap_log import McapRecorder

    with McapRecorder(path, metadata=metadata) as rec:
        for k, g in enumerate(gyr):
            rec.record_sample(Sample(k / 500.0, g, np.array([0.0, 0.0, 9.81]), seq=k))


def test_an_mcap_log_carries_the_sensor_range_for_the_saturation_check(tmp_path):
    from gimbalkit.logs.mcap_log import read_mcap

    # A sensor whose full scale is no standard one (±3 rad/s, e.g. a scaled module):
    # pinned at it, the signal is saturation only the recorded range can reveal.
    g = np.clip(sine(300.0), -3.0, 3.0)
    _mcap_with(tmp_path / "ranged.mcap", g, {"rate_hz": 500, "gyr_range": 3.0, "acc_range": 9.80665 * 16})
    _mcap_with(tmp_path / "bare.mcap", g, {"rate_hz": 500})
    assert any("gyr looks saturated" in w for w in read_mcap(tmp_path / "ranged.mcap").warnings)
    assert not any("saturated" in w for w in read_mcap(tmp_path / "bare.mcap").warnings)
    # and a peak well inside the recorded range is not
    _mcap_with(tmp_path / "calm.mcap", quantised(sine(90.0), LSB_2000), {"gyr_range": np.radians(2000.0)})
    assert not any("saturated" in w for w in read_mcap(tmp_path / "calm.mcap").warnings)


def test_a_damaged_range_in_mcap_metadata_names_the_file(tmp_path):
    from gimbalkit.logs.mcap_log import read_mcap
    from gimbalkit.logs.recording import RecordingError

    _mcap_with(tmp_path / "bad.mcap", sine(10.0, n=50), {"gyr_range": "lots"})
    with pytest.raises(RecordingError, match=r"bad\.mcap: damaged metadata: gyr_range = 'lots'"):
        read_mcap(tmp_path / "bad.mcap")
