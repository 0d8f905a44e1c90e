"""BROAD reader, recording validation and ``gimbalkit replay`` on the committed excerpt."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from scipy.io import loadmat, savemat

from gimbalkit import accuracy, filters
from gimbalkit.cli import main
from gimbalkit.logs.broad import read_broad, read_broad_arrays, trial_group
from gimbalkit.logs.recording import (
    Recording,
    RecordingError,
    check_recording,
    read_recording,
    saturated_rows,
)


def _mat(path):
    return {k: v for k, v in loadmat(str(path)).items() if not k.startswith("__")}


def test_excerpt_reads_as_a_valid_recording(excerpt):
    rec = read_recording(excerpt)
    assert len(rec) == 6000
    assert rec.rate == pytest.approx(285.714, abs=1e-3)
    assert rec.gyr.shape == rec.acc.shape == rec.mag.shape == (6000, 3)
    assert rec.ref_quat.shape == (6000, 4) and rec.movement.dtype == bool
    assert 4000 < rec.movement.sum() < 6000
    assert rec.t[1] - rec.t[0] == pytest.approx(1 / rec.rate)
    assert "BROAD" in rec.info and rec.warnings == []
    # at rest at the start: gravity on the sensor's axes, about 9.81
    assert np.linalg.norm(rec.acc[:100].mean(axis=0)) == pytest.approx(9.81, abs=0.15)


def test_replay_reports_the_benchmark_figures(excerpt, tmp_path, capsys):
    report = tmp_path / "r.json"
    assert (
        main(["replay", str(excerpt), "--filter", "madgwick", "--report", str(report), "--no-progress"]) == 0
    )
    doc = json.loads(report.read_text())
    for key in ("total_rmse_deg", "heading_rmse_deg", "inclination_rmse_deg", "samples", "filter"):
        assert key in doc
    assert doc["filter"] == "madgwick" and doc["mode"] == "9d"
    # the same numbers as scoring directly
    rec = read_broad(excerpt)
    q = filters.create("madgwick", rec.rate).run(rec.gyr, rec.acc, rec.mag)
    s = accuracy.score(q, rec.ref_quat, rec.movement)
    assert doc["total_rmse_deg"] == pytest.approx(s.total_rmse_deg, rel=1e-12)
    assert doc["samples"] == s.samples == int(rec.movement.sum())
    # and a sane level for a real slow-rotation recording
    assert 0.2 < doc["total_rmse_deg"] < 4.0
    out = capsys.readouterr().out
    assert "total RMSE" in out and "inclination RMSE" in out


def test_replay_6d_removes_the_heading_offset(excerpt, tmp_path):
    report = tmp_path / "r6.json"
    assert (
        main(["replay", str(excerpt), "--filter", "mahony", "--6d", "--report", str(report), "--no-progress"])
        == 0
    )
    doc = json.loads(report.read_text())
    assert doc["mode"] == "6d"
    rec = read_broad(excerpt)
    q = filters.create("mahony", rec.rate).run(rec.gyr, rec.acc)
    assert doc["heading_offset_deg"] == pytest.approx(
        np.degrees(accuracy.heading_offset(q, rec.ref_quat, rec.movement))
    )


def test_replay_parameter_overrides_and_plot(excerpt, tmp_path):
    pytest.importorskip("matplotlib")
    report, png = tmp_path / "r.json", tmp_path / "p.png"
    assert (
        main(
            [
                "replay",
                str(excerpt),
                "--filter",
                "madgwick",
                "--set",
                "beta=0.05",
                "--report",
                str(report),
                "--plot",
                str(png),
                "--no-progress",
            ]
        )
        == 0
    )
    assert json.loads(report.read_text())["params"] == {"beta": 0.05}
    assert png.stat().st_size > 10_000


def test_replay_without_reference_writes_orientations_csv(excerpt, tmp_path, capsys):
    data = _mat(excerpt)
    del data["opt_quat"], data["movement"]
    bare = tmp_path / "bare.mat"
    savemat(str(bare), data)
    out = tmp_path / "est.csv"
    assert main(["replay", str(bare), "--filter", "complementary", "--out", str(out), "--no-progress"]) == 0
    rows = list(csv.reader(out.open()))
    assert rows[0][0].startswith("# t_start_s=")  # the absolute start; t counts from it
    assert rows[1] == ["t", "qw", "qx", "qy", "qz"]
    assert len(rows) == 6002
    assert float(rows[2][0]) == 0.0
    q = np.array(rows[2:], dtype=float)[:, 1:]
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
    assert "no reference" in capsys.readouterr().err


def test_replay_bad_input_gives_a_clear_message(excerpt, tmp_path, capsys):
    data = _mat(excerpt)
    del data["imu_acc"]
    bad = tmp_path / "noacc.mat"
    savemat(str(bad), data)
    assert main(["replay", str(bad), "--filter", "madgwick"]) == 2
    err = capsys.readouterr().err
    assert "missing key(s) imu_acc" in err and "noacc.mat" in err
    assert main(["replay", str(tmp_path / "nothere.mat")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["replay", str(excerpt), "--filter", "nosuchfilter"]) == 2
    assert "unknown filter" in capsys.readouterr().err
    assert main(["replay"]) == 2
    assert "FILE is required" in capsys.readouterr().err
    assert main(["replay", "--list-filters"]) == 0
    listed = capsys.readouterr().out.split("\n")
    assert "madgwick" in listed and any(line.endswith("(default)") for line in listed)
    txt = tmp_path / "log.xyz"
    txt.write_text("1,2,3\n")
    assert main(["replay", str(txt)]) == 2
    assert "unknown log format" in capsys.readouterr().err


def test_reader_rejects_mismatched_lengths_and_names_the_key(excerpt):
    data = _mat(excerpt)
    data["imu_mag"] = data["imu_mag"][:-10]
    with pytest.raises(RecordingError, match=r"mismatched lengths.*imu_mag has 5990"):
        read_broad_arrays(data, where="x.mat")
    data = _mat(excerpt)
    data["opt_quat"] = data["opt_quat"][:, :3]
    with pytest.raises(RecordingError, match=r"opt_quat must have shape \(N, 4\)"):
        read_broad_arrays(data)
    data = _mat(excerpt)
    data["sampling_rate"] = np.array([[0.0]])
    with pytest.raises(RecordingError, match="sampling_rate"):
        read_broad_arrays(data)


def test_nan_samples_are_reported_and_skipped_by_replay(excerpt, tmp_path, capsys):
    data = _mat(excerpt)
    gyr = data["imu_gyr"].astype(np.float64)
    gyr[3000:3010] = np.nan
    data["imu_gyr"] = gyr
    path = tmp_path / "nan.mat"
    savemat(str(path), data)
    rec = read_broad(path)
    assert any("gyr has NaN/inf in 10 samples (first at index 3000)" in w for w in rec.warnings)
    report = tmp_path / "r.json"
    assert main(["replay", str(path), "--filter", "madgwick", "--report", str(report), "--no-progress"]) == 0
    assert "NaN" in capsys.readouterr().err
    doc = json.loads(report.read_text())
    assert np.isfinite(doc["total_rmse_deg"]) and doc["total_rmse_deg"] < 4.0


def _rec(n=100, **kw):
    base = dict(
        t=np.arange(n) / 100.0,
        gyr=np.zeros((n, 3)),
        acc=np.tile([0, 0, 9.81], (n, 1)),
        mag=None,
        rate=100.0,
        source="test.log",
    )
    base.update(kw)
    return Recording(**base)


def test_non_monotonic_timestamps_are_rejected_with_the_index():
    t = np.arange(100) / 100.0
    t[40] = t[38]
    with pytest.raises(RecordingError, match=r"non-monotonic timestamps: t\[40\]"):
        check_recording(_rec(t=t))
    t = np.arange(100) / 100.0
    t[7] = np.nan
    with pytest.raises(RecordingError, match="non-finite timestamp at index 7"):
        check_recording(_rec(t=t))


def test_shape_and_reference_checks():
    with pytest.raises(RecordingError, match="gyr must have shape"):
        check_recording(_rec(gyr=np.zeros((100, 2))))
    with pytest.raises(RecordingError, match="no samples"):
        check_recording(_rec(n=0))
    q = np.tile([2.0, 0, 0, 0], (100, 1))
    with pytest.raises(RecordingError, match="not a unit quaternion"):
        check_recording(_rec(ref_quat=q))


def test_saturation_is_detected():
    acc = np.tile([0.0, 0.0, 9.81], (100, 1))
    acc[50:55, 2] = 156.96  # sits at +16 g for five samples: clipped
    acc[:, 0] = np.sin(np.arange(100))  # a real signal peaks once
    rows = saturated_rows(acc)
    assert rows[50:55].all() and rows.sum() == 5
    assert saturated_rows(acc, limit=156.9).sum() == 5
    rec = check_recording(_rec(acc=acc))
    assert any("acc looks saturated" in w and "index 50" in w for w in rec.warnings)


def test_uneven_timestamps_are_fed_with_their_own_dt():
    from gimbalkit.commands.replay import estimate

    # A 90° turn about z sampled unevenly; only per-sample dt gets the angle right.
    rng = np.random.default_rng(0)
    dt = rng.uniform(0.005, 0.015, 400)
    t = np.concatenate(([0.0], np.cumsum(dt[1:])))
    rate_z = np.pi / 2 / t[-1]
    rec = _rec(n=400, t=t, gyr=np.tile([0, 0, rate_z], (400, 1)))
    q = estimate(filters.create("mahony", 100.0), rec)
    yaw = np.degrees(accuracy.heading_angles(q[-1:]))[0]
    assert yaw == pytest.approx(90.0, abs=0.01)


def test_trial_group():
    assert trial_group("24_disturbed_tapping_A") == "disturbed"
    assert trial_group("01_undisturbed_slow_rotation_A") == "undisturbed"


def test_every_full_trial_reads_cleanly(broad_dir):
    files = sorted(broad_dir.glob("*.mat"))
    assert len(files) == 20
    for f in files:
        rec = read_recording(f)
        assert len(rec) > 40000 and rec.mag is not None and rec.ref_quat is not None
        assert rec.rate == pytest.approx(285.714, abs=1e-3)
        # the only findings on the real data: occluded reference samples
        assert all("reference missing" in w for w in rec.warnings), rec.warnings


def test_csv_export_of_a_trial_replays_with_the_same_figures(excerpt, tmp_path):
    # The CSV layout carries the movement phase, so a trial exported to CSV is scored
    # over the same samples as the .mat it came from.
    from gimbalkit.logs.csv_log import export_recording

    csv_path = tmp_path / "trial.csv"
    export_recording(read_broad(excerpt), csv_path)
    docs = []
    for path in (excerpt, csv_path):
        report = tmp_path / f"{path.suffix[1:]}.json"
        assert (
            main(["replay", str(path), "--filter", "madgwick", "--report", str(report), "--no-progress"]) == 0
        )
        docs.append(json.loads(report.read_text()))
    mat_doc, csv_doc = docs
    assert csv_doc["samples"] == mat_doc["samples"] < 6000
    assert csv_doc["total_rmse_deg"] == pytest.approx(mat_doc["total_rmse_deg"], rel=1e-9)
