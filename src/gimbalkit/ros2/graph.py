"""rmw_zenoh's naming on the wire: data key expressions, liveliness tokens, attachments.

Facts from the rmw_zenoh_cpp Jazzy release 0.2.10 source (``src/detail/liveliness_utils.cpp``,
``attachment_helpers.cpp``, ``rmw_publisher_data.cpp``) and its design document
(github.com/ros2/rmw_zenoh ``docs/design.md``):

- data key: ``<domain>/<topic without leading/trailing '/'>/<pkg>::msg::dds_::<Name>_/<RIHS01 hash>``;
- node token: ``@ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/<enclave>/<namespace>/<node>``;
- publisher token: ``@ros2_lv/<domain>/<zid>/<nid>/<eid>/MP/<enclave>/<namespace>/<node>``
  ``/<topic>/<type>/<hash>/<qos>``,
  every ``/`` inside a name replaced by ``%`` and an empty (root) name written ``%``;
- attachment (Jazzy ≥ 0.2.4): int64 LE sequence number (1, 2, ... per publisher), int64 LE
  source timestamp (ns since the Unix epoch), ``0x10``, the 16-byte publisher GID (33 bytes).

The RIHS01 type hashes (ROS 2 REP-2011) are the
values ``rosbags`` 0.11.9 computes for its Jazzy store (the algorithm of
``rosidl_generator_type_description``); ``std_msgs/String``'s equals the design
document's example and ``tf2_msgs/TFMessage``'s a published ``ros2 topic info -v``.
"""

from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass

from gimbalkit.errors import ConfigError, ProtocolError

#: The hermetic admin space of rmw_zenoh's graph.
ADMIN_SPACE = "@ros2_lv"
#: ``/`` inside a name chunk of a liveliness token.
SLASH_REPLACEMENT = "%"
#: Attachment length of the positional format (Jazzy ≥ 0.2.4, Kilted, Rolling).
ATTACHMENT_SIZE = 33


@dataclass(frozen=True)
class MessageType:
    """One ROS 2 message type: its name, DDS name and RIHS01 hash."""

    name: str
    rihs01: str

    @property
    def dds_name(self) -> str:
        """``pkg::msg::dds_::Name_`` (rmw_zenoh ``type_support_common.cpp``)."""
        pkg, kind, leaf = self.name.split("/")
        return f"{pkg}::{kind}::dds_::{leaf}_"


def _t(name: str, digest: str) -> MessageType:
    return MessageType(name, "RIHS01_" + digest)


IMU = _t("sensor_msgs/msg/Imu", "7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b")
MAGNETIC_FIELD = _t(
    "sensor_msgs/msg/MagneticField", "e80f32f56a20486c9923008fc1a1db07bbb273cbbf6a5b3bfa00835ee00e4dff"
)
JOINT_STATE = _t(
    "sensor_msgs/msg/JointState", "a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
)
TF_MESSAGE = _t("tf2_msgs/msg/TFMessage", "e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087")
POINT_STAMPED = _t(
    "geometry_msgs/msg/PointStamped", "4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897"
)
QUATERNION_STAMPED = _t(
    "geometry_msgs/msg/QuaternionStamped", "381add86c6c3160644d228ca342182c7fd6c7fab11c7a85ad817a9cc22dbac6e"
)
VECTOR3_STAMPED = _t(
    "geometry_msgs/msg/Vector3Stamped", "d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a"
)
FLOAT64 = _t("std_msgs/msg/Float64", "705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a")
STRING = _t("std_msgs/msg/String", "df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18")

#: Every type gimbalkit publishes or subscribes, by ROS name.
TYPES: dict[str, MessageType] = {
    t.name: t
    for t in (
        IMU,
        MAGNETIC_FIELD,
        JOINT_STATE,
        TF_MESSAGE,
        POINT_STAMPED,
        QUATERNION_STAMPED,
        VECTOR3_STAMPED,
        FLOAT64,
        STRING,
    )
}


def check_domain(domain: int) -> int:
    """A ROS domain id (0-232, the range ROS 2 documents for ``ROS_DOMAIN_ID``); ConfigError otherwise."""
    if isinstance(domain, bool) or not isinstance(domain, int) or not 0 <= domain <= 232:
        raise ConfigError(f"ROS domain id must be an integer 0..232, got {domain!r}")
    return domain


def topic_name(namespace: str, topic: str) -> str:
    """The fully qualified name ``/namespace/topic`` (a topic starting with ``/`` is absolute).

    Raises
    ------
    ConfigError
        Empty chunks (``//``), characters ROS names do not allow (only ``[A-Za-z0-9_/]``).
    """
    if topic.startswith("/"):
        full = topic
    else:
        ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
        full = f"{ns}/{topic}"
    full = full.rstrip("/") or "/"
    body = full.strip("/")
    if not body or any(not part for part in body.split("/")):
        raise ConfigError(f"ROS name {full!r} has an empty part")
    bad = sorted({c for c in body if not (c.isascii() and (c.isalnum() or c in "_/"))})
    if bad:
        raise ConfigError(f"ROS name {full!r}: characters {''.join(bad)!r} are not allowed (A-Z a-z 0-9 _ /)")
    if any(part[0].isdigit() for part in body.split("/")):
        raise ConfigError(f"ROS name {full!r}: a name part may not start with a digit")
    return full


def data_key(domain: int, fq_topic: str, mtype: MessageType) -> str:
    """The Zenoh key expression of a topic's data (rmw_zenoh ``TopicInfo``)."""
    return f"{check_domain(domain)}/{fq_topic.strip('/')}/{mtype.dds_name}/{mtype.rihs01}"


def mangle(name: str) -> str:
    """A name as a token chunk: every ``/`` replaced by ``%`` (the root ``/`` becomes ``%``)."""
    return name.replace("/", SLASH_REPLACEMENT) if name else SLASH_REPLACEMENT


@dataclass(frozen=True)
class Qos:
    """The QoS a publisher declares (only what gimbalkit uses).

    Attributes
    ----------
    reliable : bool
        RELIABLE (True) or BEST_EFFORT.
    transient_local : bool
        TRANSIENT_LOCAL durability (else VOLATILE).
    depth : int
        KEEP_LAST depth.
    """

    reliable: bool = True
    transient_local: bool = False
    depth: int = 10

    def keyexpr(self) -> str:
        """The compact QoS chunk of rmw_zenoh (``qos_to_keyexpr``): defaults left empty.

        rmw_zenoh's defaults are RELIABLE, VOLATILE, KEEP_LAST depth 42, infinite deadline,
        lifespan and lease, AUTOMATIC liveliness; only the differing fields are written:
        ``<rel>:<dur>:<hist>,<depth>:<deadline>:<lifespan>:<liveliness>``.
        """
        rel = "" if self.reliable else "2"
        dur = "1" if self.transient_local else ""
        depth = "" if self.depth == 42 else str(int(self.depth))
        return f"{rel}:{dur}:,{depth}:,:,:,,"


#: The IMU topics' QoS: reliable, volatile, depth 5. ROS drivers often offer
#: ``rclcpp::SensorDataQoS`` (best effort, depth 5), but on Zenoh 1.10 best-effort samples
#: showed tens of ms of p99 latency on loopback (benchmarks/ros2.py) and Zenoh matches any
#: publisher with any subscription whatever their QoS, so best-effort subscribers get these.
SENSOR_QOS = Qos(reliable=True, depth=5)
#: ``rclcpp::SensorDataQoS``: best effort, depth 5 (REP-2003, "Sensor data").
BEST_EFFORT_QOS = Qos(reliable=False, depth=5)
#: The default ``rclcpp::QoS(10)``: reliable, volatile, depth 10.
DEFAULT_QOS = Qos()


def node_token(domain: int, zid: str, nid: int, namespace: str, node: str, enclave: str = "") -> str:
    """The liveliness token of a node (entity ``NN``; ``nid`` in both id chunks)."""
    return (
        f"{ADMIN_SPACE}/{check_domain(domain)}/{zid}/{nid}/{nid}/NN/"
        f"{mangle(enclave)}/{mangle(namespace)}/{mangle(node)}"
    )


def endpoint_token(
    kind: str,
    domain: int,
    zid: str,
    nid: int,
    eid: int,
    namespace: str,
    node: str,
    fq_topic: str,
    mtype: MessageType,
    qos: Qos,
    enclave: str = "",
) -> str:
    """The liveliness token of a publisher (``kind="MP"``) or subscription (``"MS"``)."""
    if kind not in ("MP", "MS"):
        raise ValueError(f"endpoint kind must be MP or MS, got {kind!r}")
    return (
        f"{ADMIN_SPACE}/{check_domain(domain)}/{zid}/{nid}/{eid}/{kind}/{mangle(enclave)}/"
        f"{mangle(namespace)}/{mangle(node)}/{mangle(fq_topic)}/{mtype.dds_name}/{mtype.rihs01}/{qos.keyexpr()}"
    )


def entity_gid(token: str) -> bytes:
    """A 16-byte entity GID derived from the entity's token.

    rmw_zenoh takes XXH3-128 of the token; ROS uses the GID only as an identity (matching
    samples to a publisher, counting lost messages per GID), so a different 128-bit hash
    of the same unique string serves: BLAKE2b-128 from the standard library.
    """
    return hashlib.blake2b(token.encode("utf-8"), digest_size=16).digest()


def attachment(seq: int, t_ns: int, gid: bytes) -> bytes:
    """The 33-byte attachment: int64 LE seq, int64 LE source time (ns), 0x10, GID."""
    if len(gid) != 16:
        raise ValueError(f"a GID has 16 bytes, got {len(gid)}")
    return struct.pack("<qqB", seq, t_ns, 16) + gid


def parse_attachment(data: bytes) -> tuple[int, int, bytes]:
    """``(seq, source time ns, gid)`` of a 33-byte attachment; ProtocolError otherwise."""
    data = bytes(data)
    if len(data) < ATTACHMENT_SIZE or data[16] != 16:
        raise ProtocolError(
            f"rmw_zenoh attachment must be {ATTACHMENT_SIZE} bytes (seq, timestamp, 0x10, GID); "
            f"got {len(data)} bytes {data[:20].hex(' ')}"
        )
    seq, t_ns, _ = struct.unpack_from("<qqB", data, 0)
    return seq, t_ns, data[17:33]


__all__ = [
    "ADMIN_SPACE",
    "ATTACHMENT_SIZE",
    "DEFAULT_QOS",
    "FLOAT64",
    "IMU",
    "JOINT_STATE",
    "MAGNETIC_FIELD",
    "MessageType",
    "POINT_STAMPED",
    "QUATERNION_STAMPED",
    "Qos",
    "SENSOR_QOS",
    "BEST_EFFORT_QOS",
    "STRING",
    "TF_MESSAGE",
    "TYPES",
    "VECTOR3_STAMPED",
    "attachment",
    "check_domain",
    "data_key",
    "endpoint_token",
    "entity_gid",
    "mangle",
    "node_token",
    "parse_attachment",
    "topic_name",
]
