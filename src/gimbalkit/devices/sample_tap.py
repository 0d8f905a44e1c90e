"""A source wrapper that sees every sample the control loop reads.

The live view keeps the latest sample for its channels; the ROS 2 bridge also publishes
each one as ``imu/data_raw``. Both wrap the rig's source in one :class:`SampleTap`, the
ROS 2 bridge with its publisher as a listener.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from gimbalkit.devices.sample import Sample
from gimbalkit.devices.source import Source, SourceWrapper


class SampleTap(SourceWrapper):
    """A source passing every sample on unchanged, keeping the latest one and handing each
    to its listeners on the way.

    Parameters
    ----------
    source : Source
        The wrapped source (opened or not); ``info``, ``counters`` and every other
        attribute are its own.
    listeners : iterable of callables, optional
        ``listener(sample)`` for every sample, in order, on the thread that reads (the
        loop's): each must only enqueue, never block.

    Attributes
    ----------
    last : Sample or None
        The latest sample read (None before the first).
    """

    def __init__(self, source: Source, listeners: Iterable[Callable[[Sample], object]] = ()) -> None:
        super().__init__(source)
        self.listeners = list(listeners)
        self.last: Sample | None = None

    def open(self) -> SampleTap:
        super().open()
        return self

    def read(self, timeout: float | None = None) -> list:
        """The wrapped source's ``read``; each sample goes to the listeners, the last is kept."""
        batch = self.inner.read(timeout)
        for s in batch:
            for listener in self.listeners:
                listener(s)
        if batch:
            self.last = batch[-1]
        return batch


__all__ = ["SampleTap"]
