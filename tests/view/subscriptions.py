"""A server listener that counts subscriptions, so a test knows the server has them."""

from __future__ import annotations

import threading

import foxglove.websocket


class Subscriptions(foxglove.websocket.ServerListener):
    """Counts the channels clients have subscribed to (so a test knows the server has them)."""

    def __init__(self) -> None:
        self.count = 0
        self._cond = threading.Condition()

    def on_subscribe(self, client, channel) -> None:
        with self._cond:
            self.count += 1
            self._cond.notify_all()

    def on_unsubscribe(self, client, channel) -> None:
        pass

    def wait(self, n: int, timeout: float = 30.0) -> bool:
        with self._cond:
            return self._cond.wait_for(lambda: self.count >= n, timeout)
