"""I2CSource and the ``i2c:`` URIs: parsing, polling, counters, reconnects, lazy smbus2."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from gimbalkit.devices import open_source
from gimbalkit.devices.i2c.bno055 import BNO055
from gimbalkit.devices.i2c.icm20948 import ICM20948
from gimbalkit.devices.i2c.lsm6dsox import LSM6DSOX
from gimbalkit.devices.i2c.mpu6050 import MPU6050
from gimbalkit.devices.i2c.mpu9250 import MPU9250
from gimbalkit.devices.i2c.source import I2CSource
from gimbalsim.smbus import (
    BNO055Model,
    FakeSMBus,
    ICM20948Model,
    LIS3MDLModel,
    LSM6DSOXModel,
    MPU6050Model,
    MPU9250Model,
    spinning,
)

CASES = [
    ("i2c:1/mpu6050@0x68", [MPU6050Model], MPU6050, 0x68, False),
    ("i2c:1/mpu9250", [MPU9250Model], MPU9250, 0x68, True),
    ("i2c:1/icm20948@0x69", [ICM20948Model], ICM20948, 0x69, True),
    ("i2c:1/bno055", [BNO055Model], BNO055, 0x28, True),
    ("i2c:1/lsm6dsox+lis3mdl", [LSM6DSOXModel, LIS3MDLModel], LSM6DSOX, 0x6A, True),
]


def _source(uri, models, truth=None):
    bus = FakeSMBus()
    ms = [bus.attach(M(truth=truth)) for M in models]
    return bus, ms, open_source(uri, bus=bus, clock=bus.clock.now, sleep=bus.clock.sleep)


@pytest.mark.parametrize("uri,models,cls,address,has_mag", CASES)
def test_every_chip_streams_the_truth_through_its_uri(uri, models, cls, address, has_mag):
    truth = spinning(0.8)
    bus, ms, src = _source(uri, models, truth)
    with src:
        assert isinstance(src.driver, cls) and src.driver.address == address
        samples = [s for _ in range(50) for s in src.read()]
    assert len(samples) == 50 and src.counters.frames == 50
    assert src.counters.bus_errors == 0 and src.counters.dropped == 0
    assert src.info.chip == src.driver.chip and src.info.rate_hz > 0
    assert ("mag" in src.info.ranges) == has_mag
    ts = np.array([s.t for s in samples])
    assert np.allclose(np.diff(ts), 1 / src.info.rate_hz)
    for s in samples[10:]:
        assert np.allclose(s.gyr, [0, 0, 0.8], atol=2e-3)
        assert np.allclose(s.acc, [0, 0, 9.80665], atol=0.02)
        if has_mag:
            # magnetometers update at their own rate (≥ 80 Hz here): up to ~13 ms old
            assert np.allclose(s.mag, truth(s.t).mag, atol=1.0)
    assert max(len(x.data) for x in bus.log) <= 32
    assert all(m.violations == [] for m in ms)


def test_poll_rate_and_parameters_reach_the_driver():
    bus, _, src = _source("i2c:1/mpu6050?rate=100&gyro_range_dps=2000&accel_range_g=16", [MPU6050Model])
    with src:
        assert src.info.rate_hz == 100 and src.driver.rate_hz == 100
        assert src.driver.gyro_range_dps == 2000 and src.driver.accel_range_g == 16
        t0 = bus.clock.now()
        n = sum(len(src.read()) for _ in range(100))
        assert n == 100 and bus.clock.now() - t0 == pytest.approx(1.0, abs=0.011)


def test_bno055_uri_mode_and_device_orientation():
    bus, _, src = _source("i2c:1/bno055@0x29?mode=amg", [lambda truth: BNO055Model(0x29, truth)])
    with src:
        src.read()
        assert src.driver.mode == "amg" and src.device_orientation is None
    bus, _, src = _source("i2c:1/bno055", [BNO055Model])
    with src:
        src.read()
        assert np.allclose(src.device_orientation, [1, 0, 0, 0], atol=1e-3)


def test_read_with_timeout_returns_nothing_before_the_next_poll():
    bus, _, src = _source("i2c:1/mpu6050?rate=10", [MPU6050Model])
    with src:
        assert len(src.read()) == 1
        assert src.read(timeout=0) == []
        assert len(src.read(timeout=0.2)) == 1


def test_random_bus_errors_are_retried_counted_and_never_crash():
    bus, _, src = _source("i2c:1/mpu9250", [MPU9250Model])
    with src:
        bus.inject(5, probability=0.05, seed=1)
        bus.inject(121, probability=0.02)
        samples = [s for _ in range(300) for s in src.read()]
    assert src.counters.bus_errors > 10
    assert len(samples) + src.counters.dropped == 300 and len(samples) >= 280
    assert all(abs(s.acc[2] - 9.80665) < 0.01 for s in samples)  # never a reset chip's zeros


def test_exhausted_retries_drop_the_sample_and_go_on():
    bus, _, src = _source("i2c:1/mpu6050?retries=2", [MPU6050Model])
    with src:
        bus.inject(110, count=2)
        assert src.read() == []
        assert len(src.read()) == 1
    assert src.counters.dropped == 1 and src.counters.bus_errors == 2


def test_a_vanished_bus_is_reopened_and_the_device_reinitialised():
    buses = []

    def open_bus():
        bus = FakeSMBus(clock=clock)
        bus.attach(MPU6050Model())
        buses.append(bus)
        return bus

    from gimbalsim.smbus import VirtualClock

    clock = VirtualClock()
    src = I2CSource(
        lambda b: MPU6050(b, bus_label="9"),
        open_bus=open_bus,
        clock=clock.now,
        sleep=clock.sleep,
        reopen_after=2,
    )
    with src:
        assert len(src.read()) == 1
        buses[0].detach(0x68)  # adapter gone: every transfer NACKs
        assert src.read() == [] and src.read() == []
        assert src.counters.reconnects == 1 and len(buses) == 2 and buses[0].closed
        assert len(src.read()) == 1
    assert buses[1].closed


@pytest.mark.parametrize(
    "uri,message",
    [
        ("i2c:1", "expected i2c:BUS/CHIP"),
        ("i2c:1/mpu6000", "unknown chip 'mpu6000'; known: bno055, icm20948"),
        ("i2c:1/mpu6050@0xZZ", "address '0xZZ' is not a number"),
        ("i2c:1/mpu6050?gain=3", "unknown parameter 'gain'; known: accel_range_g, dlpf"),
        ("i2c:1/mpu6050?accel_range_g=x", "parameter accel_range_g='x' is not valid"),
        ("i2c:1/lsm6dsox+lis3mdl?mag_range_gauss=4&bogus=1", "unknown parameter 'bogus'"),
    ],
)
def test_bad_uris_say_what_is_wrong(uri, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        open_source(uri, bus=FakeSMBus())


def test_open_source_knows_the_i2c_scheme_without_touching_a_bus():
    src = open_source("i2c:/dev/i2c-7/icm20948@0x68?mag=0")
    assert isinstance(src, I2CSource) and src.driver is None  # bus opened only by open()


def test_modules_import_without_fcntl_and_say_so_when_a_real_bus_is_opened():
    code = (
        "import sys; sys.modules['fcntl'] = None\n"
        "import gimbalkit.devices.i2c.source as s, gimbalkit.devices.i2c.pca9685\n"
        "try:\n    s.open_smbus(1)\nexcept RuntimeError as e:\n    print('ERR', e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "ERR cannot open I2C bus 1: smbus2 needs Linux" in out.stdout


def test_models_driven_by_a_motion_trajectory():
    from gimbalsim.motion import Rest, Turn, scripted_motion
    from gimbalsim.smbus import from_trajectory

    traj = scripted_motion([Rest(0.2), Turn(axis=(1, 0, 0), angle=1.0, duration=1.0), Rest(0.3)], rate=400.0)
    truth = from_trajectory(traj)
    for uri, models in (("i2c:1/mpu9250?rate=100", [MPU9250Model]), ("i2c:1/bno055", [BNO055Model])):
        bus, _, src = _source(uri, models, truth)
        with src:
            samples = [s for _ in range(140) for s in src.read()]
        for s in samples[5:]:
            true = truth(s.t)
            assert np.allclose(s.gyr, true.gyr, atol=0.01)  # within a 2.5 ms truth step
            assert np.allclose(s.acc, true.acc, atol=0.05)
        if uri.endswith("bno055"):
            q, q_true = src.device_orientation, truth(samples[-1].t).q
            assert abs(np.dot(q, q_true)) == pytest.approx(1.0, abs=1e-6)


def test_a_late_poll_skips_missed_samples_instead_of_bursting():
    bus, _, src = _source("i2c:1/mpu6050?rate=100", [MPU6050Model])
    with src:
        src.read()
        bus.clock.sleep(0.5)  # the host stalled for 50 periods
        t0 = bus.clock.now()
        src.read()
        src.read()
        assert bus.clock.now() - t0 == pytest.approx(0.01, abs=1e-9)  # next one a period on
