"""Fixtures of the serial tests: the shared vector file and simulated boards on ptys."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from gimbalsim.serial_imu import SerialIMUSimulator

REPO = Path(__file__).resolve().parents[2]
VECTORS = REPO / "firmware_bridge" / "vectors" / "frames.txt"


@dataclass(frozen=True)
class FrameVector:
    name: str
    type: int
    seq: int
    t_us: int
    payload: bytes
    wire: bytes


@dataclass(frozen=True)
class CorruptVector:
    name: str
    error: str
    wire: bytes


def parse_vectors(path: Path = VECTORS) -> tuple[list[FrameVector], list[CorruptVector]]:
    """Parse frames.txt by the format in PROTOCOL.md (independently of make_vectors.py)."""
    frames, corrupt = [], []
    for lineno, line in enumerate(path.read_text().splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        f = line.split(" ")
        if f[0] == "frame":
            assert len(f) == 7, f"{path}:{lineno}: frame line needs 7 fields"
            frames.append(
                FrameVector(
                    f[1],
                    int(f[2], 16),
                    int(f[3]),
                    int(f[4]),
                    b"" if f[5] == "-" else bytes.fromhex(f[5]),
                    bytes.fromhex(f[6]),
                )
            )
        elif f[0] == "corrupt":
            assert len(f) == 4, f"{path}:{lineno}: corrupt line needs 4 fields"
            corrupt.append(CorruptVector(f[1], f[2], bytes.fromhex(f[3])))
        else:
            raise AssertionError(f"{path}:{lineno}: unknown line kind {f[0]!r}")
    return frames, corrupt


@pytest.fixture(scope="session")
def vectors():
    return parse_vectors()


@pytest.fixture
def make_sim():
    """Start simulators; all are stopped at teardown."""
    started = []

    def make(**kw) -> SerialIMUSimulator:
        sim = SerialIMUSimulator(**kw).start()
        started.append(sim)
        return sim

    yield make
    for sim in started:
        sim.stop()
        assert sim.error is None, f"simulator thread failed: {sim.error!r}"


def read_for(src, seconds: float) -> list:
    """Everything ``src`` yields in ``seconds`` of wall time."""
    out = []
    end = time.monotonic() + seconds
    while (left := end - time.monotonic()) > 0:
        out += src.read(min(0.1, left))
    return out


def read_for_simulated(src, sim: SerialIMUSimulator, seconds: float) -> list:
    """Everything ``src`` yields in ``seconds`` of a fast-forward twin's simulated time.

    The source must run on the twin's clock (``BridgeSource(sim.port, clock=sim.clock)``):
    the twin then moves time on only once the client has read what was sent, so what
    arrives, and when (on that clock), does not depend on how the machine schedules
    either thread.
    """
    out = []
    end = sim.clock() + seconds
    while sim.clock() < end:
        out += src.read(0.1)
    return out


def stop_faults_and_settle(sim: SerialIMUSimulator, src, settle_s: float = 0.4):
    """Turn fault injection off, then read on until clean frames follow the last fault.

    Returns the injected-fault tally of the current connection, final once faults are off.
    """
    sim.faults.corrupt_rate = 0.0
    sim.faults.drop_rate = 0.0
    # The simulator thread is past any frame it was faulting once it has made two more
    # (a count, not a sleep: a starved thread may take long for them).
    f0 = sim.tally.frames
    deadline = time.monotonic() + 60.0
    while sim.tally.frames < f0 + 2:
        assert time.monotonic() < deadline, "the simulator made no frame in 60 s"
        time.sleep(0.005)
    injected = sim.tally.since(sim.boot_tally)
    samples = read_for(src, settle_s)
    return injected, samples


@pytest.fixture(name="read_for")
def read_for_fixture():
    """:func:`read_for` as a fixture (test modules cannot import conftest)."""
    return read_for


@pytest.fixture(name="read_for_simulated")
def read_for_simulated_fixture():
    """:func:`read_for_simulated` as a fixture."""
    return read_for_simulated


@pytest.fixture(name="stop_faults_and_settle")
def stop_faults_and_settle_fixture():
    """:func:`stop_faults_and_settle` as a fixture."""
    return stop_faults_and_settle
