"""``gimbalkit record`` never records silently: bad durations, clamped rates, existing files."""

from __future__ import annotations

import pytest


def test_duration_must_be_positive(gimbalkit, tmp_path):
    for d in ("0", "-1"):
        r = gimbalkit(
            "record", "--source", "serial:/dev/null", "--out", str(tmp_path / "a.mcap"), "--duration", d
        )
        assert r.code == 2 and f"--duration {d}: must be > 0 s" in r.err and "Traceback" not in r.err
        assert not (tmp_path / "a.mcap").exists()


def test_a_clamped_rate_is_announced(gimbalkit, serial_twin, tmp_path):
    port = serial_twin("bridge")
    out = tmp_path / "a.csv"
    r = gimbalkit("record", "--source", f"serial:{port}?rate=5000", "--out", str(out), "--duration", "0.5")
    assert r.code == 0, r.err
    assert "asked for rate=5000 Hz, the device runs at 1000 Hz" in r.err
    assert "recorded" in r.out and out.exists()


def test_an_existing_file_is_kept_without_force(gimbalkit, serial_twin, tmp_path):
    out = tmp_path / "a.csv"
    out.write_text("precious\n")
    r = gimbalkit("record", "--source", "serial:/dev/null", "--out", str(out), "--duration", "1")
    assert r.code == 2 and "the file exists; add --force to overwrite it" in r.err
    assert out.read_text() == "precious\n"
    port = serial_twin("bridge", "--rate", "200")
    r = gimbalkit("record", "--source", f"serial:{port}", "--out", str(out), "--duration", "0.5", "--force")
    assert r.code == 0, r.err
    assert out.read_text() != "precious\n"


def test_run_log_is_kept_without_force(gimbalkit, tmp_path):
    log = tmp_path / "run.mcap"
    log.write_bytes(b"precious")
    cfg = tmp_path / "rig.toml"
    cfg.write_text(
        '[source]\nuri = "serial:/dev/ttyNOSUCH9"\n[servos]\nuri = "dynamixel:/dev/ttyNOSUCH8?ids=1,2"\n'
    )
    r = gimbalkit("run", "--config", str(cfg), "--log", str(log))
    assert r.code == 2 and "--log" in r.err and "add --force" in r.err
    assert log.read_bytes() == b"precious"


def test_csv_is_streamed_with_the_sensor_range_and_mcap_carries_it(gimbalkit, serial_twin, tmp_path):
    import numpy as np

    from gimbalkit.logs.csv_log import read_csv
    from gimbalkit.logs.mcap_log import load_mcap

    port = serial_twin("bridge", "--rate", "200")
    gyr_range = np.deg2rad(32768 / 16.4)  # the twin's MPU-6050 at ±2000 °/s, from its INFO
    out = tmp_path / "a.csv"
    r = gimbalkit("record", "--source", f"serial:{port}", "--out", str(out), "--duration", "0.5", "--fsync")
    assert r.code == 0, r.err
    text = out.read_text()
    assert "# t_start_s=" in text and "# gyr_range=" in text and "# acc_range=" in text
    rec = read_csv(out)
    n = int(r.out.split("recorded ")[1].split()[0])
    assert len(rec.t) == n > 0 and rec.t[0] == 0.0  # seconds from the first sample
    assert float(text.split("# gyr_range=")[1].split()[0]) == pytest.approx(gyr_range)
    out = tmp_path / "a.mcap"
    r = gimbalkit("record", "--source", f"serial:{port}", "--out", str(out), "--duration", "0.5")
    assert r.code == 0, r.err
    meta = load_mcap(out).metadata
    assert float(meta["gyr_range"]) == pytest.approx(gyr_range)
    assert float(meta["acc_range"]) == pytest.approx(8 * 9.80665)


def test_rotation_options_are_checked(gimbalkit, tmp_path):
    r = gimbalkit(
        "record", "--source", "serial:/dev/null", "--out", str(tmp_path / "a.csv"), "--rotate-mb", "5"
    )
    assert r.code == 2 and "rotation applies to MCAP logs only" in r.err and "Traceback" not in r.err
    r = gimbalkit(
        "record", "--source", "serial:/dev/null", "--out", str(tmp_path / "a.mcap"), "--rotate-s", "0"
    )
    assert r.code == 2 and "--rotate-s 0: must be > 0" in r.err
    assert not (tmp_path / "a.mcap").exists()
