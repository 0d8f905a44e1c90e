"""rig.toml validation: every error names the dotted key, the value and what is allowed."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from gimbalkit.config import ConfigError, SafeState, load_config, parse_config, sink_spec

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "rig.toml"
BASE = {"source": {"uri": "serial:/dev/ttyUSB0"}, "servos": {"uri": "dynamixel:/dev/ttyUSB1?ids=1,2"}}


def with_(path: str, value):
    data = {k: dict(v) for k, v in BASE.items()}
    *tables, key = path.split(".")
    node = data
    for t in tables:
        node = node.setdefault(t, {})
    node[key] = value
    return data


def test_example_config_is_valid_and_in_radians():
    cfg = load_config(EXAMPLE)
    assert cfg.pan.upper == pytest.approx(math.radians(170))
    assert cfg.max_rate == pytest.approx(math.radians(180))
    assert cfg.mode == "stabilise" and cfg.mode_params["heading"] == "follow"
    rig = cfg.rig_model()
    assert rig.tilt_range.lower == pytest.approx(math.radians(-80))
    cfg.build_mode()
    cfg.build_trajectory()


@pytest.mark.parametrize(
    "path, value, words",
    [
        ("kinematics.pan.max_deg", "wide", ["kinematics.pan.max_deg", "'wide'", "number"]),
        ("kinematics.pan.direction", 2, ["kinematics.pan.direction", "1, -1"]),
        ("mode.name", "track", ["mode.name", "'track'", "stabilise, look-at, manual"]),
        ("mode.heading", "spin", ["mode.heading", "lock, follow"]),
        ("servos.safe_state", "off", ["servos.safe_state", "hold, torque-off"]),
        ("servos.uri", "can:/dev/x", ["servos.uri", "dynamixel, pca9685, bridge"]),
        ("servos.uri", "dynamixel:/dev/x?ids=1", ["ids", "2 comma-separated"]),
        ("servos.uri", "pca9685:one@0x40", ["BUS[@ADDR]"]),
        ("loop.rate_hz", 0, ["loop.rate_hz", "1.0..2000.0"]),
        ("kinematics.mount", [1, 0, 0], ["kinematics.mount", "4 finite numbers"]),
        ("kinematics.mount", [2, 0, 0, 0], ["kinematics.mount", "unit norm"]),
        ("kinematics.camera_forward", [0, 1, 0], ["camera_forward", "x-z plane"]),
        ("kinematics.monut", [1, 0, 0, 0], ["kinematics.monut", "allowed in [kinematics]", "mount"]),
        ("filter.name", "kalman", ["filter.name", "robust"]),
        ("source.stale_timeout_s", -1, ["source.stale_timeout_s", "> 0.0"]),
    ],
)
def test_errors_name_key_value_and_allowed(path, value, words):
    with pytest.raises(ConfigError) as exc:
        parse_config(with_(path, value), "rig.toml")
    msg = str(exc.value)
    assert msg.startswith("rig.toml: ")
    for w in words:
        assert w in msg


def test_missing_and_contradictory_keys():
    with pytest.raises(ConfigError, match="missing required key 'source.uri'"):
        parse_config({"servos": BASE["servos"]})
    with pytest.raises(ConfigError, match="min_deg = 10.0 must be below"):
        parse_config(with_("kinematics.pan", {"min_deg": 10, "max_deg": 0}))
    with pytest.raises(ConfigError, match="exactly one of mode.direction or mode.point"):
        parse_config(with_("mode", {"name": "look-at"}))


def test_file_errors(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        load_config(tmp_path / "nope.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text('[source]\nuri = "serial:/dev/x\n')
    with pytest.raises(ConfigError, match="not valid TOML.*line 2"):
        load_config(bad)


def test_sink_uri_parse():
    u = sink_spec("dynamixel:/dev/ttyUSB0?ids=3,4&baud=57600")
    assert (u.scheme, u.kwargs) == ("dynamixel", {"port": "/dev/ttyUSB0", "ids": (3, 4), "baud": 57600})
    assert sink_spec("bridge:").scheme == "bridge"


def test_config_holds_typed_specs_not_uri_text():
    cfg = parse_config(with_("servos.safe_state", "torque-off"))
    assert cfg.safe_state is SafeState.TORQUE_OFF
    assert (cfg.source.scheme, cfg.source.kwargs) == ("serial", {"port": "/dev/ttyUSB0"})
    assert cfg.sink.kwargs["ids"] == (1, 2)
    with pytest.raises(ConfigError, match=r"source.uri: .*parameter baud='fast'"):
        parse_config(with_("source.uri", "serial:/dev/ttyUSB0?baud=fast"))


def test_mapping_keys_in_the_servo_uri_are_rejected():
    with pytest.raises(ConfigError, match=r"directions must not be set.*\[kinematics.pan\]"):
        parse_config(with_("servos.uri", "dynamixel:/dev/x?ids=1,2&directions=1,-1"))


def test_dynamixel_sink_gets_the_rig_limits():
    from gimbalkit.control.rig import build_sink

    cfg = parse_config(
        with_("kinematics.pan", {"min_deg": -90, "max_deg": 120, "zero_offset_deg": 10, "direction": -1})
    )
    sink = build_sink(cfg)  # built, not opened
    lo, hi = sink.limits[0].lower, sink.limits[0].upper
    assert (math.degrees(lo), math.degrees(hi)) == pytest.approx((-110, 100))


def test_config_check_command(tmp_path):
    ok = subprocess.run(
        [sys.executable, "-m", "gimbalkit", "config", "check", str(EXAMPLE)], capture_output=True, text=True
    )
    assert ok.returncode == 0 and "OK" in ok.stdout
    bad = tmp_path / "rig.toml"
    bad.write_text(
        '[source]\nuri = "serial:/dev/x"\n[servos]\nuri = "dynamixel:/dev/y?ids=1,2"\n'
        '[mode]\nname = "track"\n'
    )
    r = subprocess.run(
        [sys.executable, "-m", "gimbalkit", "config", "check", str(bad)], capture_output=True, text=True
    )
    assert r.returncode == 2 and "mode.name = 'track'" in r.stderr
