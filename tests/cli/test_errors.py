"""Every failure a new user meets prints what, where and the fix; no traceback; exit 2 or 1."""

from __future__ import annotations

from pathlib import Path

from gimbalkit.commands.failure import describe

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "rig.toml"


def no_traceback(r) -> None:
    assert "Traceback" not in r.err, r.err
    assert len(r.err.strip().splitlines()) <= 3, r.err


def config_with(tmp_path, source=None, servos=None) -> Path:
    text = EXAMPLE.read_text()
    if source:
        text = text.replace('uri = "serial:/dev/ttyUSB0?baud=1000000"', f'uri = "{source}"')
    if servos:
        text = text.replace('uri = "dynamixel:/dev/ttyUSB1?ids=1,2&baud=1000000"', f'uri = "{servos}"')
    path = tmp_path / "rig.toml"
    path.write_text(text)
    return path


def test_run_without_the_i2c_bus_names_it_and_the_fix(tmp_path, gimbalkit):
    cfg = config_with(tmp_path, source="i2c:97/mpu6050@0x68")
    r = gimbalkit("run", "--config", str(cfg), "--duration", "1")
    assert r.code == 1
    no_traceback(r)
    assert "gimbalkit run: cannot open /dev/i2c-97" in r.err
    assert "modprobe i2c-dev" in r.err


def test_run_with_a_serial_port_that_cannot_be_opened(tmp_path, gimbalkit):
    cfg = config_with(tmp_path, source="serial:/dev/ttyNOSUCH9?baud=1000000")
    r = gimbalkit("run", "--config", str(cfg), "--duration", "1")
    assert r.code == 1
    no_traceback(r)
    assert "/dev/ttyNOSUCH9" in r.err and "fix: check the cable and the port name" in r.err


def test_debug_shows_the_traceback(tmp_path, gimbalkit):
    cfg = config_with(tmp_path, source="serial:/dev/ttyNOSUCH9?baud=1000000")
    r = gimbalkit("--debug", "run", "--config", str(cfg), "--duration", "1")
    assert r.code == 1
    assert "Traceback" in r.err and "/dev/ttyNOSUCH9" in r.err
    r = gimbalkit("run", "--config", str(cfg), "--duration", "1", "--debug")
    assert "Traceback" in r.err


def test_replay_of_a_log_that_does_not_exist(tmp_path, gimbalkit):
    r = gimbalkit("replay", str(tmp_path / "nothere.mcap"))
    assert r.code == 2
    no_traceback(r)
    assert "nothere.mcap: no such file" in r.err


def test_record_into_a_folder_that_does_not_exist(tmp_path, gimbalkit):
    r = gimbalkit("record", "--source", "serial:/dev/ttyNOSUCH9", "--out", str(tmp_path / "no" / "x.mcap"))
    assert r.code == 2
    no_traceback(r)
    assert f"the folder {tmp_path / 'no'} does not exist" in r.err


def test_a_bad_uri_value_names_the_key(gimbalkit):
    r = gimbalkit("record", "--source", "serial:/dev/null?rate=abc", "--out", "x.mcap", "--duration", "1")
    assert r.code == 2
    no_traceback(r)
    assert "rate='abc'" in r.err and "expected an integer" in r.err
    assert "could not convert" not in r.err


def test_a_witmotion_stream_on_a_serial_uri_says_which_protocol_it_is(serial_twin, tmp_path, gimbalkit):
    port = serial_twin("wit")
    out = tmp_path / "a.mcap"
    r = gimbalkit("record", "--source", f"serial:{port}?info_timeout=0.5", "--out", str(out))
    assert r.code == 1
    no_traceback(r)
    assert "no valid sample" in r.err and "WitMotion 0x55 packets" in r.err
    assert f"use wit:{port}" in r.err
    assert not out.exists()


def test_a_bridge_stream_on_a_wit_uri_is_not_recorded_silently(serial_twin, tmp_path, gimbalkit):
    port = serial_twin("bridge")
    out = tmp_path / "b.csv"
    r = gimbalkit("record", "--source", f"wit:{port}", "--out", str(out), "--first-sample-timeout", "1")
    assert r.code == 1
    no_traceback(r)
    assert "no valid sample within 1 s" in r.err and "gimbalkit bridge frames" in r.err
    assert f"use serial:{port}" in r.err
    assert not out.exists()


def test_numpy_reprs_do_not_leak_into_messages(tmp_path, gimbalkit):
    log = tmp_path / "back.csv"
    log.write_text("# rate_hz=100\nt,gx,gy,gz,ax,ay,az\n1446.62,0,0,0,0,0,9.8\n1446.61,0,0,0,0,0,9.8\n")
    r = gimbalkit("replay", str(log))
    assert r.code == 2
    no_traceback(r)
    assert "t[1] = 1446.61 s does not follow t[0] = 1446.62 s" in r.err
    assert "np." not in r.err


def test_an_unexpected_exception_is_a_bug_and_keeps_its_traceback():
    assert describe(RuntimeError("bug")) is None
    assert describe(KeyError("bug")) is None


def test_run_on_a_witmotion_stream_with_a_serial_uri_says_use_wit(serial_twin, tmp_path, gimbalkit):
    port = serial_twin("wit")
    cfg = config_with(tmp_path, source=f"serial:{port}?info_timeout=0.5")
    r = gimbalkit("run", "--config", str(cfg), "--duration", "1")
    assert r.code == 1
    no_traceback(r)
    assert "no INFO frame" in r.err and "a WitMotion IMU needs wit:PORT" in r.err
