"""The flashed firmware on a real board (``hardware``: never in CI).

Run with a bridge board on a serial port, MPU-6050 attached, lying still:

    GIMBALKIT_BRIDGE_PORT=/dev/ttyUSB0 .venv/bin/pytest tests/firmware -m hardware
"""

from __future__ import annotations

import os
import time

import numpy as np
import pytest

PORT = os.environ.get("GIMBALKIT_BRIDGE_PORT")

pytestmark = [
    pytest.mark.hardware,
    pytest.mark.skipif(not PORT, reason="set GIMBALKIT_BRIDGE_PORT to the board's serial port"),
]


def test_real_board_streams_at_its_rate_and_reads_gravity_at_rest():
    from gimbalkit.devices.bridge.source import BridgeSource

    with BridgeSource(PORT) as src:
        assert src.info.chip == "MPU-6050", src.info
        assert not src.info.extra["sensor_fault"]
        samples, t_end = [], time.monotonic() + 2.0
        while time.monotonic() < t_end:
            samples.extend(src.read(timeout=0.2))
        rate = src.info.rate_hz
        assert len(samples) > 1.5 * rate
        g = np.linalg.norm(np.array([s.acc for s in samples]), axis=1)
        assert abs(np.median(g) - 9.81) < 0.5  # still: gravity only
        assert src.counters.crc_errors == 0
        st = src.request_status()
        assert st.twi_errors == 0 and st.rx_errors == 0
