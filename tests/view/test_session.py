"""The view never stalls the loop, binds loopback by default, logs the loop's events, and
writes the same channels to MCAP."""

from __future__ import annotations

import socket

import pytest
from mcap.reader import make_reader

from gimbalkit.errors import ConfigError
from gimbalkit.view import channels as ch
from gimbalkit.view.address import DEFAULT_HOST, DEFAULT_PORT, is_loopback, parse_address
from gimbalkit.view.session import Pacer, ViewSession, parse_speed, view_log_path


def _listening_addresses(port: int) -> set[str]:
    """Local addresses of the TCP sockets listening on ``port`` (Linux /proc/net/tcp{,6})."""
    found = set()
    for path, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        try:
            lines = open(path).read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            local, state = fields[1], fields[3]
            addr, p = local.split(":")
            if state != "0A" or int(p, 16) != port:  # 0A = LISTEN
                continue
            raw = bytes.fromhex(addr)
            if width == 8:
                found.add(socket.inet_ntop(socket.AF_INET, raw[::-1]))
            else:
                words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
                found.add(socket.inet_ntop(socket.AF_INET6, words))
    return found


def test_default_address_is_loopback():
    assert parse_address(None) == (DEFAULT_HOST, DEFAULT_PORT) == ("127.0.0.1", 8765)
    assert parse_address("") == ("127.0.0.1", 8765)
    assert parse_address(":0") == ("127.0.0.1", 0)
    assert parse_address("0.0.0.0:9000") == ("0.0.0.0", 9000)
    assert parse_address("[::1]:9001") == ("::1", 9001)
    assert is_loopback("127.0.0.1") and is_loopback("::1") and not is_loopback("0.0.0.0")


@pytest.mark.parametrize("bad", ["host:port", "127.0.0.1:70000", "::1:80", "[]:80"])
def test_bad_addresses_are_config_errors(bad):
    with pytest.raises(ConfigError, match="--view"):
        parse_address(bad)


def test_server_binds_loopback_by_default():
    host, _ = parse_address(None)
    with ViewSession((host, 0)) as view:
        assert not view.exposed
        assert _listening_addresses(view.port) == {"127.0.0.1"}


def test_address_in_use_is_a_config_error():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(ConfigError, match=f"127.0.0.1:{port}"):
            ViewSession(("127.0.0.1", port)).start()


@pytest.mark.slow
def test_a_stalled_client_does_not_stall_the_loop(viewed_rig):
    # A small backlog and queue: the stalled client's messages are dropped, not waited for.
    rig = viewed_rig(view_kwargs={"backlog": 16, "max_queue": 64})
    stalled = rig.client(read=False)
    reader = rig.client([ch.TOPIC_LOOP])
    try:
        rig.loop.run(duration=10.0)  # simulated: 2000 cycles as fast as the loop runs
        assert rig.loop.stats.cycles == 2000
        assert rig.loop.stats.end_reason == "duration"
        pub = rig.view.publisher
        pub.flush()
        assert pub.errors == 0
        # The reading client still gets the stream while the other one stalls.
        assert reader.wait_for(lambda c: len(c.of(ch.TOPIC_LOOP)) > 10)
    finally:
        stalled.stop()
        reader.stop()


def test_offer_drops_rather_than_blocks_when_the_queue_is_full():
    import threading

    from gimbalkit.view.messages import MessageBuilder, StampClock
    from gimbalkit.view.publisher import ViewPublisher
    from gimbalkit.view.snapshot import Snapshot

    entered, release = threading.Event(), threading.Event()

    class StuckChannel:
        """A channel whose sink never returns until released (a wedged network)."""

        def has_sinks(self):
            return True

        def log(self, msg, log_time=None):
            entered.set()
            release.wait(30.0)

    pub = ViewPublisher({ch.TOPIC_LOOP: StuckChannel()}, MessageBuilder(None, StampClock()), max_queue=4)
    try:
        due = frozenset({ch.TOPIC_LOOP})
        assert pub.offer(Snapshot(t=0.0, due=due, cycles=1))
        assert entered.wait(30.0)  # the publisher thread is stuck inside the first one
        results = [pub.offer(Snapshot(t=0.01 * k, due=due, cycles=1)) for k in range(1, 11)]
        assert results == [True] * 4 + [False] * 6
        assert pub.dropped == 6
    finally:
        release.set()
        pub.close()
    assert pub.published[ch.TOPIC_LOOP] == 5


def test_failsafes_reach_the_event_log(viewed_rig):
    rig = viewed_rig()
    c = rig.client([ch.TOPIC_EVENTS])
    try:
        rig.loop.run(duration=1.0)
        rig.loop.failsafe(rig.clock.now(), "supervisor stop", "hold")
        rig.loop.run(duration=0.2)
        rig.view.publisher.flush()
        assert c.wait_for(
            lambda cl: any("supervisor stop" in m.message for _, m in cl.decoded(ch.TOPIC_EVENTS))
        )
        texts = [m.message for _, m in c.decoded(ch.TOPIC_EVENTS)]
        assert any(t.startswith("view attached") for t in texts)
        assert any(t.startswith("mode: - -> Stabilise") for t in texts)
        assert any(t == "failsafe: supervisor stop -> hold" for t in texts)
    finally:
        c.stop()


def test_mcap_has_the_live_channels_and_schemas(viewed_rig, tmp_path):
    path = tmp_path / "run.view.mcap"
    rig = viewed_rig(view_kwargs={"log_path": path})
    c = rig.client()
    try:
        rig.loop.run(duration=1.0)
        rig.view.publisher.flush()
        live = {t: (x["encoding"], x["schemaName"]) for t, x in c.channels.items()}
    finally:
        c.stop()
    rig.view.close()
    counts: dict[str, int] = {}
    recorded = {}
    with open(path, "rb") as fh:
        for schema, channel, _ in make_reader(fh).iter_messages():
            recorded[channel.topic] = (channel.message_encoding, schema.name)
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert recorded == live
    assert counts == {t: n for t, n in rig.view.stats["published"].items() if n}


def test_view_log_sits_beside_the_log():
    assert view_log_path("out/run.mcap").as_posix() == "out/run.view.mcap"
    assert view_log_path("rec.csv").name == "rec.view.mcap"


def test_speed():
    assert parse_speed("max") == float("inf")
    assert parse_speed("2.5") == 2.5
    for bad in ("0", "-1", "fast", "inf"):
        with pytest.raises(ConfigError, match="--speed"):
            parse_speed(bad)
    Pacer(float("inf")).wait(1e9)  # max: never sleeps


def test_nothing_is_built_without_a_subscriber(viewed_rig):
    rig = viewed_rig()
    rig.loop.run(duration=1.0)
    pub = rig.view.publisher
    pub.flush()
    assert rig.loop.stats.cycles == 200
    assert sum(pub.published.values()) == 0 and pub.errors == 0
    c = rig.client([ch.TOPIC_JOINTS])
    try:
        rig.loop.run(duration=1.0)
        pub.flush()
        assert pub.published[ch.TOPIC_JOINTS] == 50  # 50 Hz over 1 s
        assert sum(pub.published.values()) == 50
    finally:
        c.stop()


def test_publisher_follows_a_real_time_loop_one_priority_below():
    import os

    from gimbalkit.view.messages import MessageBuilder, StampClock
    from gimbalkit.view.publisher import ViewPublisher
    from gimbalkit.view.snapshot import Snapshot

    pub = ViewPublisher({}, MessageBuilder(None, StampClock()))
    try:
        pub.follow_priority("normal")
        pub.offer(Snapshot(t=0.0))
        assert pub.flush()
        assert pub.scheduling == "normal"
        pub.follow_priority("SCHED_FIFO 20", cpu=0)
        pub.offer(Snapshot(t=0.01))
        assert pub.flush()
        # Root (or CAP_SYS_NICE) gets it; anyone else is told why not, and nothing changes.
        assert pub.scheduling == "SCHED_FIFO 19 on CPU 0" or pub.scheduling.startswith(
            "normal (SCHED_FIFO refused"
        )
        if pub.scheduling.startswith("SCHED_FIFO"):
            assert os.sched_getaffinity(pub._thread.native_id) == {0}
    finally:
        pub.close()
