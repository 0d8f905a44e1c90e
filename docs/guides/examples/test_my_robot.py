"""Test your robot code against gimbalkit's simulated twins: no hardware, no conftest.

The fixtures come from gimbalsim's pytest plugin, installed with gimbalkit.
Run: ``pytest test_my_robot.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gimbalkit.devices import open_sink, open_source
from gimbalkit.errors import DeviceError
from gimbalsim.dynamixel_sim import ServoFaults


# ---- your code under test -----------------------------------------------------------
def turned_degrees(source, seconds: float) -> float:
    """How far the sensor turned about its z axis in ``seconds`` of samples."""
    angle, t_first, t_last = 0.0, None, None
    while True:
        for s in source.read(timeout=1.0):
            if t_last is not None:
                angle += s.gyr[2] * (s.t - t_last)
            t_first = s.t if t_first is None else t_first
            t_last = s.t
            if t_last - t_first >= seconds:
                return math.degrees(angle)


def park(sink) -> None:
    """Send both joints to zero."""
    sink.write([0.0, 0.0])


# ---- tests --------------------------------------------------------------------------
def test_ten_seconds_of_spin_in_a_fraction_of_a_second(serial_imu):
    # 30 °/s about z for 10 s, on simulated time: as fast as the source reads.
    twin = serial_imu(motion="spin", rate_hz=200, noise=False, fast_forward=True)
    with open_source(f"serial:{twin.port}", clock=twin.clock) as source:
        assert turned_degrees(source, 10.0) == pytest.approx(300.0, abs=1.0)


@pytest.mark.serial_imu(protocol="wit", rate_hz=100)
def test_a_witmotion_imu(serial_imu):
    twin = serial_imu()  # the marker chose the protocol and rate
    with open_source(f"wit:{twin.port}") as source:
        samples = []
        while len(samples) < 20:
            samples += source.read(timeout=1.0)
    acc = np.mean([s.acc for s in samples], axis=0)
    assert acc[2] == pytest.approx(9.81, abs=0.3)  # gravity on z, flat


def test_parking_the_pan_tilt(dynamixel_bus):
    bus = dynamixel_bus(ids=(1, 2), model="xl430")
    with open_sink(f"dynamixel:{bus.port}?ids=1,2&baud=1000000") as sink:
        park(sink)
        assert bus.servo(1).get("goal_position") == 2048  # the centre of one turn


def test_a_servo_that_does_not_answer_is_an_error(dynamixel_bus):
    bus = dynamixel_bus(ids=(1, 2), faults={2: ServoFaults(no_reply=-1)})
    with pytest.raises(DeviceError, match="servo 2"):
        with open_sink(f"dynamixel:{bus.port}?ids=1,2&baud=1000000"):
            pass


@pytest.mark.fake_smbus("mpu6050")
def test_an_i2c_imu_on_a_fake_bus(fake_smbus):
    bus = fake_smbus()  # an MPU-6050 at 0x68, flat and still
    uri = "i2c:1/mpu6050@0x68?rate=100"
    with open_source(uri, bus=bus, clock=bus.clock.now, sleep=bus.clock.sleep) as source:
        samples = []
        while len(samples) < 10:
            samples += source.read(timeout=0.1)
    assert np.linalg.norm(samples[-1].acc) == pytest.approx(9.81, abs=0.3)


def test_the_real_firmware(bridge_board):
    board = bridge_board(rate_hz=200)  # skipped, naming the packages, without simavr
    with open_source(f"serial:{board.port}") as source:
        assert len(source.read(timeout=2.0)) > 0
