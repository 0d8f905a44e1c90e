"""The same checks on a real bridge board or WitMotion IMU, when one is plugged in.

Run with ``GIMBALKIT_BRIDGE_PORT=/dev/ttyUSB0 pytest -m hardware tests/io_serial`` (or
``GIMBALKIT_WIT_PORT=...``); skipped otherwise, and never run in CI.
"""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

from gimbalkit.devices.bridge.source import BridgeSource
from gimbalkit.devices.witmotion import WitSource

pytestmark = pytest.mark.hardware


def _port(var):
    port = os.environ.get(var)
    if not port:
        pytest.skip(f"set {var} to the serial port of the device")
    return port


def test_bridge_board_streams_clean_samples():
    with BridgeSource(
        _port("GIMBALKIT_BRIDGE_PORT"), int(os.environ.get("GIMBALKIT_BRIDGE_BAUD", "1000000"))
    ) as src:
        assert src.device_info.chip_id != 0, "no sensor answered the board"
        samples, end = [], time.monotonic() + 2.0
        while time.monotonic() < end:
            samples += src.read(0.1)
        status = src.request_status()
    assert len(samples) > 1.5 * src.info.rate_hz
    assert src.counters.crc_errors == 0 and src.counters.dropped == 0, (src.counters, status)
    g = np.linalg.norm([s.acc for s in samples], axis=1).mean()
    assert 8.8 < g < 10.8  # held still or moving gently: about one g


def test_witmotion_streams_samples():
    with WitSource(_port("GIMBALKIT_WIT_PORT"), int(os.environ.get("GIMBALKIT_WIT_BAUD", "115200"))) as src:
        samples, end = [], time.monotonic() + 2.0
        while time.monotonic() < end:
            samples += src.read(0.1)
    assert samples and src.counters.crc_errors == 0
