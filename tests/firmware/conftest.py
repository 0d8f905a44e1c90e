"""Fixtures of the firmware tests: the built firmware, and the firmware running in simavr.

Every test here needs ``gcc-avr avr-libc simavr libsimavr-dev``; without them the tests
skip with the install command (CI installs them through ``make test``).
"""

from __future__ import annotations

import subprocess
import time
from pathlib import Path

import pytest

from gimbalsim.bridge_sim import FIRMWARE_DIR, BridgeSimulator, BridgeSimUnavailable, build, toolchain_missing


def pytest_collection_modifyitems(config, items):
    missing = toolchain_missing()
    if not missing:
        return
    skip = pytest.mark.skip(
        reason=f"firmware toolchain missing ({' '.join(missing)}): "
        f"sudo apt-get install gcc-avr avr-libc simavr libsimavr-dev"
    )
    here = Path(__file__).parent
    needs = {"simulator", "firmware_build", "make_firmware", "make_firmware_module"}
    for item in items:
        if Path(str(item.fspath)).parent == here and needs & set(item.fixturenames):
            item.add_marker(skip)


@pytest.fixture(scope="session")
def firmware_build():
    """(elf, harness) paths, built once per session."""
    try:
        return build(FIRMWARE_DIR)
    except BridgeSimUnavailable as exc:
        pytest.fail(str(exc))


def _run_make(*targets: str) -> subprocess.CompletedProcess:
    return subprocess.run(["make", "-C", str(FIRMWARE_DIR), *targets], capture_output=True, text=True)


@pytest.fixture
def make_firmware():
    """``make_firmware(*targets)`` runs make in firmware_bridge (output captured)."""
    return _run_make


@pytest.fixture(scope="module")
def make_firmware_module():
    """:func:`make_firmware` for module-scoped fixtures."""
    return _run_make


class SerialTap:
    """A pyserial port whose received bytes are also decoded by a second, independent
    FrameDecoder, so tests see every frame's device header (seq, t_us) as sent."""

    def __init__(self, port: str, baud: int):
        import serial

        from gimbalkit.devices.bridge.protocol import FrameDecoder

        self._ser = serial.Serial(port, baud, timeout=0, write_timeout=1.0)
        self.decoder = FrameDecoder(synced=False)
        self.frames: list = []

    def read(self, n: int = 1) -> bytes:
        data = self._ser.read(n)
        if data:
            self.frames.extend(self.decoder.feed(data))
        return data

    def write(self, data: bytes) -> int:
        return self._ser.write(data)

    @property
    def in_waiting(self) -> int:
        return self._ser.in_waiting

    def reset_input_buffer(self) -> None:
        self._ser.reset_input_buffer()
        self.decoder.resync()

    def fileno(self) -> int:
        return self._ser.fileno()

    def close(self) -> None:
        self._ser.close()


@pytest.fixture
def tapped_source():
    """Factory: ``open(port, **kw) -> (BridgeSource, SerialTap)``; closes them afterwards."""
    from gimbalkit.devices.bridge.source import BridgeSource

    opened = []

    def open_(port: str, **kw):
        taps = []

        def factory(p, baud):
            tap = SerialTap(p, baud)
            taps.append(tap)
            return tap

        src = BridgeSource(port, serial_factory=factory, **kw).open()
        opened.append(src)
        return src, taps[-1]

    yield open_
    for src in opened:
        src.close()


def _read_for(src, seconds: float) -> list:
    out = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        out.extend(src.read(timeout=min(0.1, max(0.0, end - time.monotonic()))))
    return out


def _read_until(src, sim, t_sim: float, timeout: float = 60.0) -> list:
    out = []
    end = time.monotonic() + timeout
    while sim.sim_time < t_sim:
        if time.monotonic() > end:
            raise TimeoutError(f"simulated time stuck at {sim.sim_time:.2f} s, wanted {t_sim:.2f} s")
        out.extend(src.read(timeout=0.05))
    return out


@pytest.fixture
def read_until():
    """``read_until(src, sim, t)``: read samples until the simulation reaches t (sim s).

    The harness reports simulated time every 0.1 s, so the simulation is at least at t
    (and at most 0.1 s beyond) when this returns, however fast the machine runs it."""
    return _read_until


@pytest.fixture
def read_for():
    """``read_for(src, seconds)``: every sample a source delivers in that much wall time."""
    return _read_for


@pytest.fixture
def simulator():
    """Factory starting BridgeSimulator(**kw); every one started is stopped afterwards."""
    sims = []

    def start(**kw) -> BridgeSimulator:
        sim = BridgeSimulator(**kw)
        sims.append(sim)
        return sim.start()

    yield start
    for sim in sims:
        sim.stop()
