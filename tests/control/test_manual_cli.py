"""``--manual`` on the command line and ``[manual]`` in rig.toml: settings and clear errors."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from gimbalkit.config import ConfigProblems, ManualSpec, manual_input, parse_config

BASE = {"source": {"uri": "serial:/dev/null"}, "servos": {"uri": "dynamixel:/dev/null?ids=1,2"}}


def _cli(*argv, stdin=subprocess.DEVNULL):
    return subprocess.run(
        [sys.executable, "-m", "gimbalkit", *argv], capture_output=True, text=True, timeout=120, stdin=stdin
    )


def test_manual_table_is_typed_in_si_units():
    cfg = parse_config(
        {
            **BASE,
            "manual": {
                "input": "gamepad:/dev/input/event4",
                "deadman_s": 0.4,
                "key_rate_dps": 10,
                "max_rate_dps": 90,
                "deadzone": 0.05,
                "expo": 0.5,
                "invert_tilt": True,
                "pan_axis": "ABS_RX",
                "tilt_axis": "ABS_RY",
                "buttons": {"BTN_START": "quit", "BTN_SOUTH": "hold"},
            },
        }
    )
    m = cfg.manual
    assert m.input == "gamepad:/dev/input/event4" and m.deadman == 0.4
    assert m.key_rate == pytest.approx(math.radians(10)) and m.max_rate == pytest.approx(math.radians(90))
    assert (m.deadzone, m.expo, m.invert_tilt, m.pan_axis, m.tilt_axis) == (
        0.05,
        0.5,
        True,
        "ABS_RX",
        "ABS_RY",
    )
    assert m.buttons == {"BTN_START": "quit", "BTN_SOUTH": "hold"}
    assert parse_config(BASE).manual == ManualSpec()


@pytest.mark.parametrize(
    "table, named",
    [
        ({"input": "joystick"}, "manual.input = 'joystick': expected keyboard, gamepad"),
        ({"deadman_s": 0}, "manual.deadman_s = 0"),
        ({"deadzone": 1.5}, "manual.deadzone = 1.5: allowed 0.0..0.9"),
        ({"expo": -1}, "manual.expo = -1"),
        ({"key_rate_dps": 100, "max_rate_dps": 50}, "must not exceed manual.max_rate_dps = 50"),
        ({"invert_tilt": "yes"}, "manual.invert_tilt = 'yes': expected true or false"),
        ({"pan_axis": "X"}, "manual.pan_axis = 'X': expected an evdev absolute-axis name"),
        ({"buttons": {"BTN_SOUTH": "fly"}}, "manual.buttons.BTN_SOUTH = 'fly': allowed: manual, hold"),
        ({"buttons": {"A": "park"}}, "manual.buttons.A = 'park': expected an evdev button name"),
        ({"speed": 3}, "unknown key 'manual.speed'"),
    ],
)
def test_bad_manual_settings_name_the_key(table, named):
    with pytest.raises(ConfigProblems) as info:
        parse_config({**BASE, "manual": table}, "rig.toml")
    assert named in str(info.value)


def test_manual_input_names():
    assert manual_input("keyboard") == ("keyboard", None)
    assert manual_input("gamepad") == ("gamepad", None)
    assert manual_input("gamepad:/dev/input/event2") == ("gamepad", "/dev/input/event2")
    for bad in ("keyboard:/dev/tty", "gamepad:", "mouse"):
        with pytest.raises(Exception, match="expected keyboard, gamepad or gamepad:/dev/input/eventN"):
            manual_input(bad)


def test_demo_refuses_a_bad_manual_input_before_starting_anything():
    r = _cli("demo", "--manual", "mouse", "--duration", "1")
    assert r.returncode == 2, r.stderr
    assert "--manual = 'mouse': expected keyboard, gamepad" in r.stderr and "Traceback" not in r.stderr


def test_demo_names_a_missing_gamepad_and_the_fix():
    r = _cli("demo", "--manual", "gamepad:/dev/input/event99", "--duration", "1")
    assert r.returncode == 1, r.stderr
    assert "/dev/input/event99: no such input device; plug the gamepad in" in r.stderr
    assert "Traceback" not in r.stderr


def test_demo_keyboard_needs_a_terminal():
    r = _cli("demo", "--manual", "keyboard", "--duration", "1")
    assert r.returncode == 1, r.stderr
    assert "standard input is not a terminal" in r.stderr and "Traceback" not in r.stderr


def test_run_refuses_a_bad_manual_input_before_touching_hardware(tmp_path):
    cfg = tmp_path / "rig.toml"
    cfg.write_text('[source]\nuri = "serial:/dev/null"\n[servos]\nuri = "dynamixel:/dev/null?ids=1,2"\n')
    r = _cli("run", "--config", str(cfg), "--manual", "gamepad:")
    assert r.returncode == 2 and "--manual = 'gamepad:'" in r.stderr, r.stderr
    cfg.write_text(cfg.read_text() + '[manual]\ninput = "trackball"\n')
    r = _cli("run", "--config", str(cfg))
    assert r.returncode == 2 and "manual.input = 'trackball'" in r.stderr, r.stderr
