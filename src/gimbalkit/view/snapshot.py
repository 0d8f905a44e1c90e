"""What the view publishes about one instant: a :class:`Snapshot`, copied on the loop thread.

The loop (or ``record``, or ``replay``) only fills a snapshot with floats and tuples it
already has and hands it to the :class:`~gimbalkit.view.publisher.ViewPublisher`; every
conversion to messages happens on the publisher's thread.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from gimbalkit.devices.sample import Sample


@dataclass(slots=True)
class Event:
    """One loop event for the ``/events`` log channel.

    Attributes
    ----------
    t : float
        When, s (the loop's clock).
    level : str
        ``"info"``, ``"warning"`` or ``"error"``.
    text : str
        What happened (a failsafe's reason and action, a servo fault, a mode change).
    """

    t: float
    level: str
    text: str


@dataclass(slots=True)
class Snapshot:
    """The rig's state at one instant, as plain floats (units of the library: rad, s).

    Attributes
    ----------
    t : float
        The instant, s: the loop's cycle time (live), the sample's time (record, replay).
    due : frozenset of str
        The topics this snapshot is to be published on (decided by the decimators).
    sample : Sample or None
        The latest (calibrated) IMU sample.
    q : tuple of 4 floats or None
        The filter's sensor-to-world estimate ``[w, x, y, z]``.
    gyro_bias : tuple of 3 floats or None
        rad/s, sensor frame.
    at_rest, mag_disturbed : bool or None
        The filter's flags (None when the filter has no such flag).
    command, present : tuple of 2 floats or None
        Rig joint commands and the servos' present positions (pan, tilt), rad.
    target, commanded : tuple of 3 floats or None
        The mode's target direction and the trajectory's commanded direction, world frame.
    servo_errors : int
    holding : bool
    compute_s : float or None
        The previous cycle's compute time, s.
    period_s : float or None
        Time between this cycle and the previous one, s.
    deadline_misses, cycles : int
    pointing_error_deg : float or None
        The true pointing error (demo only).
    true_camera : tuple of 4 floats or None
        The simulator's true ``q_WC`` (demo only).
    events : list of Event
    """

    t: float
    due: frozenset = frozenset()
    sample: Sample | None = None
    q: tuple | None = None
    gyro_bias: tuple | None = None
    at_rest: bool | None = None
    mag_disturbed: bool | None = None
    command: tuple | None = None
    present: tuple | None = None
    target: tuple | None = None
    commanded: tuple | None = None
    servo_errors: int = 0
    holding: bool = False
    compute_s: float | None = None
    period_s: float | None = None
    deadline_misses: int = 0
    cycles: int = 0
    pointing_error_deg: float | None = None
    true_camera: tuple | None = None
    events: list = field(default_factory=list)


__all__ = ["Event", "Snapshot"]
