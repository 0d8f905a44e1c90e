"""``gimbalkit record`` never records silently: bad durations, clamped rates, existing files."""

from __future__ import annotations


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
