"""A ROS 2 node without ROS: one Zenoh session with rmw_zenoh's graph tokens and attachments.

>>> from gimbalkit.ros2.node import Node, SessionSettings             # doctest: +SKIP
>>> with Node("imu_driver", SessionSettings(namespace="/gimbal")) as node:
...     pub = node.publisher("imu/data_raw", IMU)
...     pub.put(encode_imu(msg))

``eclipse-zenoh`` (the ``ros2`` extra) is imported only when a node opens; without it
:class:`Ros2Unavailable` says how to install it. Like a ROS node under rmw_zenoh
(``DEFAULT_RMW_ZENOH_SESSION_CONFIG.json5`` of rmw_zenoh_cpp Jazzy), a node runs in
``peer`` mode, connects to a router at ``tcp/localhost:7447``, listens on loopback only
(``tcp/127.0.0.1:0``: an OS-chosen port) and has multicast scouting off; other hosts are
reached only through endpoints given explicitly.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from gimbalkit.errors import ConfigError, DeviceError, GimbalkitError
from gimbalkit.ros2.graph import (
    DEFAULT_QOS,
    MessageType,
    Qos,
    attachment,
    check_domain,
    data_key,
    endpoint_token,
    entity_gid,
    node_token,
    parse_attachment,
    topic_name,
)

#: rmw_zenoh's default router endpoint.
DEFAULT_CONNECT = ("tcp/localhost:7447",)
#: A peer's own listener: loopback, any free port.
DEFAULT_LISTEN = ("tcp/127.0.0.1:0",)
MODES = ("peer", "client")


class Ros2Unavailable(ConfigError):
    """The ``ros2`` extra (eclipse-zenoh) is not installed."""


def import_zenoh():
    """The ``zenoh`` module; :class:`Ros2Unavailable` with the install command when missing."""
    try:
        import zenoh
    except ImportError:
        raise Ros2Unavailable(
            "ROS 2 support needs the eclipse-zenoh package: pip install 'gimbalkit[ros2]'"
        ) from None
    return zenoh


@dataclass(frozen=True)
class SessionSettings:
    """Where a node lives on the ROS 2 graph and how its Zenoh session connects.

    Attributes
    ----------
    domain : int
        ``ROS_DOMAIN_ID`` (0..232).
    namespace : str
        Node namespace; relative topics are resolved under it (default ``/gimbal``).
    mode : {"peer", "client"}
        Zenoh mode: ``peer`` (like a ROS node) or ``client`` (everything through the router).
    connect : tuple of str
        Zenoh endpoints to connect to (default the local router ``tcp/localhost:7447``).
    listen : tuple of str
        Endpoints a peer listens on (default loopback only; ignored in client mode).
    """

    domain: int = 0
    namespace: str = "/gimbal"
    mode: str = "peer"
    connect: tuple = DEFAULT_CONNECT
    listen: tuple = DEFAULT_LISTEN

    def __post_init__(self):
        check_domain(self.domain)
        if self.mode not in MODES:
            raise ConfigError(f"zenoh mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if self.namespace not in ("", "/"):
            topic_name("/", self.namespace)
        for ep in (*self.connect, *self.listen):
            if not isinstance(ep, str) or "/" not in ep:
                raise ConfigError(
                    f"zenoh endpoint {ep!r} must look like PROTO/ADDRESS:PORT, e.g. tcp/10.0.0.2:7447"
                )

    @property
    def ros_namespace(self) -> str:
        """The namespace as ROS writes it: ``/`` or ``/a/b``."""
        ns = self.namespace.strip("/")
        return f"/{ns}" if ns else "/"

    def zenoh_config(self):
        """The ``zenoh.Config`` of this session (multicast scouting off)."""
        zenoh = import_zenoh()
        cfg = zenoh.Config()
        cfg.insert_json5("mode", json.dumps(self.mode))
        cfg.insert_json5("scouting/multicast/enabled", "false")
        cfg.insert_json5("connect/endpoints", json.dumps(list(self.connect)))
        cfg.insert_json5("listen/endpoints", json.dumps(list(self.listen) if self.mode == "peer" else []))
        return cfg


def declare_endpoint(node: Node, kind: str, topic: str, mtype: MessageType, qos: Qos, eid: int):
    """Where a publisher (``kind`` ``"MP"``) or a subscription (``"MS"``) lives on the graph.

    Parameters
    ----------
    node : Node
        The open node that owns the endpoint.
    kind : {"MP", "MS"}
        rmw_zenoh's entity kind of the liveliness token.
    topic : str
        Topic, relative to the node's namespace or absolute.
    mtype : MessageType
    qos : Qos
    eid : int
        The endpoint's id within the node.

    Returns
    -------
    topic, key, token_key : str
        The fully qualified topic name, its Zenoh data key and the endpoint's liveliness
        token key.
    """
    ns = node.settings.ros_namespace
    full = topic_name(ns, topic)
    key = data_key(node.settings.domain, full, mtype)
    token = endpoint_token(
        kind, node.settings.domain, node.zid, node.nid, eid, ns, node.name, full, mtype, qos
    )
    return full, key, token


class Publisher:
    """One ROS 2 publisher: its data key, its ``MP`` token, a sequence counter and its GID.

    Each :meth:`put` carries rmw_zenoh's 33-byte attachment with the next sequence number
    (1, 2, ...), the source time (ns, Unix epoch) and the GID.
    """

    def __init__(self, node: Node, topic: str, mtype: MessageType, qos: Qos, eid: int):
        self.node = node
        self.mtype = mtype
        self.qos = qos
        self.topic, self.key, self.token_key = declare_endpoint(node, "MP", topic, mtype, qos, eid)
        self.gid = entity_gid(self.token_key)
        self.seq = 0
        self.published = 0
        zenoh = import_zenoh()
        self._pub = node.session.declare_publisher(
            self.key,
            reliability=zenoh.Reliability.RELIABLE if qos.reliable else zenoh.Reliability.BEST_EFFORT,
            congestion_control=zenoh.CongestionControl.DROP,
        )
        self._token = node.session.liveliness().declare_token(self.token_key)
        self._lock = threading.Lock()

    def put(self, payload: bytes, t_ns: int | None = None) -> int:
        """Publish CDR ``payload``; returns its sequence number.

        Parameters
        ----------
        payload : bytes
            The CDR message with its encapsulation header.
        t_ns : int, optional
            Source timestamp for the attachment, ns since the Unix epoch (default now).
        """
        with self._lock:
            self.seq += 1
            seq = self.seq
            self._pub.put(
                payload, attachment=attachment(seq, time.time_ns() if t_ns is None else t_ns, self.gid)
            )
            self.published += 1
        return seq

    def close(self) -> None:
        """Undeclare the token and the publisher. Safe to call twice."""
        tok, pub, self._token, self._pub = self._token, self._pub, None, None
        if tok is not None:
            tok.undeclare()
        if pub is not None:
            pub.undeclare()


@dataclass
class Received:
    """One received message: its CDR payload and attachment fields."""

    key: str
    payload: bytes
    seq: int | None = None
    source_ns: int | None = None
    gid: bytes | None = None
    extra: dict = field(default_factory=dict)


class Subscription:
    """A ROS 2 subscription: a Zenoh subscriber on the data key (any publisher) and an ``MS`` token."""

    def __init__(
        self,
        node: Node,
        topic: str,
        mtype: MessageType,
        callback: Callable[[Received], None],
        qos: Qos,
        eid: int,
    ):
        self.topic, self.key, self.token_key = declare_endpoint(node, "MS", topic, mtype, qos, eid)
        self.bad_attachments = 0

        def on_sample(sample) -> None:
            att = sample.attachment
            seq = src = gid = None
            if att is not None:
                try:
                    seq, src, gid = parse_attachment(att.to_bytes())
                except GimbalkitError:
                    self.bad_attachments += 1
            callback(Received(str(sample.key_expr), sample.payload.to_bytes(), seq, src, gid))

        self._sub = node.session.declare_subscriber(self.key, on_sample)
        self._token = node.session.liveliness().declare_token(self.token_key)

    def close(self) -> None:
        """Undeclare the token and the subscriber. Safe to call twice."""
        tok, sub, self._token, self._sub = self._token, self._sub, None, None
        if tok is not None:
            tok.undeclare()
        if sub is not None:
            sub.undeclare()


class Node:
    """A ROS 2 node on Zenoh: a session, its ``NN`` token, publishers and subscriptions.

    Parameters
    ----------
    name : str
        Node name (``ros2 node list`` shows ``<namespace>/<name>``).
    settings : SessionSettings
    session : zenoh.Session, optional
        Share an open session (not closed by this node); default: open one.
    """

    def __init__(self, name: str = "gimbalkit", settings: SessionSettings | None = None, session=None):
        self.settings = settings or SessionSettings()
        topic_name("/", name)
        if "/" in name:
            raise ConfigError(f"node name {name!r} may not contain '/'")
        self.name = name
        self.session = session
        self._own_session = session is None
        self.zid = ""
        self.nid = 0
        self._next_id = 0
        self._token = None
        self._entities: list = []

    def open(self) -> Node:
        """Open the Zenoh session and declare the node token; returns ``self``.

        Raises
        ------
        DeviceError
            The session did not open (in client mode: no router at the endpoints).
        """
        zenoh = import_zenoh()
        if self.session is None:
            try:
                self.session = zenoh.open(self.settings.zenoh_config())
            except zenoh.ZError as exc:
                where = ", ".join(self.settings.connect) or "no endpoint"
                raise DeviceError(
                    f"cannot open a Zenoh {self.settings.mode} session (connect: {where}; "
                    f"listen: {', '.join(self.settings.listen)}): {exc}"
                ) from None
        self.zid = str(self.session.zid())
        self.nid = self._new_id()
        self._token = self.session.liveliness().declare_token(
            node_token(self.settings.domain, self.zid, self.nid, self.settings.ros_namespace, self.name)
        )
        return self

    @property
    def token_key(self) -> str:
        """This node's liveliness token."""
        return node_token(self.settings.domain, self.zid, self.nid, self.settings.ros_namespace, self.name)

    def _new_id(self) -> int:
        i = self._next_id
        self._next_id += 1
        return i

    def _check_open(self) -> None:
        if self.session is None:
            raise RuntimeError("ROS 2 node used before open()")

    def publisher(self, topic: str, mtype: MessageType, qos: Qos = DEFAULT_QOS) -> Publisher:
        """Declare a publisher of ``mtype`` on ``topic`` (relative to the namespace)."""
        self._check_open()
        pub = Publisher(self, topic, mtype, qos, self._new_id())
        self._entities.append(pub)
        return pub

    def subscribe(
        self, topic: str, mtype: MessageType, callback: Callable[[Received], None], qos: Qos = DEFAULT_QOS
    ) -> Subscription:
        """Subscribe to ``topic``; ``callback(Received)`` runs on Zenoh's thread per message."""
        self._check_open()
        sub = Subscription(self, topic, mtype, callback, qos, self._new_id())
        self._entities.append(sub)
        return sub

    def close(self) -> None:
        """Undeclare everything, then close the session if this node opened it."""
        for ent in reversed(self._entities):
            ent.close()
        self._entities.clear()
        tok, self._token = self._token, None
        if tok is not None:
            tok.undeclare()
        if self._own_session and self.session is not None:
            self.session.close()
            self.session = None

    def __enter__(self) -> Node:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()


def router_session(endpoints: Sequence[str]):
    """A Zenoh session in router mode listening on ``endpoints`` (a stand-in for ``rmw_zenohd``
    in tests and benchmarks; multicast scouting off)."""
    zenoh = import_zenoh()
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps("router"))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("listen/endpoints", json.dumps(list(endpoints)))
    cfg.insert_json5("connect/endpoints", "[]")
    return zenoh.open(cfg)


__all__ = [
    "DEFAULT_CONNECT",
    "DEFAULT_LISTEN",
    "MODES",
    "Node",
    "Publisher",
    "Received",
    "Ros2Unavailable",
    "SessionSettings",
    "Subscription",
    "declare_endpoint",
    "import_zenoh",
    "router_session",
]
