"""Fixtures of the Dynamixel tests: simulated buses on ptys and the real SDK opened on them."""

from __future__ import annotations

import sys
import time

import pytest

dynamixel_sdk = pytest.importorskip("dynamixel_sdk")

from gimbalsim.dynamixel_sim import DynamixelBusSim  # noqa: E402

BAUD = 1_000_000  # on a pty the rate does not change the speed; it must only match


def wait_for(predicate, deadline_s: float = 10.0, step: float = 0.01) -> bool:
    """Poll ``predicate`` until it is true or the (generous) deadline passes.

    The simulator handles packets on its own thread: a test waits for the state it expects
    instead of sleeping a fixed time, so a loaded machine only makes it slower.

    Parameters
    ----------
    predicate : callable
        Called without arguments; truthy when the awaited state is reached.
    deadline_s : float
        Real seconds to wait at most.
    step : float
        Real seconds between polls.

    Returns
    -------
    bool
        The predicate's last value.
    """
    end = time.monotonic() + deadline_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(step)
    return bool(predicate())


@pytest.fixture(autouse=True)
def tolerant_status_timeout(monkeypatch):
    """Allow 250 ms of adapter latency instead of 16 (status timeout ~0.5 s, not ~34 ms).

    LATENCY_TIMER is the SDK's own knob for slow USB adapters. Here it absorbs the
    scheduling stalls of the in-process simulator thread on a loaded 2-core test
    machine, which would otherwise surface as spurious timeouts, or as a late reply
    taken for the answer to the next packet (seen with 40 ms, i.e. an 82 ms timeout:
    ~100 ms stalls, a few per thousand exchanges, under two CPU burners); the tests
    that expect a timeout just wait longer (~0.5 s each).
    """
    monkeypatch.setattr(dynamixel_sdk.port_handler, "LATENCY_TIMER", 250)


@pytest.fixture(autouse=True)
def prompt_gil_handoff():
    """The SDK polls the port in a busy loop (timeout=0) that holds the GIL between
    syscalls; the in-process simulator thread waits up to the switch interval (5 ms by
    default) at every hand-off. Shorter hand-offs keep replies far inside the SDK's
    ~34 ms packet timeout on a loaded machine."""
    old = sys.getswitchinterval()
    sys.setswitchinterval(0.0005)
    yield
    sys.setswitchinterval(old)


@pytest.fixture
def sim_x():
    """Two XL430-W250 (ids 1, 2) on Protocol 2.0 at 1 Mbps."""
    with DynamixelBusSim(ids=(1, 2), model="xl430", baud=BAUD, servo_model="ideal") as sim:
        yield sim


@pytest.fixture
def sim_ax():
    """Two AX-12A (ids 1, 2) on Protocol 1.0 at 1 Mbps."""
    with DynamixelBusSim(ids=(1, 2), model="ax12", baud=BAUD, servo_model="ideal") as sim:
        yield sim


class SDK:
    """The unmodified SDK's port and packet handler, opened on a simulated bus."""

    def __init__(self, port: str, protocol: float):
        self.port = dynamixel_sdk.PortHandler(port)
        self.ph = dynamixel_sdk.PacketHandler(protocol)
        assert self.port.openPort()
        assert self.port.setBaudRate(BAUD)

    def close(self):
        self.port.closePort()


@pytest.fixture
def sdk_x(sim_x):
    s = SDK(sim_x.port, 2.0)
    yield s
    s.close()


@pytest.fixture
def sdk_ax(sim_ax):
    s = SDK(sim_ax.port, 1.0)
    yield s
    s.close()
