"""benchmarks/broad.py runs end to end (on the excerpt by default, on real trials when slow)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from gimbalkit import accuracy
from gimbalkit.logs.broad import read_broad

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "broad.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_broad", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_harness_on_the_excerpt(bench, excerpt, tmp_path, capsys):
    out = tmp_path / "b.json"
    assert (
        bench.main(
            [
                "--data",
                str(excerpt.parent),
                "--filters",
                "madgwick,complementary",
                "--json",
                str(out),
                "--throughput-samples",
                "300",
            ]
        )
        == 0
    )
    doc = json.loads(out.read_text())
    assert doc["filters"] == ["madgwick", "complementary"]
    (trial,) = doc["trials"]
    assert trial["group"] == "undisturbed"
    rec = read_broad(excerpt)
    from gimbalkit import filters

    q6 = filters.create("madgwick", rec.rate).run(rec.gyr, rec.acc)
    s6 = accuracy.score(q6, rec.ref_quat, rec.movement, remove_heading=True)
    assert trial["scores"]["madgwick"]["6d"]["total_rmse_deg"] == pytest.approx(s6.total_rmse_deg)
    assert doc["groups"]["all"]["madgwick"]["incl_6d"] == pytest.approx(s6.inclination_rmse_deg)
    assert doc["throughput_samples_per_s"]["madgwick [python]"]["loop"] > 0
    assert doc["backend"] in ("c", "python")
    text = capsys.readouterr().out
    assert "== all (1 trials)" in text and "throughput" in text


def test_unknown_filter_is_named(bench, excerpt):
    with pytest.raises(SystemExit, match="unknown filter 'nope'"):
        bench.main(["--data", str(excerpt.parent), "--filters", "nope"])


@pytest.mark.slow
def test_harness_reproduces_vqf_on_two_real_trials(bench, broad_dir, tmp_path):
    pytest.importorskip("vqf")
    import vqf

    out = tmp_path / "b.json"
    assert (
        bench.main(
            [
                "--data",
                str(broad_dir),
                "--trials",
                "02,24",
                "--filters",
                "vqf,madgwick",
                "--json",
                str(out),
                "--throughput-samples",
                "0",
            ]
        )
        == 0
    )
    doc = json.loads(out.read_text())
    assert [t["trial"][:2] for t in doc["trials"]] == ["02", "24"]
    for t in doc["trials"]:
        rec = read_broad(broad_dir / f"{t['trial']}.mat")
        c = np.ascontiguousarray
        q = vqf.VQF(1 / rec.rate).updateBatch(c(rec.gyr), c(rec.acc), c(rec.mag))["quat9D"]
        s = accuracy.score(q, rec.ref_quat, rec.movement)
        assert t["scores"]["vqf"]["9d"]["total_rmse_deg"] == pytest.approx(s.total_rmse_deg)
        assert np.isfinite(t["scores"]["madgwick"]["9d"]["total_rmse_deg"])


def test_timing_perturbations_and_the_rate_they_tell(bench):
    rate, n = 100.0, 1000
    for kind in bench.TIMING_PERTURBATIONS:
        gyr = np.zeros((n, 3))
        gyr[600:700, 2] = 1.0  # the gap goes where the sensor turns fastest
        idx, t = bench.perturb_timing(kind, n, rate, seed=3, gyr=gyr)
        assert len(idx) == len(t) and np.all(np.diff(t) >= 0.0), kind
        assert bench.rate_for(kind, rate) == pytest.approx(
            rate * 100.0 / 86.7 if kind == "mislabelled" else rate
        )
    idx, t = bench.perturb_timing("mislabelled", n, rate, seed=3)
    np.testing.assert_array_equal(idx, np.arange(n))
    np.testing.assert_array_equal(t, np.arange(n) / rate)  # the times stay true
    idx, t = bench.perturb_timing("gap", n, rate, seed=3, gyr=gyr)
    assert len(idx) == n - 100 and 600 <= np.flatnonzero(np.diff(idx) > 1)[0] + 1 <= 700
