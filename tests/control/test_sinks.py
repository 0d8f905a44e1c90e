"""Servo sinks built from rig configs: PCA9685 on a fake bus, the bridge's PWM over a pty."""

from __future__ import annotations

import math

import pytest

from gimbalkit.config import ConfigError, parse_config
from gimbalkit.control.rig import build_sink


def _cfg(servo_uri, source_uri="serial:/dev/null", **pan):
    pan = {"min_deg": -60, "max_deg": 60, **pan}
    return parse_config(
        {
            "source": {"uri": source_uri},
            "servos": {"uri": servo_uri},
            "kinematics": {"pan": pan, "tilt": {"min_deg": -45, "max_deg": 45}},
        }
    )


def test_pca9685_sink_from_config_on_a_fake_bus():
    from gimbalsim.smbus.bus import FakeSMBus
    from gimbalsim.smbus.pca9685 import PCA9685Model

    chip = PCA9685Model()
    bus = FakeSMBus(devices=[chip])
    sink = build_sink(
        _cfg(
            "pca9685:1@0x40?channels=0,1&min_us=1000&max_us=2000&range_deg=180",
            zero_offset_deg=10,
            direction=-1,
        ),
        bus=bus,
    )
    lo, hi = sink.limits[0].lower, sink.limits[0].upper
    assert (math.degrees(lo), math.degrees(hi)) == pytest.approx((-50, 70))  # -pan + 10°
    with sink:
        sink.write([math.radians(45), 0.0])  # +45° of servo travel on 180° over 1000 µs
        assert chip.pulse_us(0) == pytest.approx(1750, abs=5)
    assert chip.pulse_us(0) is None  # safe state without a park pulse: output off
    with pytest.raises(ConfigError, match="spans only"):
        build_sink(_cfg("pca9685:1@0x40?channels=0,1&range_deg=90"), bus=FakeSMBus(devices=[PCA9685Model()]))


def test_bridge_sink_sends_pulses_over_the_imu_link():
    from gimbalkit.devices.bridge.source import BridgeSource
    from gimbalsim.serial_imu import SerialIMUSimulator

    with SerialIMUSimulator(rate_hz=200) as sim, BridgeSource(sim.port) as src:
        sink = build_sink(_cfg("bridge:", f"serial:{sim.port}"), source=src)
        sink.open()
        try:
            sink.write([0.0, math.radians(45)])
            for _ in range(50):
                src.read(timeout=0.01)
                if sim.servo_us[1]:
                    break
            assert sim.servo_us[0] == pytest.approx(1500, abs=2)
            assert sim.servo_us[1] == pytest.approx(1750, abs=2)
        finally:
            sink.close()
    with pytest.raises(ConfigError, match="bridge board"):
        build_sink(_cfg("bridge:"), source=None)
