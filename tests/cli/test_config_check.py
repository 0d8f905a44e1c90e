"""``gimbalkit config check`` rejects what ``run`` would, all at once, in the user's units."""

from __future__ import annotations

from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "rig.toml"
SOURCE = 'uri = "serial:/dev/ttyUSB0?baud=1000000"'
SERVOS = 'uri = "dynamixel:/dev/ttyUSB1?ids=1,2&baud=1000000"'


def write(tmp_path, *replacements) -> Path:
    text = EXAMPLE.read_text()
    for old, new in replacements:
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "rig.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "replacement, expected",
    [
        ((SERVOS, 'uri = "pca9685:1@0x40?channels=0,1&rnage_deg=180"'), "unknown parameter 'rnage_deg'"),
        (
            (SERVOS, 'uri = "pca9685:1@0x40?channels=0,1&min_us=2000&max_us=1000"'),
            "need 0 < min_pulse_us < max_pulse_us",
        ),
        ((SOURCE, 'uri = "i2c:1/mpu9250@0x99"'), "address 0x99 is not one the chip answers at"),
        (
            (SERVOS, 'uri = "pca9685:1@0x40?channels=0,1&range_deg=180"'),
            "its limits need servo travel -170.0..170.0°, the servo spans only -90.0..90.0°",
        ),
        ((SOURCE, 'uri = "serial:/dev/ttyUSB0?rate=abc"'), "rate='abc' is not valid: expected an integer"),
    ],
)
def test_config_check_rejects_what_run_rejects(tmp_path, gimbalkit, replacement, expected):
    cfg = write(tmp_path, replacement)
    r = gimbalkit("config", "check", str(cfg))
    assert r.code == 2, r.out + r.err
    assert expected in r.err
    assert "OK" not in r.out and "Traceback" not in r.err
    run = gimbalkit("run", "--config", str(cfg), "--duration", "1")
    assert run.code == 2 and expected in run.err and "Traceback" not in run.err


def test_every_problem_is_reported_at_once_with_its_dotted_key(tmp_path, gimbalkit):
    cfg = write(
        tmp_path,
        (SERVOS, 'uri = "pca9685:1@0x40?channels=0,1&rnage_deg=180"'),
        ("max_rate_dps = 180.0", "max_rate_dps = -5.0"),
        ("min_deg = -80.0", "min_deg = 'low'"),
        ('heading = "follow"', 'heading = "sideways"'),
        ("[loop]", "[loop]\nrate = 200"),
    )
    r = gimbalkit("config", "check", str(cfg))
    assert r.code == 2
    assert "5 problems" in r.err
    for key in (
        "servos.uri",
        "trajectory.max_rate_dps",
        "kinematics.tilt.min_deg",
        "mode.heading",
        "loop.rate",
    ):
        assert key in r.err, key


def test_a_valid_config_echoes_degrees_as_written(tmp_path, gimbalkit):
    cfg = write(tmp_path, ("elevation_deg = 0.0", "elevation_deg = 30.0"))
    r = gimbalkit("config", "check", str(cfg))
    assert r.code == 0, r.err
    assert f"{cfg}: OK" in r.out
    assert "elevation_deg = 30.0" in r.out and "min_deg = -170.0" in r.out
    assert "0.5235" not in r.out and "2.967" not in r.out  # no radians
