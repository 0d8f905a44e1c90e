"""LSM6DSOX + LIS3MDL drivers against their fakes.

Datasheet numbers checked: WHO_AM_I 0x6C / 0x3D; BDU (CTRL3_C bit 6); accel range codes
out of order (0 ±2 g, 2 ±4 g, 3 ±8 g, 1 ±16 g) with 0.061/0.122/0.244/0.488 mg/LSB; gyro
8.75 m°/s/LSB at ±250 °/s; ODR code 4 = 104 Hz; LIS3MDL 6842/3421/2281/1711 LSB/gauss.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from gimbalkit.devices.i2c.device import AxisMap, I2CBusError, WhoAmIError
from gimbalkit.devices.i2c.lis3mdl import LIS3MDL
from gimbalkit.devices.i2c.lsm6dsox import LSM6DSOX
from gimbalsim.smbus import LIS3MDLModel, LSM6DSOXModel, still

G = 9.80665
DEG = math.pi / 180


def lsm_with_mag(bus, truth=None, **kw):
    lsm = bus.attach(LSM6DSOXModel(truth=truth))
    lis = bus.attach(LIS3MDLModel(truth=truth))
    drv = LSM6DSOX(bus, sleep=bus.clock.sleep, magnetometer=LIS3MDL(bus, **kw.pop("mag", {})), **kw)
    drv.begin()
    return drv, lsm, lis


def test_init_sets_bdu_and_rates(bus):
    drv, lsm, lis = lsm_with_mag(bus, accel_range_g=4, gyro_range_dps=500, rate_hz=100)
    w = lsm.written()
    assert w[0] == (0x12, 0x01)  # SW_RESET
    assert (0x12, 0x44) in w  # BDU | IF_INC
    assert (0x10, (4 << 4) | (2 << 2)) in w  # 104 Hz, ±4 g = code 2
    assert (0x11, (4 << 4) | (1 << 2)) in w  # 104 Hz, ±500 °/s
    assert drv.rate_hz == 104.0 and drv.chip == "LSM6DSOX+LIS3MDL"
    lw = lis.written()
    assert lw[0] == (0x21, 0x04) and (0x24, 0x40) in lw and lw[-1] == (0x22, 0x00)
    assert lis.mem[0x24] & 0x40  # LIS3MDL BDU as well


@pytest.mark.parametrize("range_g,code,mg", [(2, 0, 0.061), (4, 2, 0.122), (8, 3, 0.244), (16, 1, 0.488)])
def test_accel_range_codes_are_out_of_order(bus, range_g, code, mg, next_sample):
    truth = still(acc=(G, 0.0, -G))
    drv, lsm, _ = lsm_with_mag(bus, truth, accel_range_g=range_g)
    assert (lsm.mem[0x10] >> 2) & 3 == code
    s = next_sample(bus, drv)
    ax = int.from_bytes(bytes(bus.read_i2c_block_data(0x6A, 0x28, 2)), "little", signed=True)
    assert ax == round(1000 / mg)
    assert np.allclose(s.acc, [G, 0, -G], atol=mg * 1e-3 * G)


def test_gyro_and_temperature_scale(bus, next_sample):
    truth = still(gyr=(100 * DEG, -20 * DEG, 1.0))
    drv, _, _ = lsm_with_mag(bus, truth, gyro_range_dps=250)
    s = next_sample(bus, drv)
    gx = int.from_bytes(bytes(bus.read_i2c_block_data(0x6A, 0x22, 2)), "little", signed=True)
    assert gx == round(100 / 8.75e-3)
    assert np.allclose(s.gyr, [100 * DEG, -20 * DEG, 1.0], atol=8.75e-3 * DEG)
    assert s.temp == pytest.approx(25.0)


@pytest.mark.parametrize("gauss,lsb", [(4, 6842), (8, 3421), (12, 2281), (16, 1711)])
def test_lis3mdl_scale(bus, gauss, lsb, next_sample):
    field = np.array([30.0, -20.0, -45.0])
    drv, lis, _ = None, None, None
    drv, _, lis = lsm_with_mag(bus, still(mag=field), mag={"range_gauss": gauss})
    assert (lis.mem[0x21] >> 5) & 3 == [4, 8, 12, 16].index(gauss)
    s = next_sample(bus, drv, dt=0.05)
    mx = int.from_bytes(bytes(bus.read_i2c_block_data(0x1C, 0x28 | 0x80, 2)), "little", signed=True)
    assert mx == round(30.0 / 100 * lsb)
    assert np.allclose(s.mag, field, atol=100 / lsb)


def test_lis3mdl_multibyte_reads_set_the_auto_increment_bit(bus, next_sample):
    drv, _, lis = lsm_with_mag(bus, still(mag=(30.0, -20.0, -45.0)))
    next_sample(bus, drv, dt=0.05)
    multi = [x for x in bus.transfers(0x1C, "read") if len(x.data) > 1]
    assert multi and all(x.register & 0x80 for x in multi)
    # The strict model: without the MSb every byte comes from the same register.
    same = bus.read_i2c_block_data(0x1C, 0x28, 6)
    assert len(set(same)) == 1


def test_lis3mdl_axis_map_for_rotated_mounting(bus, next_sample):
    # A board whose LIS3MDL is turned 90° about z: its x is the IMU's y, its y the IMU's -x.
    field = np.array([30.0, -20.0, -45.0])
    bus.attach(LSM6DSOXModel(truth=still(mag=field)))
    bus.attach(LIS3MDLModel(truth=still(mag=field), axes_from_sensor=((1, 1.0), (0, -1.0), (2, 1.0))))
    mag = LIS3MDL(bus, axes=AxisMap("-y +x +z"))
    drv = LSM6DSOX(bus, sleep=bus.clock.sleep, magnetometer=mag).begin()
    s = next_sample(bus, drv, dt=0.05)
    assert np.allclose(s.mag, field, atol=0.02)


def test_bdu_freezes_a_half_read_output_in_the_fake(bus):
    lsm = bus.attach(LSM6DSOXModel(truth=lambda t: ((t, 0, 0), (0, 0, 9.8), (0, 0, 0))))
    bus.write_byte_data(0x6A, 0x12, 0x44)
    bus.write_byte_data(0x6A, 0x11, 0x4C)  # 104 Hz, ±2000 °/s
    bus.clock.sleep(1.0)
    lo = bus.read_byte_data(0x6A, 0x22)  # low byte only
    bus.clock.sleep(1.0)
    hi = bus.read_byte_data(0x6A, 0x23)  # still the same sample
    assert (hi << 8 | lo) == round(1.0 / (70e-3 * DEG))
    assert lsm.violations == []


def test_wrong_who_am_i_names_each_part(bus):
    bus.attach(LSM6DSOXModel())
    bus.attach(LIS3MDLModel(address=0x1C))
    with pytest.raises(
        WhoAmIError, match=r"LIS3MDL: identity register 0x0F at address 0x6A reads 0x6C, expected 0x3D"
    ):
        LSM6DSOX(bus, sleep=bus.clock.sleep, magnetometer=LIS3MDL(bus, 0x6A)).begin()
    with pytest.raises(I2CBusError, match=r"LSM6DSOX\+LIS3MDL at 0x1E: bring-up failed .*no ACK"):
        LSM6DSOX(bus, sleep=bus.clock.sleep, magnetometer=LIS3MDL(bus, 0x1E)).begin()
    with pytest.raises(
        WhoAmIError,
        match=r"LSM6DSOX: identity register 0x0F at address 0x1C reads 0x3D, expected 0x6C "
        r"\(0x3D is the ID of LIS3MDL\)",
    ):
        LSM6DSOX(bus, 0x1C, sleep=bus.clock.sleep).begin()


def test_settings_validation():
    with pytest.raises(ValueError, match="LSM6DSOX accel range"):
        LSM6DSOX(None, accel_range_g=6)
    with pytest.raises(ValueError, match="LIS3MDL range"):
        LIS3MDL(None, range_gauss=5)
