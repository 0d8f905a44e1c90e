"""A Foxglove WebSocket client written with the plain ``websockets`` library (not the SDK).

It speaks the protocol as the SDK's server does (subprotocol ``foxglove.sdk.v1``): reads
``serverInfo`` and the ``advertise`` ops, subscribes, and decodes the binary MessageData
frames (opcode 0x01, u32 LE subscription id, u64 LE log time, payload) with the schema
each channel advertises: ``json`` payloads with :mod:`json`, ``protobuf`` ones with
:mod:`google.protobuf` classes built from the advertised (base64) FileDescriptorSet.
"""

from __future__ import annotations

import asyncio
import base64
import json
import struct
import threading
import time
from dataclasses import dataclass

import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

SUBPROTOCOL = "foxglove.sdk.v1"


@dataclass
class Message:
    """One received message: topic, log time (ns), arrival (``time.monotonic_ns``), payload."""

    topic: str
    log_time: int
    arrival_ns: int
    payload: bytes


def decoder(channel: dict):
    """A ``bytes -> object`` decoder for an advertised channel (dict for json, a protobuf
    message for protobuf)."""
    if channel["encoding"] == "json":
        return lambda b: json.loads(b)
    if channel["encoding"] == "protobuf":
        fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
        pool = descriptor_pool.DescriptorPool()
        for fd in fds.file:
            pool.Add(fd)
        cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))
        return cls.FromString
    raise ValueError(f"no decoder for encoding {channel['encoding']!r}")


class FoxgloveClient:
    """Connects in a thread of its own, subscribes to ``topics`` and collects messages.

    Parameters
    ----------
    url : str
    topics : iterable of str or None
        What to subscribe to (None: every advertised channel).
    read : bool
        False: subscribe, then never read again (a stalled client).
    """

    def __init__(self, url: str, topics=None, read: bool = True) -> None:
        self.url = url
        self.topics = None if topics is None else set(topics)
        self.read = read
        self.server_info: dict | None = None
        self.channels: dict[str, dict] = {}
        self.messages: list[Message] = []
        self.subprotocol: str | None = None
        self.subscribed = threading.Event()
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._main, name="fox-client", daemon=True)

    def start(self, timeout: float = 30.0) -> FoxgloveClient:
        """Connect and subscribe; returns once the subscribe op is sent."""
        self._thread.start()
        if not self.subscribed.wait(timeout):
            raise TimeoutError(f"no subscription within {timeout} s: {self.error!r}")
        if self.error is not None:
            raise self.error
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(30.0)

    def _main(self) -> None:
        try:
            asyncio.run(self._session())
        except BaseException as exc:  # noqa: BLE001 - handed to the test's thread
            self.error = exc
            self.subscribed.set()

    async def _session(self) -> None:
        async with websockets.connect(self.url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
            self.subprotocol = ws.subprotocol
            self.server_info = json.loads(await ws.recv())
            while not self.channels or (self.topics and not self.topics <= set(self.channels)):
                op = json.loads(await asyncio.wait_for(ws.recv(), 30.0))
                if op["op"] == "advertise":
                    self.channels.update({c["topic"]: c for c in op["channels"]})
            wanted = [c for t, c in self.channels.items() if self.topics is None or t in self.topics]
            self._by_sub = {k + 1: c["topic"] for k, c in enumerate(wanted)}
            subs = [{"id": k + 1, "channelId": c["id"]} for k, c in enumerate(wanted)]
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            self.subscribed.set()
            if not self.read:
                while not self._stop.is_set():
                    await asyncio.sleep(0.05)
                return
            while not self._stop.is_set():
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.1)
                except TimeoutError:
                    continue
                if isinstance(frame, str):
                    continue
                if frame[0] != 0x01:
                    continue
                sub, log_time = struct.unpack_from("<IQ", frame, 1)
                self.messages.append(
                    Message(self._by_sub[sub], log_time, time.monotonic_ns(), bytes(frame[13:]))
                )

    def of(self, topic: str) -> list[Message]:
        """The messages received on ``topic``, in arrival order."""
        return [m for m in self.messages if m.topic == topic]

    def decoded(self, topic: str) -> list:
        """``(log_time, decoded payload)`` of the messages on ``topic``."""
        dec = decoder(self.channels[topic])
        return [(m.log_time, dec(m.payload)) for m in self.of(topic)]

    def wait_for(self, predicate, timeout: float = 60.0) -> bool:
        """Wait (generously) until ``predicate(self)`` holds; False on timeout."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if predicate(self):
                return True
            time.sleep(0.02)
        return predicate(self)
