"""MPU-6050, MPU-9250 (+AK8963) and ICM-20948 (+AK09916) drivers against their fakes.

Numbers checked come from the InvenSense register maps and datasheets: 16384/8192/4096/2048
LSB/g, 131/65.5/32.8/16.4 LSB/(°/s), temperature raw/340 + 36.53 (MPU-6050), the AK8963 ASA formula and
0.15 µT/LSB, the magnetometer axis maps, and the init sequences.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gimbalkit.devices.i2c.device import I2CBusError, RetryPolicy, WhoAmIError
from gimbalkit.devices.i2c.icm20948 import ICM20948
from gimbalkit.devices.i2c.mpu6050 import MPU6050
from gimbalkit.devices.i2c.mpu9250 import MPU9250
from gimbalsim.smbus import AK8963Model, ICM20948Model, MPU6050Model, MPU9250Model, spinning, still

DEG = math.pi / 180
G = 9.80665


# ---- MPU-6050 -----------------------------------------------------------------------------
def test_mpu6050_init_sequence_and_reset_wait(bus, drive):
    model = MPU6050Model()
    drive(bus, model, MPU6050, accel_range_g=8, gyro_range_dps=1000, rate_hz=100, dlpf=3)
    assert model.written() == [
        (0x6B, 0x80),
        (0x6B, 0x01),
        (0x1A, 0x03),
        (0x19, 9),
        (0x1B, 2 << 3),
        (0x1C, 2 << 3),
    ]
    t_reset, t_wake = model.writes[0].t, model.writes[1].t
    assert t_wake - t_reset >= 0.100  # 100 ms after DEVICE_RESET
    assert model.violations == []
    assert model.rate_hz() == 100.0  # 1 kHz / (1 + 9)


def test_mpu6050_fake_flags_a_client_that_skips_the_reset_wait(bus):
    model = bus.attach(MPU6050Model())
    bus.write_byte_data(0x68, 0x6B, 0x80)
    bus.write_byte_data(0x68, 0x6B, 0x01)  # too early: lost
    assert model.asleep and "100 ms after DEVICE_RESET" in model.violations[0]


@pytest.mark.parametrize("range_g,lsb", [(2, 16384), (4, 8192), (8, 4096), (16, 2048)])
def test_mpu6050_accel_scale(bus, range_g, lsb, drive, next_sample):
    model = MPU6050Model(truth=still(acc=(G, -0.5 * G, 0.25 * G)))
    mpu = drive(bus, model, MPU6050, accel_range_g=range_g)
    s = next_sample(bus, mpu)
    raw = bus.read_i2c_block_data(0x68, 0x3B, 6)
    ax = int.from_bytes(bytes(raw[0:2]), "big", signed=True)  # big-endian
    assert ax == lsb
    assert np.allclose(s.acc, [G, -0.5 * G, 0.25 * G], atol=G / lsb)
    assert mpu.ranges["acc"] == pytest.approx(range_g * G)


@pytest.mark.parametrize("range_dps,lsb", [(250, 131), (500, 65.5), (1000, 32.8), (2000, 16.4)])
def test_mpu6050_gyro_scale(bus, range_dps, lsb, drive, next_sample):
    model = MPU6050Model(truth=still(gyr=(100 * DEG, -50 * DEG, 10 * DEG)))
    mpu = drive(bus, model, MPU6050, gyro_range_dps=range_dps)
    s = next_sample(bus, mpu)
    gx = int.from_bytes(bytes(bus.read_i2c_block_data(0x68, 0x43, 2)), "big", signed=True)
    assert gx == round(100 * lsb)
    assert np.allclose(s.gyr, [100 * DEG, -50 * DEG, 10 * DEG], atol=DEG / lsb)


def test_mpu6050_temperature_formula(bus, drive, next_sample):
    model = MPU6050Model(temperature_c=30.0)
    mpu = drive(bus, model, MPU6050)
    s = next_sample(bus, mpu)
    raw = int.from_bytes(bytes(bus.read_i2c_block_data(0x68, 0x41, 2)), "big", signed=True)
    assert raw == round((30.0 - 36.53) * 340)
    assert s.temp == pytest.approx(raw / 340 + 36.53)
    assert s.temp == pytest.approx(30.0, abs=1 / 340)


def test_mpu6050_flat_and_still_reads_plus_g_on_z(bus, drive, next_sample):
    mpu = drive(bus, MPU6050Model(), MPU6050)
    s = next_sample(bus, mpu)
    assert np.allclose(s.acc, [0, 0, G], atol=1e-3) and np.allclose(s.gyr, 0)
    assert s.mag is None


def test_mpu6050_rejects_unsupported_settings(bus):
    with pytest.raises(ValueError, match=r"accel range \(g\): 3 is not supported; choose one of 2, 4, 8, 16"):
        MPU6050(bus, accel_range_g=3)
    with pytest.raises(ValueError, match="dlpf"):
        MPU6050(bus, dlpf=0)


def test_wrong_who_am_i_names_address_value_and_expected(bus):
    bus.attach(MPU9250Model(address=0x68))
    with pytest.raises(WhoAmIError) as info:
        MPU6050(bus, bus_label="1", sleep=bus.clock.sleep).begin()
    msg = str(info.value)
    assert "MPU-6050" in msg and "0x75" in msg and "address 0x68 on bus 1" in msg
    assert "reads 0x71, expected 0x68" in msg and "MPU-9250" in msg
    assert info.value.found == 0x71


def test_absent_address_gives_up_after_bounded_retries(bus):
    mpu = MPU6050(bus, address=0x69, sleep=bus.clock.sleep, retry=RetryPolicy(attempts=3))
    with pytest.raises(I2CBusError) as info:
        mpu.begin()
    assert info.value.errno == 121
    assert "0x69" in str(info.value) and "no ACK" in str(info.value)
    assert mpu.bus_errors == 3


@pytest.mark.parametrize("code", [121, 5, 110])
def test_transient_errors_are_retried_and_counted(bus, code, drive, next_sample):
    mpu = drive(bus, MPU6050Model(), MPU6050)
    bus.inject(code, count=2)
    s = next_sample(bus, mpu)
    assert np.allclose(s.acc, [0, 0, G], atol=1e-3)
    assert mpu.bus_errors == 2 and mpu.reinits == 0


def test_repeated_errors_recheck_who_am_i_and_rerun_init(bus, drive, next_sample):
    model = MPU6050Model()
    mpu = drive(bus, model, MPU6050, retry=RetryPolicy(attempts=6, reinit_after=3))
    n_writes = len(model.writes)
    model.reset_registers()  # a brown-out: the chip is asleep again
    bus.inject(5, count=3)
    s = next_sample(bus, mpu)
    assert mpu.bus_errors == 3 and mpu.reinits == 1
    assert model.written()[n_writes:] == model.written()[:n_writes]  # init sequence re-run
    reads_of_who_am_i = [x for x in bus.log if x.op == "read" and x.register == 0x75]
    assert len(reads_of_who_am_i) == 2
    assert np.allclose(s.acc, [0, 0, G], atol=1e-3)  # awake again, real data


def test_a_half_finished_recovery_is_finished_before_data_is_trusted(bus, drive, next_sample):
    model = MPU6050Model()
    mpu = drive(bus, model, MPU6050, retry=RetryPolicy(attempts=6, reinit_after=2))
    bus.inject(110, count=2)  # two failed reads: recovery is due
    bus.inject(110, count=1, skip=2)  # recovery: WHO_AM_I ok, reset ok, wake fails
    s = next_sample(bus, mpu)
    assert mpu.bus_errors == 3 and mpu.reinits == 1
    assert not model.asleep
    assert np.allclose(s.acc, [0, 0, G], atol=1e-3)  # not the zeros of a chip left asleep


def test_recovery_that_finds_another_chip_raises(bus, drive, next_sample):
    mpu = drive(bus, MPU6050Model(), MPU6050, retry=RetryPolicy(attempts=6, reinit_after=2))
    bus.detach(0x68)
    bus.attach(MPU9250Model(address=0x68))
    bus.inject(110, count=2)
    with pytest.raises(WhoAmIError, match="reads 0x71"):
        next_sample(bus, mpu)


def test_non_retryable_errors_propagate(bus, drive, next_sample):
    mpu = drive(bus, MPU6050Model(), MPU6050)
    bus.inject(22, count=1)
    with pytest.raises(OSError) as info:
        next_sample(bus, mpu)
    assert info.value.errno == 22 and mpu.bus_errors == 0


# ---- MPU-9250 + AK8963 ------------------------------------------------------------------------
ASA = (176, 177, 165)


def test_mpu9250_bypass_and_ak8963_sequence(bus, drive):
    model = MPU9250Model(asa=ASA)
    drive(bus, model, MPU9250)
    mpu_writes = model.written()
    assert (0x6A, 0x00) in mpu_writes and mpu_writes[-1] == (0x37, 0x02)  # master off, bypass
    assert mpu_writes.index((0x6A, 0x00)) < mpu_writes.index((0x37, 0x02))
    ak = model.mag.writes
    assert [(w.reg, w.value) for w in ak] == [(0x0A, 0x00), (0x0A, 0x0F), (0x0A, 0x00), (0x0A, 0x16)]
    gaps = np.diff([w.t for w in ak])
    assert np.all(gaps >= 0.100 - 1e-9)  # ~100 ms between steps
    assert model.violations == [] and model.mag.violations == []


def test_ak8963_sensitivity_adjustment_formula(bus, drive):
    model = MPU9250Model(asa=ASA)
    mpu = drive(bus, model, MPU9250)
    assert mpu.asa == pytest.approx([(a - 128) / 256 + 1 for a in ASA])
    assert mpu.asa[0] == pytest.approx(1.1875)


def test_ak8963_axes_scale_and_adjustment_give_the_true_field(bus, drive, next_sample):
    field = np.array([12.0, -30.0, -40.0])
    model = MPU9250Model(truth=still(mag=field), asa=ASA)
    mpu = drive(bus, model, MPU9250)
    s = next_sample(bus, mpu, dt=0.05)
    # The registers hold the field in the AK8963's own axes: X = acc Y, Y = acc X, Z = -acc Z,
    # little-endian, counts = H / (0.15 µT · ASA factor).
    raw = bus.read_i2c_block_data(0x0C, 0x03, 6)
    hx, hy, hz = (int.from_bytes(bytes(raw[i : i + 2]), "little", signed=True) for i in (0, 2, 4))
    adj = [(a - 128) / 256 + 1 for a in ASA]
    assert hx == round(field[1] / 0.15 / adj[0])
    assert hy == round(field[0] / 0.15 / adj[1])
    assert hz == round(-field[2] / 0.15 / adj[2])
    assert np.allclose(s.mag, field, atol=0.15 * 1.2)


def test_ak8963_st2_must_be_read_to_release_new_data(bus):
    model = bus.attach(MPU9250Model(truth=spinning(1.0)))
    bus.write_byte_data(0x68, 0x6B, 0x01)
    bus.write_byte_data(0x68, 0x37, 0x02)
    bus.write_byte_data(0x0C, 0x0A, 0x16)
    bus.clock.sleep(0.02)
    first = bus.read_i2c_block_data(0x0C, 0x03, 6)  # data read, ST2 not read
    bus.clock.sleep(0.1)
    assert bus.read_i2c_block_data(0x0C, 0x03, 6) == first  # locked: stale
    assert bus.read_byte_data(0x0C, 0x02) & 0x02  # DOR: skipped samples
    bus.read_byte_data(0x0C, 0x09)  # ST2 releases
    bus.clock.sleep(0.02)
    assert bus.read_byte_data(0x0C, 0x02) & 0x01  # DRDY again
    assert bus.read_i2c_block_data(0x0C, 0x03, 6) != first
    assert model.mag.violations == []


def test_mpu9250_mag_follows_a_spinning_field(bus, drive, next_sample):
    model = MPU9250Model(truth=spinning(0.5))
    mpu = drive(bus, model, MPU9250)
    for _ in range(5):
        s = next_sample(bus, mpu, dt=0.1)
        truth = model.truth(s.t).mag
        # The sample is up to one 10 ms measurement old; 0.5 rad/s · 10 ms · 49 µT ≈ 0.25 µT.
        assert np.allclose(s.mag, truth, atol=0.6)
        assert s.temp == pytest.approx(25.0, abs=0.01)


def test_ak8963_overflow_is_counted_not_reported(bus, drive, next_sample):
    model = MPU9250Model(truth=still(mag=(0.0, 0.0, 6000.0)))
    mpu = drive(bus, model, MPU9250)
    s = next_sample(bus, mpu, dt=0.05)
    assert s.mag is None and mpu.mag_overflows == 1


def test_mpu6500_is_refused_with_a_hint(bus):
    bus.attach(MPU9250Model(who_am_i=0x70))
    with pytest.raises(
        WhoAmIError, match=r"reads 0x70, expected 0x71 or 0x73 \(0x70 is the ID of MPU-6500\)"
    ):
        MPU9250(bus, sleep=bus.clock.sleep).begin()


def test_missing_ak8963_names_the_magnetometer(bus, drive):
    model = MPU9250Model()
    model.mag.WIA_REGS = {0x00: 0x00}
    model.mag.reset_registers()
    with pytest.raises(WhoAmIError, match="AK8963.*address 0x0C.*reads 0x00, expected 0x48"):
        drive(bus, model, MPU9250)


def test_mpu9255_accepted(bus, drive, next_sample):
    mpu = drive(bus, MPU9250Model(who_am_i=0x73), MPU9250)
    assert next_sample(bus, mpu, dt=0.05).mag is not None


def test_fake_magnetometer_is_hidden_without_bypass(bus):
    bus.attach(MPU9250Model())
    with pytest.raises(OSError) as info:
        bus.read_byte_data(0x0C, 0x00)
    assert info.value.errno == 121


def test_ak8963_mode_change_without_power_down_is_a_violation(bus):
    ak = bus.attach(AK8963Model())
    bus.write_byte_data(0x0C, 0x0A, 0x16)
    bus.write_byte_data(0x0C, 0x0A, 0x0F)
    assert "without power-down" in ak.violations[0]


# ---- ICM-20948 + AK09916 ----------------------------------------------------------------------
def test_icm20948_banked_init_sequence(bus, drive):
    model = ICM20948Model()
    icm = drive(bus, model, ICM20948, accel_range_g=8, gyro_range_dps=2000, rate_hz=100)
    banked = [w for w in model.written_with_banks() if w[1] != 0x7F]  # without REG_BANK_SEL
    assert banked[0] == (0, 0x06, 0x80)  # reset in bank 0
    assert (0, 0x06, 0x01) in banked and (0, 0x07, 0x00) in banked
    assert (2, 0x00, 10) in banked  # GYRO_SMPLRT_DIV: 1100/(1+10) = 100 Hz
    assert (2, 0x01, (3 << 1) | 1) in banked  # ±2000 °/s, DLPF on
    assert (2, 0x10, 0) in banked and (2, 0x11, 10) in banked  # ACCEL_SMPLRT_DIV 1125/11
    assert (2, 0x14, (2 << 1) | 1) in banked  # ±8 g, DLPF on
    assert (0, 0x0F, 0x02) in banked  # bypass
    assert model.bank == 0  # left in the data bank
    assert icm.rate_hz == pytest.approx(100.0) and model.gyro_rate_hz() == pytest.approx(100.0)
    assert icm.accel_rate_hz == pytest.approx(1125 / 11)
    assert [(w.reg, w.value) for w in model.mag.writes] == [(0x32, 1), (0x31, 0), (0x31, 0x08)]
    assert model.violations == [] and model.mag.violations == []


def test_icm20948_scales_and_ak09916_axis_inversion(bus, drive, next_sample):
    field = np.array([15.0, 25.0, -42.0])
    truth = still(gyr=(0.5, -0.25, 1.0), acc=(2.0, -1.0, 9.0), mag=field)
    model = ICM20948Model(truth=truth)
    icm = drive(bus, model, ICM20948, accel_range_g=2, gyro_range_dps=250)
    s = next_sample(bus, icm, dt=0.05)
    bus.write_byte_data(0x69, 0x7F, 0x00)
    ax = int.from_bytes(bytes(bus.read_i2c_block_data(0x69, 0x2D, 2)), "big", signed=True)
    assert ax == round(2.0 / G * 16384)
    raw = bus.read_i2c_block_data(0x0C, 0x11, 6)
    hx, hy, hz = (int.from_bytes(bytes(raw[i : i + 2]), "little", signed=True) for i in (0, 2, 4))
    assert (hx, hy, hz) == (round(field[0] / 0.15), round(-field[1] / 0.15), round(-field[2] / 0.15))
    assert np.allclose(s.mag, field, atol=0.15)
    assert np.allclose(s.acc, [2.0, -1.0, 9.0], atol=G / 16384)
    assert np.allclose(s.gyr, [0.5, -0.25, 1.0], atol=DEG / 131)
    assert s.temp == pytest.approx(25.0, abs=0.01)


def test_icm20948_wrong_who_am_i(bus):
    bus.attach(MPU6050Model(address=0x69))
    with pytest.raises(WhoAmIError, match=r"ICM-20948.*0x69.*expected 0xEA"):
        ICM20948(bus, sleep=bus.clock.sleep).begin()


def test_icm20948_recovers_bank_after_a_chip_reset(bus, drive, next_sample):
    model = ICM20948Model()
    icm = drive(bus, model, ICM20948, retry=RetryPolicy(attempts=6, reinit_after=3))
    next_sample(bus, icm)
    model.reset_registers()  # brown-out: bank 0, asleep, defaults
    model.bank = 2  # and say the host thought otherwise
    bus.inject(121, count=3, address=0x69)
    s = next_sample(bus, icm)
    assert icm.reinits == 1 and np.allclose(s.acc, [0, 0, G], atol=1e-3)


def test_blank_fuse_rom_is_refused(bus, drive):
    with pytest.raises(Exception, match=r"AK8963 at 0x0C: fuse ROM reads \(255, 255, 255\)"):
        drive(bus, MPU9250Model(asa=(255, 255, 255)), MPU9250)
