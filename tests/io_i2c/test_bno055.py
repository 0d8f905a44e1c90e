"""BNO055 driver against its fake: boot wait, modes, units, quaternion, calibration, offsets.

Datasheet numbers checked: CHIP_ID 0xA0, quaternion = int16 / 2¹⁴, accel 100 LSB per m/s²,
gyro 900 LSB per rad/s, mag 16 LSB per µT, CALIB_STAT two bits per subsystem, 22 offset
bytes at 0x55 in CONFIG mode only, boot ≤ 850 ms, 19 ms into / 7 ms out of CONFIG.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gimbalkit.devices.i2c.bno055 import BNO055, BNO055Offsets, CalibrationStatus
from gimbalkit.devices.i2c.device import I2CBusError, WhoAmIError
from gimbalsim.smbus import BNO055Model, MPU6050Model, still

Q = np.array([math.cos(0.3), math.sin(0.3) * 0.6, 0.0, math.sin(0.3) * 0.8])


def test_waits_for_boot_without_counting_boot_nacks(bus, drive):
    model = BNO055Model(boot_time_s=0.65)
    bno = drive(bus, model, BNO055)
    first_ack = next(x.t for x in bus.log if x.register == 0x00)
    assert 0.65 <= first_ack <= 0.85
    assert bno.bus_errors == 0 and model.violations == []
    assert model.resets == 1 and model.mode == 0x0C


def test_a_chip_that_never_boots_is_reported(bus):
    bus.attach(BNO055Model(boot_time_s=5.0))
    with pytest.raises(I2CBusError, match=r"BNO055 at 0x28: no answer within 850 ms"):
        BNO055(bus, sleep=bus.clock.sleep).begin()


def test_wrong_chip_id(bus):
    bus.attach(MPU6050Model(address=0x28))
    with pytest.raises(
        WhoAmIError, match=r"BNO055: identity register 0x00 at address 0x28 reads 0x00, expected 0xA0"
    ):
        BNO055(bus, sleep=bus.clock.sleep).begin()


def test_init_sequence_and_mode_switch_waits(bus, drive):
    model = BNO055Model()
    drive(bus, model, BNO055, mode="imu")
    w = model.written()
    assert w[0] == (0x3D, 0x00) and w[1] == (0x3F, 0x20)  # CONFIG, then reset
    assert (0x3E, 0x00) in w and (0x3B, 0x02) in w and w[-1] == (0x3D, 0x08)
    t_mode = [x.t for x in model.writes if x.reg == 0x3D]
    t_after = [x.t for x in bus.log if x.t > t_mode[0]][0]
    assert t_after - t_mode[0] >= 0.019  # into CONFIG
    assert model.violations == []


def test_fake_flags_settings_written_outside_config_and_during_switch(bus):
    model = bus.attach(BNO055Model(boot_time_s=0.0))
    bus.write_byte_data(0x28, 0x3D, 0x0C)
    bus.write_byte_data(0x28, 0x3B, 0x00)
    assert any("during an OPR_MODE switch" in v for v in model.violations)
    assert any("outside CONFIG mode" in v for v in model.violations)
    assert model.mem[0x3B] == 0x80  # ignored


def test_raw_amg_scales(bus, drive, next_sample):
    truth = still(gyr=(0.5, -1.0, 2.0), acc=(1.5, -2.5, 9.0), mag=(20.0, -5.0, -40.0))
    bno = drive(bus, BNO055Model(truth=truth), BNO055, mode="amg")
    s = next_sample(bus, bno)
    raw = bus.read_i2c_block_data(0x28, 0x08, 18)
    i16 = [int.from_bytes(bytes(raw[i : i + 2]), "little", signed=True) for i in range(0, 18, 2)]
    assert i16[0] == 150 and i16[3] == 20 * 16 and i16[6] == 450  # 100, 16, 900 LSB
    assert np.allclose(s.acc, [1.5, -2.5, 9.0], atol=0.01)
    assert np.allclose(s.gyr, [0.5, -1.0, 2.0], atol=1 / 900)
    assert np.allclose(s.mag, [20.0, -5.0, -40.0], atol=1 / 16)
    assert s.temp == 26.0 and bno.last_quaternion is None
    with pytest.raises(RuntimeError, match="no quaternion"):
        bno.read_quaternion()


def test_fusion_quaternion_is_raw_over_2_14_and_normalised(bus, drive, next_sample):
    bno = drive(bus, BNO055Model(truth=still(q=Q)), BNO055)
    s = next_sample(bus, bno)
    raw = bus.read_i2c_block_data(0x28, 0x20, 8)
    q_raw = np.array([int.from_bytes(bytes(raw[i : i + 2]), "little", signed=True) for i in range(0, 8, 2)])
    assert np.array_equal(q_raw, np.round(Q * 16384))
    unscaled = q_raw / 2**14
    assert abs(np.linalg.norm(unscaled) - 1) > 1e-6  # not unit as read
    q = bno.read_quaternion()
    assert np.linalg.norm(q) == pytest.approx(1, abs=1e-12)
    assert np.allclose(q, unscaled / np.linalg.norm(unscaled))
    assert np.allclose(bno.last_quaternion, q) and s.mag is not None


def test_fusion_of_a_flat_north_facing_sensor_is_identity(bus, drive, next_sample):
    bno = drive(bus, BNO055Model(), BNO055)
    next_sample(bus, bno)
    assert np.allclose(bno.last_quaternion, [1, 0, 0, 0], atol=1e-4)


def test_imu_mode_has_no_magnetometer(bus, drive, next_sample):
    bno = drive(bus, BNO055Model(), BNO055, mode="imu")
    s = next_sample(bus, bno)
    assert s.mag is None and "mag" not in bno.ranges


def test_calibration_status_bits(bus, drive, next_sample):
    assert CalibrationStatus.from_byte(0b11_10_01_00) == CalibrationStatus(3, 2, 1, 0)
    bno = drive(bus, BNO055Model(calibrate_after_s=1.0), BNO055)
    assert bno.calibration_status() == CalibrationStatus(0, 0, 0, 0)
    bus.clock.sleep(1.0)
    st = bno.calibration_status()
    assert st.complete() and bno.sys_status == 5  # fusion running


def test_save_and_restore_offsets(bus, drive):
    model = BNO055Model(calibrate_after_s=0.5)
    bno = drive(bus, model, BNO055)
    bus.clock.sleep(0.6)
    saved = bno.save_offsets()
    assert saved.to_bytes() == model.learned_offsets and len(saved.to_bytes()) == 22
    assert model.mode == 0x0C and model.violations == []  # back in NDOF
    assert BNO055Offsets.from_hex(saved.hex()) == saved

    # A fresh chip (offsets lost at power-off) gets them back during init, in CONFIG mode.
    bus2 = type(bus)()
    fresh = bus2.attach(BNO055Model(calibrate_after_s=100))
    BNO055(bus2, sleep=bus2.clock.sleep, offsets=saved.hex()).begin()
    assert bytes(fresh.offsets) == saved.to_bytes() and fresh.violations == []
    offset_writes = [w for w in fresh.writes if 0x55 <= w.reg <= 0x6A]
    assert len(offset_writes) == 22


def test_restore_offsets_at_runtime(bus, drive):
    model = BNO055Model(calibrate_after_s=100)
    bno = drive(bus, model, BNO055)
    offs = BNO055Offsets((1, -2, 3), (-40, 50, 60), (7, 8, -9), 1000, 650)
    bno.restore_offsets(offs)
    assert BNO055Offsets.from_bytes(bytes(model.offsets)) == offs
    assert model.mode == 0x0C and model.violations == []


def test_offsets_validation():
    with pytest.raises(ValueError, match="22 bytes"):
        BNO055Offsets.from_bytes(b"\x00" * 21)
    with pytest.raises(ValueError, match="not hex"):
        BNO055Offsets.from_hex("zz")
    with pytest.raises(ValueError, match="mode 'fast'"):
        BNO055(None, mode="fast")


def test_every_transfer_respects_the_32_byte_limit(bus, drive, next_sample):
    bno = drive(bus, BNO055Model(), BNO055)
    for _ in range(5):
        next_sample(bus, bno)
    bno.save_offsets()
    assert max(len(x.data) for x in bus.log) <= 32


def test_recovery_reinitialises_without_resetting_the_learnt_calibration(bus, drive, next_sample):
    from gimbalkit.devices.i2c.device import RetryPolicy

    model = BNO055Model(calibrate_after_s=0.5)
    bno = drive(bus, model, BNO055, retry=RetryPolicy(attempts=6, reinit_after=2))
    bus.clock.sleep(0.6)
    learnt = bytes(bno.save_offsets().to_bytes())
    bus.inject(5, count=2)
    s = next_sample(bus, bno)
    assert bno.reinits == 1 and model.resets == 1  # only the first init reset it
    assert bytes(model.offsets) == learnt and model.mode == 0x0C
    assert s.mag is not None and model.violations == []
