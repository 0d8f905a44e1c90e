"""A rig on the ROS 2 graph: what ``gimbalkit run`` and ``gimbalkit demo`` attach.

>>> with Rig.from_config(cfg) as rig, rig_on_graph(rig) as observers:   # doctest: +SKIP
...     rig.run(duration=10.0, observers=observers)

:func:`rig_on_graph` does nothing (yields no observers) unless ``[ros2] enabled = true``.
Otherwise it opens a node named ``gimbalkit`` in the configured namespace, wraps the
rig's source in a :class:`~gimbalkit.devices.sample_tap.SampleTap` (every sample published as
``imu/data_raw`` and ``imu/mag``) and yields the loop observers that publish the rig's
state (:class:`~gimbalkit.ros2.topics.RigObserver`) and, with ``[ros2] targets = true``,
take targets and modes from the graph (:class:`~gimbalkit.ros2.targets.TargetCommands`).
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Callable, Iterator

from gimbalkit.devices.sample_tap import SampleTap
from gimbalkit.ros2.node import Node
from gimbalkit.ros2.settings import Ros2Settings
from gimbalkit.ros2.topics import EpochClock, Outbox, RigObserver, SamplePublisher

log = logging.getLogger(__name__)


@contextlib.contextmanager
def rig_on_graph(
    rig,
    settings: Ros2Settings | None = None,
    pointing_error: Callable[[], float] | None = None,
    session=None,
) -> Iterator[list]:
    """Publish an opened :class:`~gimbalkit.control.rig.Rig` (and take targets) while inside.

    Parameters
    ----------
    rig : Rig
        Opened; its ``source`` is wrapped for the duration.
    settings : Ros2Settings, optional
        Default the rig config's ``[ros2]`` table.
    pointing_error : callable, optional
        ``() -> rad`` the true pointing error, published as ``pointing_error`` (the demo).
    session : zenoh.Session, optional
        Share an open session (tests).

    Yields
    ------
    list of callable
        Observers for :meth:`Rig.run` / :meth:`Rig.loop` (empty when publishing is off).
    """
    settings = settings if settings is not None else rig.cfg.ros2
    if settings is None or not settings.enabled:
        yield []
        return
    node = Node("gimbalkit", settings.session, session=session).open()
    inner = rig.source
    outbox = Outbox()  # encoding and puts off the loop's thread
    try:
        clock = EpochClock()
        publisher = SamplePublisher(node, rates=settings.rates, clock=clock, outbox=outbox)
        tap = SampleTap(inner, listeners=[publisher.publish])
        rig.source = tap
        observers: list = []
        if settings.targets:
            from gimbalkit.ros2.targets import TargetCommands

            observers.append(
                TargetCommands(
                    node,
                    timeout=settings.target_timeout,
                    position=rig.cfg.mode_params.get("position", (0, 0, 0)),
                )
            )
        observers.append(
            RigObserver(
                node,
                rig.cfg.rig_model(),
                rig.cfg.joint_names,
                rates=settings.rates,
                clock=clock,
                tap=tap,
                pointing_error=pointing_error,
                outbox=outbox,
            )
        )
        yield observers
    finally:
        if rig.source is not None:
            rig.source = inner
        outbox.close()
        if outbox.dropped:
            log.warning("ROS 2: %d messages dropped (the publishing queue was full)", outbox.dropped)
        node.close()


__all__ = ["rig_on_graph"]
