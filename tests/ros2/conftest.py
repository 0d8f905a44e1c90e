"""A Zenoh router on 127.0.0.1 (a free port) for the ROS 2 tests; no external process."""

from __future__ import annotations

import socket
import threading

import pytest

zenoh = pytest.importorskip("zenoh")

from gimbalkit.ros2.node import SessionSettings, router_session  # noqa: E402


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def router():
    """An in-process router session; yields its endpoint."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    session = router_session([endpoint])
    try:
        yield endpoint
    finally:
        session.close()


@pytest.fixture
def settings(router):
    """Node settings of a loopback peer connected to the test router (domain 7)."""
    return SessionSettings(
        domain=7, namespace="/gimbal", mode="peer", connect=(router,), listen=("tcp/127.0.0.1:0",)
    )


@pytest.fixture
def client(router):
    """A plain Zenoh client session on the router (the "other side" of the wire)."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"client"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("connect/endpoints", f'["{router}"]')
    s = zenoh.open(cfg)
    try:
        yield s
    finally:
        s.close()


class Collector:
    """Collects samples from a Zenoh callback; :meth:`wait` waits for a count with a deadline."""

    def __init__(self):
        self.items = []
        self.cond = threading.Condition()

    def __call__(self, item) -> None:
        with self.cond:
            self.items.append(item)
            self.cond.notify_all()

    def wait(self, n: int, timeout: float = 10.0, pred=None) -> list:
        with self.cond:
            self.cond.wait_for(
                lambda: len(self.items) >= n and (pred is None or pred(self.items)), timeout=timeout
            )
            return list(self.items)


@pytest.fixture
def collector():
    return Collector
