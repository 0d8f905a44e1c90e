"""The ``bridge:`` servo sink: joint angles -> SET_SERVOS -> the firmware's PWM pins."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gimbalkit.devices import open_sink
from gimbalkit.devices.bridge.servos import BridgeServo, BridgeServos
from gimbalkit.devices.sink import JointLimitError, JointLimits


def test_angles_map_linearly_onto_the_pulse_range_and_limits_come_first():
    s = BridgeServo(0, 1000, 2000, -math.pi / 2, math.pi / 2)
    assert s.pulse_for(0.0) == pytest.approx(1500.0)
    assert s.pulse_for(math.pi / 2) == pytest.approx(2000.0)
    assert s.angle_for(s.pulse_for(0.3)) == pytest.approx(0.3)
    reversed_ = BridgeServo(1, 1000, 2000, math.pi / 4, -math.pi / 4)
    assert reversed_.pulse_for(math.pi / 4) == pytest.approx(1000.0)

    class NoBoard:
        def set_servos(self, *a, **k):
            raise AssertionError("nothing may be sent")

    sink = BridgeServos(NoBoard(), [s, reversed_], limits=[JointLimits(-1.0, 1.0), JointLimits(-0.5, 0.5)])
    assert sink.pulses_for([0.0, 0.0]) == [1500, 1500]
    with pytest.raises(JointLimitError, match="tilt"):
        sink.write([0.0, 0.6])


@pytest.mark.parametrize(
    "uri, match",
    [
        ("bridge:?speed=3", "unknown parameter"),
        ("bridge:?min_us=1000,1100,1200", "1 or 2"),
        ("bridge:?park_us=2500", "park pulse"),
        ("bridge:?safe=limp", "safe"),
        ("bridge:?names=a,b,c", "two outputs"),
        ("bridge:", "needs the bridge board"),
        ("bridge:?timeout=soon", "timeout='soon' is not valid: expected a number"),
    ],
)
def test_bad_uris_name_what_is_wrong(uri, match):
    with pytest.raises(ValueError, match=match):
        open_sink(uri)


def _last_widths(sim, ch, n=4):
    return np.array([w for _, w in sim.pulses(ch)][-n:])


def test_sink_drives_the_firmware_pwm_over_the_imu_link(simulator, tapped_source, read_until):
    sim = simulator()
    src, _ = tapped_source(sim.port, info_timeout=30.0)
    sink = open_sink("bridge:?range_deg=180", source=src, names=("pan", "tilt")).open()
    sink.write([0.0, 0.3])
    expected = [1500, round(1500 + 0.3 / math.pi * 1000)]  # 1595 µs
    assert sink.pulses_us == expected
    read_until(src, sim, sim.sim_time + 0.2)  # > 4 PWM periods
    w0, w1 = _last_widths(sim, 0), _last_widths(sim, 1)
    assert len(w0) == 4 and np.all(np.abs(w0 - expected[0]) <= 0.25), w0
    assert len(w1) == 4 and np.all(np.abs(w1 - expected[1]) <= 0.25), w1
    with pytest.raises(JointLimitError):
        sink.write([0.0, 2.0])
    assert sink.pulses_us == expected  # nothing was sent
    sink.close()  # safe state: park
    read_until(src, sim, sim.sim_time + 0.2)
    w1 = _last_widths(sim, 1)
    assert np.all(np.abs(w1 - 1500) <= 0.25), w1
    assert src.request_status().servo_us == (1500, 1500)


def test_bridge_port_uri_opens_its_own_link(simulator):
    sim = simulator()
    sink = open_sink(f"bridge:{sim.port}?safe=off&timeout=5", names=("pan", "tilt"))
    with sink:
        sink.write([-0.5, 0.5])
        assert sink.pulses_us == [round(1500 - 0.5 / math.pi * 1000), round(1500 + 0.5 / math.pi * 1000)]
        assert np.allclose(sink.read(), [-0.5, 0.5])
    assert sink.pulses_us == [0, 0]  # safe=off: outputs off
