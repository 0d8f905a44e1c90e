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
    from gimbalkit.devices.bridge.source import BridgeSource

    twin = serial_imu(rate_hz=200, motion="still", fast_forward=True)
    with BridgeSource(twin.port, clock=twin.clock) as src:
        ts: list = []
        while len(ts) < 1000:  # 5 s of samples at 200 Hz, simulated
            ts += [s.t for s in src.read(timeout=1.0)]
    steps = [b - a for a, b in zip(ts, ts[1:])]
    assert min(steps) >= 0  # (the host-side clock mapper may hold one sample on a re-fit)
    # 5 s of simulated time between first and last, whatever the real time it took (a
    # fraction of a second). The times pass through the host's clock mapper, whose re-fits
    # of the device-to-host offset move a 5 s span by up to a few tens of ms (one CI run
    # read 4.935 s), so the bound is 5 %: still ten times tighter than wall-clock time.
    assert ts[-1] - ts[0] == pytest.approx(0.005 * (len(ts) - 1), rel=0.05)
    assert twin.clock() >= ts[-1] - 0.05


def test_marker_defaults_and_factory_keywords(serial_imu, fake_smbus):
    twin = serial_imu(protocol="wit", rate_hz=50)
    assert twin.protocol == "wit" and twin.rate_hz == 50
    bus = fake_smbus("mpu6050", "pca9685")
    assert sorted(bus.devices) == [0x40, 0x68]
    with pytest.raises(ValueError, match="unknown chip 'mpu6051'"):
        fake_smbus("mpu6051")
