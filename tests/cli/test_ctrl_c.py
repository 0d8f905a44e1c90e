"""Ctrl-C (SIGINT to the command's process group, as a terminal sends it) is clean.

Each test waits for a line the command prints once it is working, never a fixed sleep.
"""

from __future__ import annotations

import json

import pytest


@pytest.mark.slow
def test_ctrl_c_in_the_demo_stops_the_twins_quietly_and_reports(start_gimbalkit, tmp_path):
    rep = tmp_path / "rep.json"
    run = start_gimbalkit("demo", "--no-live", "--duration", "60", "--report", str(rep))
    run.wait_for("t=   2.0s")
    r = run.ctrl_c()
    assert r.code == 130, r.err
    assert "Traceback" not in r.err and "KeyboardInterrupt" not in r.err, r.err
    assert "Input/output error" not in r.err, r.err
    assert "gimbalkit demo report" in r.out and "end_reason               interrupted" in r.out
    assert "no-rest" in r.err or " rest " in r.err
    assert "pointing RMS" in r.out and "(target ≤ 1°)" in r.out and "verdict:" in r.out
    report = json.loads(rep.read_text())
    assert report["end_reason"] == "interrupted" and report["safe_state_ok"] is True
    assert report["verdict"][0]["key"] == "pointing_error_rms_deg"
    assert "pointing_error_max_deg" in report and "compute_p99_us" in report  # every field kept


def test_ctrl_c_in_record_keeps_what_was_recorded(start_gimbalkit, serial_twin, tmp_path):
    port = serial_twin("bridge", "--rate", "200")
    out = tmp_path / "rec.csv"
    run = start_gimbalkit("record", "--source", f"serial:{port}", "--out", str(out), "--filter", "none")
    run.wait_for("samples,")  # the progress line: samples are arriving
    r = run.ctrl_c()
    assert r.code == 130, r.err
    assert "Traceback" not in r.err, r.err
    assert "(interrupted" in r.out
    n = int(r.out.split("recorded ")[1].split()[0])
    assert n >= 200
    assert len([ln for ln in out.read_text().splitlines() if ln and ln[0].isdigit()]) == n


def test_ctrl_c_in_replay_says_how_far_it_got_and_writes_nothing(start_gimbalkit, tmp_path):
    import numpy as np

    from gimbalkit.logs.csv_log import write_csv

    # A minute of a still sensor replayed at the log's own pace (--speed 1): the
    # interrupt lands while it runs, whatever the machine's load, once it said so.
    n, rate = 6000, 100.0
    log = tmp_path / "still.csv"
    write_csv(log, np.arange(n) / rate, np.zeros((n, 3)), np.tile([0.0, 0.0, 9.81], (n, 1)), rate=rate)
    est = tmp_path / "est.csv"
    run = start_gimbalkit("replay", str(log), "--speed", "1", "--no-progress", "--out", str(est))
    run.wait_for("replaying ")
    r = run.ctrl_c()
    assert r.code == 130, r.err
    assert "Traceback" not in r.err and "KeyboardInterrupt" not in r.err, r.err
    assert "interrupted after " in r.err and f"of {n} samples" in r.err and "nothing written" in r.err
    assert not est.exists()


def test_replay_speed_must_be_positive(gimbalkit, tmp_path):
    import numpy as np

    from gimbalkit.logs.csv_log import write_csv

    log = tmp_path / "still.csv"
    write_csv(log, np.arange(50) / 100.0, np.zeros((50, 3)), np.tile([0.0, 0.0, 9.81], (50, 1)), rate=100.0)
    r = gimbalkit("replay", str(log), "--speed", "0")
    assert r.code == 2 and "--speed 0: must be > 0" in r.err and "Traceback" not in r.err
