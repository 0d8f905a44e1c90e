"""The ``[ros2]`` table of ``rig.toml``: whether and how the rig appears on a ROS 2 graph.

.. code-block:: toml

    [ros2]
    enabled = true
    domain_id = 0              # ROS_DOMAIN_ID
    namespace = "/gimbal"
    mode = "peer"              # or "client"
    connect = ["tcp/localhost:7447"]
    listen = ["tcp/127.0.0.1:0"]
    targets = false            # accept target/* and mode from the graph
    target_timeout_s = 1.0
    [ros2.rates]               # Hz; 0 = every sample / every cycle
    imu = 0
    joint_states = 50
    tf = 50

Parsing needs no Zenoh: the config loads on machines without the ``ros2`` extra.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from gimbalkit.errors import ConfigError
from gimbalkit.ros2.node import DEFAULT_CONNECT, DEFAULT_LISTEN, MODES, SessionSettings

#: Topics whose publishing rate is configurable, and their defaults (Hz; 0 = unthrottled).
RATE_TOPICS = {
    "imu": 0.0,
    "mag": 0.0,
    "orientation": 0.0,
    "joint_states": 50.0,
    "tf": 50.0,
    "pointing_error": 10.0,
}
KEYS = {
    "enabled",
    "domain_id",
    "namespace",
    "mode",
    "connect",
    "listen",
    "targets",
    "target_timeout_s",
    "rates",
}


@dataclass(frozen=True)
class Ros2Settings:
    """A validated ``[ros2]`` table.

    Attributes
    ----------
    enabled : bool
        Publish the rig on the graph (default off).
    session : SessionSettings
        Domain, namespace, mode, endpoints.
    targets : bool
        Accept ``target/point``, ``target/direction``, ``target/orientation`` and ``mode``
        from the graph (default off: commands that move servos must be enabled).
    target_timeout : float
        s after which a received target is stale and ignored.
    rates : dict
        Topic group -> maximum publishing rate, Hz (0 = every sample / cycle).
    """

    enabled: bool = False
    session: SessionSettings = field(default_factory=SessionSettings)
    targets: bool = False
    target_timeout: float = 1.0
    rates: dict = field(default_factory=lambda: dict(RATE_TOPICS))


def _endpoints(value, key: str, where: str) -> tuple:
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise ConfigError(
            f'{where}: ros2.{key} = {value!r}: expected a list of endpoints, e.g. ["tcp/10.0.0.2:7447"]'
        )
    return tuple(value)


def parse_ros2(tbl: dict, where: str = "rig.toml") -> Ros2Settings:
    """Validate the ``[ros2]`` table (as parsed by tomllib).

    Raises
    ------
    ConfigError
        Naming ``ros2.<key>``, its value and what is allowed.
    """
    if not isinstance(tbl, dict):
        raise ConfigError(f"{where}: ros2 = {tbl!r}: expected a table")
    unknown = sorted(set(tbl) - KEYS)
    if unknown:
        raise ConfigError(
            f"{where}: unknown key 'ros2.{unknown[0]}'; allowed in [ros2]: {', '.join(sorted(KEYS))}"
        )

    def boolean(key: str, default: bool) -> bool:
        v = tbl.get(key, default)
        if not isinstance(v, bool):
            raise ConfigError(f"{where}: ros2.{key} = {v!r}: expected true or false")
        return v

    domain = tbl.get("domain_id", 0)
    mode = tbl.get("mode", "peer")
    if mode not in MODES:
        raise ConfigError(f"{where}: ros2.mode = {mode!r}: allowed: {', '.join(MODES)}")
    namespace = tbl.get("namespace", "/gimbal")
    if not isinstance(namespace, str):
        raise ConfigError(f'{where}: ros2.namespace = {namespace!r}: expected a text like "/gimbal"')
    try:
        session = SessionSettings(
            domain=domain,
            namespace=namespace,
            mode=mode,
            connect=_endpoints(tbl.get("connect", list(DEFAULT_CONNECT)), "connect", where),
            listen=_endpoints(tbl.get("listen", list(DEFAULT_LISTEN)), "listen", where),
        )
    except ConfigError as exc:
        raise ConfigError(f"{where}: [ros2]: {exc}") from None
    timeout = tbl.get("target_timeout_s", 1.0)
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not (0 < timeout < math.inf):
        raise ConfigError(f"{where}: ros2.target_timeout_s = {timeout!r}: expected a number of seconds > 0")
    rates = dict(RATE_TOPICS)
    given = tbl.get("rates", {})
    if not isinstance(given, dict):
        raise ConfigError(f"{where}: ros2.rates = {given!r}: expected a table of topic = Hz")
    for key, hz in given.items():
        if key not in RATE_TOPICS:
            raise ConfigError(
                f"{where}: unknown key 'ros2.rates.{key}'; allowed: {', '.join(sorted(RATE_TOPICS))}"
            )
        if isinstance(hz, bool) or not isinstance(hz, (int, float)) or not (0 <= hz < math.inf):
            raise ConfigError(f"{where}: ros2.rates.{key} = {hz!r}: expected Hz >= 0 (0 = every sample)")
        rates[key] = float(hz)
    return Ros2Settings(
        enabled=boolean("enabled", False),
        session=session,
        targets=boolean("targets", False),
        target_timeout=float(timeout),
        rates=rates,
    )


__all__ = ["KEYS", "RATE_TOPICS", "Ros2Settings", "parse_ros2"]
