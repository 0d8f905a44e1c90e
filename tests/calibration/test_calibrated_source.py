"""A calibration file applied by the source: the wrapper, ``[source] calibration`` in rig.toml,
the rig's log carrying the file, ``replay --calibration``, and the BNO055's own offsets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gimbalkit import calibration
from gimbalkit.calibration import AccelCalibration, CalibrationFile, GyroCalibration, MagCalibration
from gimbalkit.cli import main
from gimbalkit.config import load_config
from gimbalkit.control.rig import Rig
from gimbalkit.devices import Sample, open_source
from gimbalkit.devices.calibrated import METADATA_KEY, CalibratedSource, recorded_calibration
from gimbalkit.devices.i2c.bno055 import BNO055Offsets
from gimbalkit.errors import ConfigError
from gimbalkit.logs.mcap_log import McapRecorder, load_mcap
from gimbalsim import smbus as gsm

HARD = np.array([10.0, -5.0, 3.0])
SOFT = np.array([[1.1, 0.02, 0.0], [0.02, 0.9, 0.01], [0.0, 0.01, 1.0]])
OFFSETS = bytes(range(1, 23))


def _cal(**kw) -> CalibrationFile:
    return CalibrationFile(
        chip="MPU-6050",
        source="test",
        mag=MagCalibration(HARD, SOFT, 50.0, coverage=0.9, residual_pct=0.5, samples=500),
        accel=AccelCalibration(np.array([0.1, -0.2, 0.05]), np.diag([1.01, 0.99, 1.0])),
        gyro=GyroCalibration(np.array([0.01, -0.02, 0.005])),
        **kw,
    )


@pytest.fixture
def raw_log(tmp_path):
    rng = np.random.default_rng(1)
    n = 300
    path = tmp_path / "raw.mcap"
    gyr, acc, mag = (
        rng.normal(0, 0.1, (n, 3)),
        rng.normal(0, 1, (n, 3)) + [0, 0, 9.8],
        rng.normal(0, 30, (n, 3)),
    )
    with McapRecorder(path) as rec:
        for k in range(n):
            rec.record_sample(Sample(k / 100.0, gyr[k], acc[k], mag[k]))
    return path


def test_the_wrapper_applies_every_part_and_forwards_the_rest(raw_log, tmp_path):
    cal = _cal()
    calibration.save(tmp_path / "cal.toml", cal)
    with open_source(f"log:{raw_log}?speed=max") as raw:
        expected = [s for _ in range(3) for s in raw.read(timeout=0)]
    src = CalibratedSource(open_source(f"log:{raw_log}?speed=max"), tmp_path / "cal.toml")
    with src:
        got = [s for _ in range(3) for s in src.read(timeout=0)]
        assert src.info.extra["calibration"]["parts"] == ["magnetometer", "accelerometer", "gyroscope"]
        assert src.info.rate_hz == pytest.approx(100.0) and src.counters is src.inner.counters
        assert src.path == str(tmp_path / "cal.toml") and src.speed == math.inf  # forwarded attribute
    assert len(got) == len(expected) > 0
    for g, e in zip(got, expected):
        assert g.t - got[0].t == pytest.approx(e.t - expected[0].t)  # the log source restamps at open
        np.testing.assert_allclose(g.mag, (e.mag - HARD) @ SOFT.T)
        np.testing.assert_allclose(g.acc, cal.accel.apply(e.acc))
        np.testing.assert_allclose(g.gyr, e.gyr - cal.gyro.bias)
        # ... and the recorded calibration undoes it exactly.
        back = cal.unapply(g.gyr, g.acc, g.mag)
        for a, b in zip(back, (e.gyr, e.acc, e.mag)):
            np.testing.assert_allclose(a, b, atol=1e-12)


def _rig_toml(tmp_path, cal_name="cal.toml"):
    text = f"""
[source]
uri = "i2c:1/mpu6050@0x68?rate=100"
calibration = "{cal_name}"

[servos]
uri = "pca9685:1@0x40?channels=0,1&park_us=1500"

[kinematics.pan]
min_deg = -60
max_deg = 60

[kinematics.tilt]
min_deg = -45
max_deg = 45

[log]
path = "{tmp_path / "rig.mcap"}"
"""
    (tmp_path / "rig.toml").write_text(text)
    return tmp_path / "rig.toml"


def test_rig_toml_names_the_file_relative_to_itself_and_the_log_carries_it(tmp_path):
    sub = tmp_path / "conf"
    sub.mkdir()
    cal = CalibrationFile(chip="MPU-6050", accel=AccelCalibration(np.array([0.5, 0.0, 0.0]), np.eye(3)))
    calibration.save(sub / "cal.toml", cal)
    cfg = load_config(_rig_toml(sub))
    assert cfg.calibration == str(sub / "cal.toml")
    bus = gsm.FakeSMBus(devices=[gsm.MPU6050Model(), gsm.PCA9685Model()])
    with Rig.from_config(cfg, bus=bus) as rig:
        assert isinstance(rig.source, CalibratedSource)
        samples = []
        while len(samples) < 5:
            bus.clock.sleep(0.01)
            samples += rig.source.read(timeout=0)
        raw = rig.source.inner.read(timeout=0)  # one more raw, to compare the offset
        for s in samples:
            rig.recorder.record_sample(s)
    flat = np.mean([s.acc for s in samples], axis=0)
    assert flat[0] == pytest.approx(-0.5, abs=0.05)  # the model is flat: raw x ≈ 0, calibrated −0.5
    assert all(abs(s.acc[0]) < 0.05 for s in raw)
    meta = load_mcap(sub / "rig.mcap").metadata
    assert calibration.loads(meta[METADATA_KEY]).accel.offset[0] == 0.5
    assert recorded_calibration(sub / "rig.mcap").parts() == ["accelerometer"]


def test_a_bad_calibration_file_is_reported_at_config_load(tmp_path):
    (tmp_path / "cal.toml").write_text("format = 7\n")
    with pytest.raises(ConfigError, match=r"source.calibration: .*format"):
        load_config(_rig_toml(tmp_path))
    with pytest.raises(ConfigError, match="not found"):
        load_config(_rig_toml(tmp_path, "missing.toml"))


def test_replay_recalibrates_a_calibrated_log(tmp_path, capsys):
    """A log recorded through one calibration, replayed with another, equals the raw log
    replayed with the other."""
    rng = np.random.default_rng(2)
    n = 400
    gyr, acc, mag = (
        rng.normal(0, 0.2, (n, 3)),
        rng.normal(0, 0.3, (n, 3)) + [0, 0, 9.8],
        rng.normal(0, 30, (n, 3)),
    )
    first = _cal()
    second = CalibrationFile(mag=MagCalibration(np.array([-3.0, 2.0, 1.0]), np.eye(3) * 1.02, 50.0))
    calibration.save(tmp_path / "second.toml", second)
    raw_path, cal_path = tmp_path / "raw.mcap", tmp_path / "calibrated.mcap"
    g1, a1, m1 = first.apply(gyr, acc, mag)
    with McapRecorder(raw_path) as rec:
        for k in range(n):
            rec.record_sample(Sample(k / 100.0, gyr[k], acc[k], mag[k]))
    with McapRecorder(cal_path, metadata={METADATA_KEY: calibration.dumps(first)}) as rec:
        for k in range(n):
            rec.record_sample(Sample(k / 100.0, g1[k], a1[k], m1[k]))
    outs = []
    for log in (raw_path, cal_path):
        out = tmp_path / f"{log.stem}.csv"
        assert (
            main(["replay", str(log), "--calibration", str(tmp_path / "second.toml"), "--out", str(out)]) == 0
        )
        rows = [line for line in out.read_text().splitlines() if not line.startswith("#")][
            1:
        ]  # past the header
        outs.append(np.loadtxt(rows, delimiter=","))
    err = capsys.readouterr().err
    assert "undone first" in err and "calibrated with" in err
    np.testing.assert_allclose(outs[0], outs[1], atol=2e-6)


def test_replay_with_a_bad_calibration_file_is_an_error(raw_log, tmp_path, capsys):
    (tmp_path / "bad.toml").write_text("not toml [")
    assert main(["replay", str(raw_log), "--calibration", str(tmp_path / "bad.toml")]) == 2
    err = capsys.readouterr().err
    assert "not valid TOML" in err and "Traceback" not in err


# --------------------------------------------------------------------------- BNO055


def test_the_bno055_profile_goes_to_the_chip_on_open_in_config_mode(tmp_path):
    calibration.save(tmp_path / "cal.toml", CalibrationFile(chip="BNO055", bno055_offsets=OFFSETS))
    bus = gsm.FakeSMBus(1)
    chip = bus.attach(gsm.BNO055Model(calibrate_after_s=100))
    inner = open_source("i2c:1/bno055", bus=bus, clock=bus.clock.now, sleep=bus.clock.sleep)
    with CalibratedSource(inner, tmp_path / "cal.toml") as src:
        assert src.bno055_restored
        assert bytes(chip.offsets) == OFFSETS and chip.violations == []  # written in CONFIG mode
        assert chip.mode == 0x0C  # back in NDOF
        assert BNO055Offsets.from_bytes(OFFSETS) == src.driver.save_offsets()


def test_calibrate_keeps_the_bno055s_learnt_offsets(tmp_path, monkeypatch, capsys):
    """``gimbalkit calibrate`` on a BNO055 reads the chip's 22 bytes (CONFIG mode) before the
    source closes and stores them next to the fit."""
    from gimbalkit.commands import calibrate as cmd
    from gimbalkit.devices import registry

    bus = gsm.FakeSMBus(1)
    chip = bus.attach(gsm.BNO055Model(calibrate_after_s=0.5))

    def fake_open(uri, **extra):  # the CLI's open_source, on the fake bus and its virtual clock
        return registry.open_source(uri, bus=bus, clock=bus.clock.now, sleep=bus.clock.sleep)

    monkeypatch.setattr("gimbalkit.devices.open_source", fake_open)
    monkeypatch.setattr(cmd, "SILENCE_S", 1e9)
    out = tmp_path / "cal.toml"
    code = main(["calibrate", "gyro", "--source", "i2c:1/bno055", "--out", str(out), "--duration", "12"])
    capsys.readouterr()
    assert code == 0
    cal = calibration.load(out)
    assert cal.chip == "BNO055" and cal.bno055_offsets == chip.learned_offsets
    assert chip.violations == []


def test_an_incomplete_bno055_profile_is_not_stored(tmp_path, monkeypatch, capsys):
    from gimbalkit.commands import calibrate as cmd
    from gimbalkit.devices import registry

    bus = gsm.FakeSMBus(1)
    bus.attach(gsm.BNO055Model(calibrate_after_s=100))

    def fake_open(uri, **extra):
        return registry.open_source(uri, bus=bus, clock=bus.clock.now, sleep=bus.clock.sleep)

    monkeypatch.setattr("gimbalkit.devices.open_source", fake_open)
    monkeypatch.setattr(cmd, "SILENCE_S", 1e9)
    out = tmp_path / "cal.toml"
    assert main(["calibrate", "gyro", "--source", "i2c:1/bno055", "--out", str(out), "--duration", "11"]) == 0
    text = capsys.readouterr().out
    assert "CALIB_STAT sys/gyr/acc/mag 0/0/0/0" in text and "not stored" in text
    assert calibration.load(out).bno055_offsets is None


def test_the_driver_reads_the_profile_with_its_status(tmp_path):
    bus = gsm.FakeSMBus(1)
    chip = bus.attach(gsm.BNO055Model(calibrate_after_s=0.5))
    src = open_source("i2c:1/bno055", bus=bus, clock=bus.clock.now, sleep=bus.clock.sleep)
    with src:
        bus.clock.sleep(0.6)
        src.read(timeout=0)
        offsets, status = src.driver.calibration_profile()
    assert status.complete() and offsets.to_bytes() == chip.learned_offsets and chip.violations == []
    text = offsets.describe()
    acc_x = int.from_bytes(chip.learned_offsets[0:2], "little", signed=True) / 100.0
    assert text.startswith(f"acc [{acc_x:.2f},") and "µT" in text and "°/s" in text
