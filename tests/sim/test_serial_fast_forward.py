"""The serial IMU twin's fast-forward: simulated time waits for the client to read.

A fast-forward twin that moved on as soon as the pty took its bytes ran ahead of the
client by what the pty holds (about 12 KB, 2.3 s of 200 Hz samples). A client whose
timeouts run on the shared clock then timed out waiting for a reply queued behind
seconds of unread samples: a host off the CPU for 50 ms after opening the port lost the
boot INFO to the open's input flush and then never saw the answer to REQUEST_INFO within
the 3 s INFO timeout (about half of all opens; CI failed once on the guide's example).
"""

from __future__ import annotations

import time

import pytest
import serial

from gimbalkit.devices.bridge.source import BridgeSource
from gimbalkit.devices.serial_port import open_serial_port
from gimbalsim.serial_imu import SerialIMUSimulator

SAMPLE6_BYTES = 26


def test_time_stands_still_while_the_client_does_not_read(serial_imu):
    twin = serial_imu(rate_hz=200, motion="spin", fast_forward=True)
    with serial.Serial(twin.port, 1_000_000, timeout=0) as port:
        # The twin streams (a deadline only a broken twin reaches), then the client holds
        # the port open and reads nothing for a while: time must not run on meanwhile.
        deadline = time.monotonic() + 30.0
        while port.in_waiting == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.3)
        unread = port.in_waiting
        t = twin.clock()
    assert unread > 0  # the twin did stream
    # What the client may lag by: the lead in bytes as samples, plus a step of the
    # twin's loop (one sample period at most) and the boot delay before streaming.
    lead_s = SerialIMUSimulator.FAST_FORWARD_LEAD_BYTES / SAMPLE6_BYTES / 200
    assert unread <= SerialIMUSimulator.FAST_FORWARD_LEAD_BYTES + 4 * SAMPLE6_BYTES
    assert t - twin.t_start <= twin.boot_delay_s + lead_s + 2 / 200


@pytest.mark.parametrize("rate_hz", [50, 200])
def test_a_host_that_stalls_after_opening_still_gets_info(serial_imu, rate_hz):
    # The stall lets the twin stream before the open flushes the input: the boot INFO
    # is lost, and the open must get INFO by asking for it.
    def stalling_factory(port: str, baud: int):
        ser = open_serial_port(port, baud, write_timeout=1.0)
        time.sleep(0.05)
        return ser

    for _ in range(5):  # each open failed with probability ~1/2 before the bound
        twin = serial_imu(rate_hz=rate_hz, motion="spin", noise=False, fast_forward=True)
        with BridgeSource(twin.port, clock=twin.clock, serial_factory=stalling_factory) as src:
            assert src.info.rate_hz == rate_hz
            assert len(src.read(timeout=1.0)) > 0
