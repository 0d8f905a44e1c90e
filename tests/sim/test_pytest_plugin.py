"""gimbalsim's pytest plugin: the guide's example test file runs as a user would run it,
in a folder of its own (no conftest: the fixtures come from the ``pytest11`` entry point)."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "guides" / "examples" / "test_my_robot.py"


def run_example(tmp_path, *args: str) -> subprocess.CompletedProcess:
    shutil.copy(EXAMPLE, tmp_path / EXAMPLE.name)
    (tmp_path / "pytest.ini").write_text("[pytest]\n")  # not this repository's settings
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider", *args],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_the_plugin_is_found_by_its_entry_point(tmp_path):
    r = run_example(tmp_path, "-k", "ten_seconds or fake_bus")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "2 passed" in r.stdout


@pytest.mark.slow
def test_the_guides_example_file_passes(tmp_path):
    r = run_example(tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "failed" not in r.stdout and "error" not in r.stdout.lower()
    # the firmware test runs where simavr is installed and is skipped with a reason elsewhere
    assert "6 passed" in r.stdout or ("5 passed, 1 skipped" in r.stdout and "apt-get install" in r.stdout)


def test_fast_forward_twin_shares_its_clock_with_the_client(serial_imu):
    from gimbalkit.devices.bridge.clock import DeviceClockMapper
    from gimbalkit.devices.bridge.source import BridgeSource

    class DeviceTimes(DeviceClockMapper):
        """The source's clock mapper, keeping every device timestamp it is given (s)."""

        def __init__(self) -> None:
            super().__init__()
            self.device_s: list[float] = []

        def map(self, device_s: float, host_s: float) -> float:
            self.device_s.append(device_s)
            return super().map(device_s, host_s)

    twin = serial_imu(rate_hz=200, motion="still", fast_forward=True)
    with BridgeSource(twin.port, clock=twin.clock) as src:
        src.clock_map = stamps = DeviceTimes()
        seqs: list = []
        while len(seqs) < 1000:  # 5 s of samples at 200 Hz, simulated
            seqs += [s.seq for s in src.read(timeout=1.0)]
        assert src.counters.dropped == 0
    dev = stamps.device_s[: len(seqs)]
    # The device's own counters, not the host's clock mapper: no frame lost (the STATUS
    # frame once a second takes a sequence number too) and data-ready stamps exactly one
    # period apart (the 1 µs tick truncates: ±1 µs).
    assert all(b > a for a, b in zip(seqs, seqs[1:]))
    steps_us = {round((b - a) * 1e6) for a, b in zip(dev, dev[1:])}
    assert steps_us <= {4999, 5000, 5001}
    assert round((dev[-1] - dev[0]) * 1e6) == pytest.approx(5000 * (len(dev) - 1), abs=1)
    # The client's clock is the twin's simulated time: it has reached the last sample's
    # device time (the twin stamps a sample when its clock reaches it), however little
    # real time the 5 s took.
    assert twin.device_us(twin.clock()) * 1e-6 >= dev[-1] - 1e-6


def test_marker_defaults_and_factory_keywords(serial_imu, fake_smbus):
    twin = serial_imu(protocol="wit", rate_hz=50)
    assert twin.protocol == "wit" and twin.rate_hz == 50
    bus = fake_smbus("mpu6050", "pca9685")
    assert sorted(bus.devices) == [0x40, 0x68]
    with pytest.raises(ValueError, match="unknown chip 'mpu6051'"):
        fake_smbus("mpu6051")
