"""The live Foxglove view of a rig: ``--view`` on ``demo``, ``run``, ``record`` and ``replay``.

A :class:`~gimbalkit.view.session.ViewSession` starts the Foxglove SDK's WebSocket server
(loopback by default) and, beside a ``--log``, an MCAP file of the same channels; the
control loop feeds it through a loop observer (:class:`~gimbalkit.view.loop_view.LoopView`)
that copies a snapshot of its state when a channel is due, and a publisher thread
(:class:`~gimbalkit.view.publisher.ViewPublisher`) turns snapshots into messages — the loop
never encodes, never waits, and drops a snapshot rather than block.

Modules: :mod:`~gimbalkit.view.channels` (topics, schemas, rates),
:mod:`~gimbalkit.view.snapshot`, :mod:`~gimbalkit.view.messages` (snapshots to messages,
the transform tree from :mod:`gimbalkit.control.kinematics`),
:mod:`~gimbalkit.view.publisher`, :mod:`~gimbalkit.view.loop_view`,
:mod:`~gimbalkit.view.session`, :mod:`~gimbalkit.view.address`,
:mod:`~gimbalkit.view.layout` (the shipped Foxglove layout).

``foxglove-sdk`` is the optional ``view`` extra (``pip install 'gimbalkit[view]'``),
imported only when a session starts.
"""

from gimbalkit.view.address import DEFAULT_HOST, DEFAULT_PORT, parse_address
from gimbalkit.view.channels import RATES_HZ, TOPICS
from gimbalkit.view.session import ViewSession, ViewUnavailable, view_log_path

__all__ = [
    "DEFAULT_HOST",
    "DEFAULT_PORT",
    "RATES_HZ",
    "TOPICS",
    "ViewSession",
    "ViewUnavailable",
    "parse_address",
    "view_log_path",
]
