"""Reports a person can read: the status legend, the verdict line."""

from __future__ import annotations

from gimbalkit.commands.demo import verdict, verdict_lines


def test_the_status_legend_is_in_the_help(gimbalkit):
    for cmd in ("demo", "run"):
        r = gimbalkit(cmd, "--help")
        assert r.code == 0
        assert "status line fields:" in r.out and "no-rest" in r.out and "imu_drop=N" in r.out


def test_the_verdict_says_which_targets_were_met():
    rep = {
        "pointing_error_rms_deg": 0.17,
        "pointing_error_max_deg": 3.5,
        "deadline_misses": 0,
        "servo_errors": 0,
    }
    rows = verdict(rep, 200.0)
    lines = verdict_lines(rows)
    assert lines[0] == "pointing RMS 0.17° (target ≤ 1°) ✓"
    assert lines[1] == "pointing max 3.50° (target ≤ 3°) ✗"
    assert lines[2] == "deadline misses 0 (target ≤ 0) ✓"
    assert lines[-1] == "verdict: 3 of 4 targets met ✗"
