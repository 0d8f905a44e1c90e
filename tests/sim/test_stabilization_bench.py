"""The stabilisation benchmark's short version, its figures against generous bounds.

The bounds sit well outside the figures the full benchmark measures (docs/guides/
stabilization.md): they catch a broken chain (a wrong sign, a lost feed-forward, a servo
model that stopped moving), not a regression of a few percent. Simulated time only: no
timing is asserted.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from gimbalsim.stabilization import SineMotion, bandwidth, run

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_ours_beats_the_naive_baseline_on_realistic_servos():
    ours = run(duration=6.0, scenario="handheld", preset="xl430", controller="ours")
    naive = run(duration=6.0, scenario="handheld", preset="xl430", controller="euler")
    assert ours["pointing_error_rms_deg"] < 0.6
    assert naive["pointing_error_rms_deg"] > 3.0 * ours["pointing_error_rms_deg"]
    assert 0.0 < ours["vibration_range_deg"] < 1.2


@pytest.mark.slow
def test_rejection_falls_off_with_frequency():
    low = run(duration=5.5, preset="xl430", controller="ours", motion=SineMotion(0.5))
    high = run(duration=5.0, preset="xl430", controller="ours", motion=SineMotion(15.0))
    assert low["pointing_error_rms_deg"] < 0.5 * high["pointing_error_rms_deg"]


def test_bandwidth_is_the_log_interpolated_crossing():
    # Log-interpolated crossing of 1/√2: 10 ** (1 + log10(0.707)) ≈ 7.07 Hz.
    assert bandwidth([1.0, 10.0], [0.1, 1.0]) == pytest.approx(10.0 ** (1 + math.log10(1 / math.sqrt(2))))
    assert bandwidth([1.0, 10.0], [0.1, 0.2]) is None


@pytest.mark.slow
def test_benchmark_quick_run_within_bounds(tmp_path):
    out = tmp_path / "stab.json"
    r = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / "stabilization.py"), "--quick", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    rows = {(x["preset"], x["controller"]): x for x in json.loads(out.read_text())["table"]}
    ours, naive = rows[("xl430", "ours")], rows[("xl430", "euler")]
    assert ours["rms_deg"] < 0.6 and ours["vibration_range_deg"] < 1.2
    assert naive["rms_deg"] > 3.0 * ours["rms_deg"]
    assert rows[("xl430", "ours-no-comp")]["rms_deg"] > ours["rms_deg"]
    assert rows[("mg996r", "ours")]["rms_deg"] < 1.5
