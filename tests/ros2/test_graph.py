"""Key expressions, liveliness tokens and attachments, on a live Zenoh router on loopback."""

from __future__ import annotations

import time

import pytest

zenoh = pytest.importorskip("zenoh")

from gimbalkit.errors import ConfigError, ProtocolError  # noqa: E402
from gimbalkit.ros2 import cdr, graph  # noqa: E402
from gimbalkit.ros2.node import Node, SessionSettings  # noqa: E402


def test_design_doc_examples():
    # rmw_zenoh design.md: the chatter data key and the talker's publisher token QoS.
    key = graph.data_key(0, "/chatter", graph.STRING)
    assert key == (
        "0/chatter/std_msgs::msg::dds_::String_/"
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    )
    tok = graph.endpoint_token(
        "MP",
        2,
        "8b20917502ee955ac4476e0266340d5c",
        0,
        10,
        "/",
        "talker",
        "/chatter",
        graph.STRING,
        graph.Qos(),
    )
    assert tok == (
        "@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/"
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18/::,10:,:,:,,"
    )
    assert graph.node_token(2, "aac3178e146ba6f1fc6e6a4085e77f21", 0, "/", "listener") == (
        "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    )


def test_qos_chunks():
    assert graph.Qos(reliable=False, depth=5).keyexpr() == "2::,5:,:,:,,"
    assert graph.Qos(transient_local=True, depth=1).keyexpr() == ":1:,1:,:,:,,"
    assert graph.Qos(depth=42).keyexpr() == "::,:,:,:,,"


def test_names():
    assert graph.topic_name("/gimbal", "imu/data") == "/gimbal/imu/data"
    assert graph.topic_name("/", "tf") == "/tf"
    assert graph.topic_name("/gimbal", "/abs") == "/abs"
    assert graph.data_key(3, "/robot1/imu", graph.IMU).startswith(
        "3/robot1/imu/sensor_msgs::msg::dds_::Imu_/"
    )
    for bad in ("/a//b", "/a b", "/1a"):
        with pytest.raises(ConfigError):
            graph.topic_name("/", bad)
    with pytest.raises(ConfigError):
        graph.check_domain(300)


def test_attachment_layout_and_zenoh_serializer():
    from zenoh.ext import Int64, z_serialize

    gid = bytes(range(16))
    att = graph.attachment(5, 1_700_000_000_123456789, gid)
    assert len(att) == 33 and att[16] == 0x10
    assert att == z_serialize((Int64(5), Int64(1_700_000_000_123456789), gid)).to_bytes()
    assert graph.parse_attachment(att) == (5, 1_700_000_000_123456789, gid)
    with pytest.raises(ProtocolError):
        graph.parse_attachment(att[:32])


def test_publisher_key_token_attachment(settings, client, collector):
    got = collector()
    sub = client.declare_subscriber("7/gimbal/**", got)
    tokens = collector()
    lsub = client.liveliness().declare_subscriber("@ros2_lv/7/**", tokens, history=True)
    try:
        with Node("imu_node", settings) as node:
            pub = node.publisher("imu/data_raw", graph.IMU, graph.SENSOR_QOS)
            tokens.wait(2, pred=lambda items: sum(str(s.key_expr) == pub.token_key for s in items) >= 1)
            keys = {str(s.key_expr) for s in tokens.items}
            zid = str(node.session.zid())
            assert f"@ros2_lv/7/{zid}/0/0/NN/%/%gimbal/imu_node" in keys
            assert pub.token_key == (
                f"@ros2_lv/7/{zid}/0/1/MP/%/%gimbal/imu_node/%gimbal%imu%data_raw/sensor_msgs::msg::dds_::Imu_/"
                f"{graph.IMU.rihs01}/::,5:,:,:,,"
            )
            assert pub.token_key in keys
            msg = cdr.encode_string("x")
            # a publisher whose subscriber is not matched yet can drop the first puts: wait for matching
            deadline = time.monotonic() + 10
            while not got.items and time.monotonic() < deadline:
                pub.put(msg)
                time.sleep(0.05)
            first = pub.seq
            t0 = time.time_ns()
            for _ in range(50):
                pub.put(msg)
            items = got.wait(
                1,
                pred=lambda it: graph.parse_attachment(it[-1].attachment.to_bytes())[0] == first + 50,
            )
            seqs = [graph.parse_attachment(s.attachment.to_bytes()) for s in items]
            tail = [s for s in seqs if s[0] > first]
            assert [s[0] for s in tail] == list(range(first + 1, first + 51))
            assert all(s[2] == pub.gid for s in tail)
            assert all(t0 <= s[1] <= time.time_ns() for s in tail)
            assert (
                str(items[-1].key_expr)
                == f"7/gimbal/imu/data_raw/sensor_msgs::msg::dds_::Imu_/{graph.IMU.rihs01}"
            )
        # closing the node removes its tokens
        tokens.wait(0, pred=lambda items: any(s.kind == zenoh.SampleKind.DELETE for s in items))
        assert any(
            s.kind == zenoh.SampleKind.DELETE and str(s.key_expr) == pub.token_key for s in tokens.items
        )
    finally:
        lsub.undeclare()
        sub.undeclare()


def test_client_mode_without_router_is_a_clear_error():
    import socket

    from gimbalkit.errors import DeviceError

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    settings = SessionSettings(mode="client", connect=(f"tcp/127.0.0.1:{port}",))
    with pytest.raises(DeviceError, match="client session"):
        Node("x", settings).open()


def test_default_session_is_loopback_and_local_router():
    s = SessionSettings()
    assert s.connect == ("tcp/localhost:7447",) and s.listen == ("tcp/127.0.0.1:0",)
    cfg = s.zenoh_config()
    assert cfg.get_json("scouting/multicast/enabled") == "false"
    assert "127.0.0.1" in cfg.get_json("listen/endpoints")


def test_without_zenoh_the_error_says_how_to_install(monkeypatch):
    import sys

    from gimbalkit.ros2.node import Ros2Unavailable

    monkeypatch.setitem(sys.modules, "zenoh", None)  # import zenoh -> ImportError
    with pytest.raises(Ros2Unavailable, match=r"pip install 'gimbalkit\[ros2\]'"):
        Node("x").open()
