"""One URI parser and one scheme registry for sources and sinks; factories take values."""

from __future__ import annotations

import math

import pytest

from gimbalkit.devices import JointLimits, SafeState, build, open_sink, open_source, resolve, schemes
from gimbalkit.errors import ConfigError


def test_every_scheme_is_registered_with_its_role():
    assert schemes("source") == ["serial", "wit", "i2c", "log", "ros2"]
    assert schemes("sink") == ["dynamixel", "pca9685", "bridge"]


def test_query_values_become_typed_keywords():
    spec = resolve(
        "dynamixel:/dev/ttyUSB0?ids=1,2&baud=57600&limits_deg=-90:90,-45:45"
        "&safe=hold&profile_velocity_dps=90",
        "sink",
    )
    assert spec.kwargs["ids"] == (1, 2) and spec.kwargs["baud"] == 57600
    assert spec.kwargs["limits"][1] == pytest.approx((-math.pi / 4, math.pi / 4))
    assert spec.kwargs["safe"] is SafeState.HOLD
    assert spec.kwargs["profile_velocity"] == pytest.approx(math.pi / 2)
    src = resolve("serial:/dev/ttyUSB0?rate=200&reconnect=off")
    assert src.kwargs == {"port": "/dev/ttyUSB0", "rate_hz": 200, "reconnect": False}


@pytest.mark.parametrize(
    "uri, words",
    [
        ("serial:/dev/x?speed=3", ["unknown parameter 'speed'", "'serial:/dev/x?speed=3'", "baud"]),
        ("serial:/dev/x?rate=abc", ["rate='abc'", "expected an integer"]),
        ("wit:/dev/x?reconnect=maybe", ["reconnect='maybe'", "on/off"]),
        ("log:run.mcap?speed=-1", ["speed='-1'", "positive number or 'max'"]),
        ("pca9685:1?channels=0,x", ["channels='0,x'", "integer"]),
        ("dynamixel:/dev/x?ids=1&ids=2", ["'ids' is given twice"]),
        ("nope:/dev/x", ["unknown device scheme 'nope'", "serial"]),
    ],
)
def test_errors_name_the_key_and_the_uri(uri, words):
    with pytest.raises(ConfigError) as exc:
        resolve(uri)
    for w in words:
        assert w in str(exc.value)


def test_roles_are_kept_apart():
    with pytest.raises(ConfigError, match="'log' names a sample source, not a servo sink"):
        open_sink("log:run.mcap")
    with pytest.raises(ConfigError, match="'pca9685' names a servo sink, not a source"):
        open_source("pca9685:1?channels=0,1")


def test_factories_take_values_and_build_passes_only_what_a_scheme_uses():
    from gimbalkit.devices.dynamixel import dynamixel_joints

    lim = (JointLimits(-1.0, 1.0), JointLimits(-0.5, 0.5))
    joints = dynamixel_joints(port="/dev/null", ids=(1, 2), limits=lim, safe=SafeState.HOLD)
    assert joints.names == ("pan", "tilt") and joints.limits == lim and joints.safe == "hold"
    spec = resolve("dynamixel:/dev/null?ids=3,4&names=yaw,pitch", "sink")
    sink = build(spec, "sink", limits=lim, names=("pan", "tilt"), bus=object(), source=None)
    assert sink.names == ("yaw", "pitch")  # the URI wins over the defaults
    assert [j.servo_id for j in sink.joints] == [3, 4] and sink.limits == lim
    with pytest.raises(ConfigError, match="given both in the URI and as an argument"):
        open_sink("dynamixel:/dev/null?ids=1,2&names=a,b", names=("c", "d"))
