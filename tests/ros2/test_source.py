"""The ros2: source: Samples from Imu + MagneticField topics published over the test router."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

zenoh = pytest.importorskip("zenoh")

from gimbalkit.devices import open_source, resolve  # noqa: E402
from gimbalkit.devices.sample import Sample  # noqa: E402
from gimbalkit.errors import ConfigError  # noqa: E402
from gimbalkit.ros2.node import Node  # noqa: E402
from gimbalkit.ros2.topics import SamplePublisher  # noqa: E402


def _samples(n, rate, seed=1):
    rng = np.random.default_rng(seed)
    t0 = time.monotonic()
    return [
        Sample(t0 + i / rate, rng.normal(size=3), rng.normal(size=3) + (0, 0, 9.81), rng.normal(size=3) * 30)
        for i in range(n)
    ]


def _wait_matched(src, pub, probe):
    """Publish a probe until the source receives it with its magnetometer (both topics matched)."""
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline:
        pub.publish(probe)
        got = src.read(timeout=0.1)
        if any(s.mag is not None for s in got):
            time.sleep(0.2)
            src.read(timeout=0)
            return
    raise AssertionError("the ros2: source never received the probe")


def _paced(pub, samples, rate):
    """Publish at ``rate`` Hz on the monotonic clock, as a sensor would."""
    t0 = time.monotonic()
    for i, s in enumerate(samples):
        delay = t0 + i / rate - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        pub.publish(s)


def _drain(src, n, timeout=20.0):
    out = []
    deadline = time.monotonic() + timeout
    while len(out) < n and time.monotonic() < deadline:
        out += src.read(timeout=0.5)
    return out


def test_uri_parameters():
    spec = resolve("ros2:/imu/data_raw?mag=/imu/mag&domain=3&mode=client&connect=tcp/10.0.0.2:7447", "source")
    assert spec.kwargs == {
        "topic": "/imu/data_raw",
        "mag": "/imu/mag",
        "domain": 3,
        "mode": "client",
        "connect": ("tcp/10.0.0.2:7447",),
    }
    with pytest.raises(ConfigError, match="unknown parameter 'bogus'"):
        resolve("ros2:/imu?bogus=1", "source")
    with pytest.raises(ConfigError, match="domain"):
        open_source("ros2:/imu?domain=999")
    with pytest.raises(ConfigError, match="empty part"):
        open_source("ros2:/imu//x")


def _source_and_publisher(settings, router):
    uri = f"ros2:/gimbal/imu/data_raw?mag=/gimbal/imu/mag&domain={settings.domain}&connect={router}"
    src = open_source(uri).open()
    node = Node("imu_driver", settings).open()
    return src, node, SamplePublisher(node)


def test_samples_arrive_as_published(settings, router):
    src, node, pub = _source_and_publisher(settings, router)
    try:
        _wait_matched(src, pub, _samples(1, 200.0, seed=9)[0])
        sent = _samples(300, 200.0)
        _paced(pub, sent, 200.0)  # a burst faster than any IMU may meet Zenoh's congestion drop
        got = _drain(src, len(sent))
        assert len(got) == len(sent)
        for a, b in zip(got, sent):
            assert np.array_equal(a.gyr, b.gyr) and np.array_equal(a.acc, b.acc)
            np.testing.assert_allclose(a.mag, b.mag, rtol=1e-12)  # µT -> T -> µT
        # stamps carry the sample times (each side maps its monotonic clock to the epoch once)
        offset = np.array([a.t - b.t for a, b in zip(got, sent)])
        assert abs(offset[0]) < 0.01 and np.ptp(offset) < 1e-6
        seqs = [s.seq for s in got]
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))
        assert src.counters.dropped == 0 and src.counters.frames >= len(sent)
    finally:
        node.close()
        src.close()


@pytest.mark.slow
def test_nothing_lost_at_1khz_for_10s(settings, router):
    src, node, pub = _source_and_publisher(settings, router)
    try:
        _wait_matched(src, pub, _samples(1, 1000.0, seed=9)[0])
        sent = _samples(10_000, 1000.0)
        got: list = []

        def reader():
            while len(got) < len(sent):
                batch = src.read(timeout=1.0)
                if not batch:
                    break
                got.extend(batch)

        th = threading.Thread(target=reader)
        th.start()
        _paced(pub, sent, 1000.0)
        th.join(timeout=30)
        assert len(got) == len(sent) and src.counters.dropped == 0
        assert all(np.array_equal(a.gyr, b.gyr) for a, b in zip(got, sent))
        seqs = [s.seq for s in got]
        assert seqs == list(range(seqs[0], seqs[0] + len(sent)))
        assert seqs[-1] == pub.raw.seq  # the last one published is the last one received
    finally:
        node.close()
        src.close()
