"""Replay output a person can read: t from the log's start, angles for display, no false
saturation warnings."""

from __future__ import annotations

import numpy as np
import pytest

from gimbalkit.logs.csv_log import read_csv, write_csv

LSB_2000 = np.radians(1.0 / 16.4)  # ±2000 °/s at 16.4 LSB per °/s (MPU-6050 PS rev 3.4, 6.1)


def sine_log(path, t0=1290.0, n=2000, rate=200.0, peak_dps=90.0):
    t = t0 + np.arange(n) / rate
    gyr = np.zeros((n, 3))
    gyr[:, 2] = np.round(np.radians(peak_dps) * np.sin(2 * np.pi * 0.5 * (t - t0)) / LSB_2000) * LSB_2000
    acc = np.tile([0.0, 0.0, 9.80665], (n, 1))
    write_csv(path, t, gyr, acc, rate=rate)
    return t


def test_csv_t_counts_from_the_start_with_the_start_in_a_header(tmp_path):
    t = sine_log(tmp_path / "a.csv")
    text = (tmp_path / "a.csv").read_text()
    assert "# t_start_s=1290\n" in text
    rec = read_csv(tmp_path / "a.csv")
    assert rec.t[0] == 0.0 and rec.t[-1] == pytest.approx(t[-1] - t[0])


def test_an_old_csv_without_a_start_line_reads_as_before(tmp_path):
    old = tmp_path / "old.csv"
    old.write_text("# rate_hz=100\nt,gx,gy,gz,ax,ay,az\n1290.00,0,0,0,0,0,9.8\n1290.01,0,0,0,0,0,9.8\n")
    rec = read_csv(old)
    assert rec.t[0] == 1290.0 and len(rec) == 2


def test_replay_of_a_sine_at_90_dps_does_not_warn_saturated_and_plots_angles(tmp_path, gimbalkit):
    pytest.importorskip("matplotlib")
    log = tmp_path / "sine.csv"
    sine_log(log)
    png, est = tmp_path / "p.png", tmp_path / "est.csv"
    r = gimbalkit("replay", str(log), "--plot", str(png), "--out", str(est), "--filter", "madgwick")
    assert r.code == 0, r.err
    assert "saturated" not in r.err
    assert png.stat().st_size > 10_000
    lines = est.read_text().splitlines()
    assert lines[0].startswith("# t_start_s=") and lines[1] == "t,qw,qx,qy,qz"
    assert float(lines[2].split(",")[0]) == 0.0


def test_a_range_in_the_csv_is_used_by_the_saturation_check(tmp_path):
    n = 600
    t = np.arange(n) / 200.0
    gyr = np.zeros((n, 3))
    gyr[:, 0] = np.radians(100.0) * np.sin(2 * np.pi * t)  # reaches ±100 °/s
    acc = np.tile([0.0, 0.0, 9.80665], (n, 1))
    write_csv(tmp_path / "r.csv", t, gyr, acc, rate=200.0, ranges={"gyr": np.radians(2000.0)})
    rec = read_csv(tmp_path / "r.csv")
    assert not any("saturated" in w for w in rec.warnings)
    write_csv(tmp_path / "s.csv", t, gyr, acc, rate=200.0, ranges={"gyr": np.radians(90.0)})
    rec = read_csv(tmp_path / "s.csv")  # a ±90 °/s gyro: those peaks are clipped
    assert any("gyr looks saturated" in w for w in rec.warnings)
