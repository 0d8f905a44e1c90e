"""The Rig: source, filter, sink and recorder opened in order, servos left safe on every exit."""

from __future__ import annotations

import pytest

from gimbalkit.config import parse_config
from gimbalkit.control.rig import Rig

gimbalsim_smbus = pytest.importorskip("gimbalsim.smbus")


def _cfg(tmp_path=None):
    data = {
        "source": {"uri": "i2c:1/mpu6050@0x68?rate=100"},
        "servos": {"uri": "pca9685:1@0x40?channels=0,1&park_us=1500"},
        "kinematics": {"pan": {"min_deg": -60, "max_deg": 60}, "tilt": {"min_deg": -45, "max_deg": 45}},
    }
    if tmp_path is not None:
        data["log"] = {"path": str(tmp_path / "rig.mcap")}
    return parse_config(data)


def test_devices_open_in_order_and_ctrl_c_leaves_the_servos_parked(tmp_path):
    chip = gimbalsim_smbus.PCA9685Model()
    bus = gimbalsim_smbus.FakeSMBus(devices=[gimbalsim_smbus.MPU6050Model(), chip])
    rig = Rig.from_config(_cfg(tmp_path), bus=bus)
    with pytest.raises(KeyboardInterrupt):
        with rig:
            assert rig.source.info.chip == "MPU-6050" and rig.filter is not None
            assert rig.recorder is not None and rig.sink.limits[0].upper == pytest.approx(1.0472, abs=1e-4)
            rig.sink.write([0.5, 0.2])
            assert chip.pulse_us(0) != pytest.approx(1500, abs=5)
            raise KeyboardInterrupt
    assert chip.pulse_us(0) == pytest.approx(1500, abs=5)  # parked: the safe state
    assert rig.source is rig.sink is rig.recorder is None and rig.close_errors == []
    assert (tmp_path / "rig.mcap").stat().st_size > 0


def test_a_sink_that_fails_to_open_releases_the_source():
    bus = gimbalsim_smbus.FakeSMBus(devices=[gimbalsim_smbus.MPU6050Model()])  # no PCA9685
    rig = Rig.from_config(_cfg(), bus=bus)
    with pytest.raises(OSError):
        rig.open()
    assert rig.source is None and rig.sink is None
    with pytest.raises(RuntimeError, match="before open"):
        rig.loop()


def test_a_sink_that_answers_late_is_opened_after_backing_off():
    # A servo board that boots (or a twin's process that is off the CPU) after the first
    # attempt: the retries wait 50, 100, 200 ms between attempts instead of giving up
    # within a few ms. The pauses go through the rig's sleep, recorded here, not taken.
    bus = gimbalsim_smbus.FakeSMBus(devices=[gimbalsim_smbus.MPU6050Model()])  # PCA9685 not up yet
    pauses = []

    def sleep(seconds):
        pauses.append(seconds)
        if len(pauses) == 2:
            bus.attach(gimbalsim_smbus.PCA9685Model())  # up during the second pause

    rig = Rig.from_config(_cfg(), bus=bus, sink_open_attempts=5, sleep=sleep)
    with rig:
        assert rig.sink is not None
    assert pauses == pytest.approx([0.05, 0.1])
