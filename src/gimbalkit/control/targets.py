"""Pointing targets: world directions, their "level" camera orientations, headings.

A pan-tilt rig controls where the camera's forward axis points, not its roll. A pointing is
therefore carried as a *level* orientation ``q_WP``: x along the direction, y horizontal
(left), z as near world up as the direction allows. Slerping between level orientations
moves the forward axis along great circles with no spurious roll. Straight up or down the
level frame's heading is undefined; :func:`level_orientation` then keeps the heading of a
hint orientation so the frame stays continuous through the zenith.
"""

from __future__ import annotations

import math

from gimbalkit.control.kinematics import unit_vector
from gimbalkit.quat import from_axis_angle_s, mul_s, normalize_s, rotate_s

#: Below this horizontal component, rad-equivalent, a direction counts as vertical.
_VERTICAL = 1e-6


def direction_from_az_el(azimuth: float, elevation: float) -> tuple:
    """Unit ENU direction from azimuth and elevation.

    Parameters
    ----------
    azimuth : float
        rad, counter-clockwise from East (ENU convention: 0 = East, π/2 = North).
    elevation : float
        rad above the horizon.
    """
    ce = math.cos(elevation)
    return (ce * math.cos(azimuth), ce * math.sin(azimuth), math.sin(elevation))


def az_el_from_direction(direction) -> tuple[float, float]:
    """(azimuth, elevation), rad, of a world direction (azimuth from East, CCW)."""
    d = unit_vector(tuple(float(c) for c in direction))
    return (math.atan2(d[1], d[0]), math.atan2(d[2], math.hypot(d[0], d[1])))


def heading_of(q_world_base) -> float:
    """Heading, rad, of a body's forward (+x) axis projected on the horizontal (from East, CCW).

    Raises ValueError when the forward axis is vertical (heading undefined).
    """
    f = rotate_s(tuple(q_world_base), (1.0, 0.0, 0.0))
    if math.hypot(f[0], f[1]) < _VERTICAL:
        raise ValueError("forward axis is vertical: heading undefined")
    return math.atan2(f[1], f[0])


def level_orientation(direction, hint=None) -> tuple:
    """The level orientation ``q_WP`` whose x axis is ``direction``.

    Parameters
    ----------
    direction : sequence of 3 floats
        Forward direction, world frame (any non-zero length).
    hint : sequence of 4 floats, optional
        An orientation whose heading is kept when ``direction`` is vertical (the previous
        commanded orientation); without it, heading 0 (East) is used.

    Returns
    -------
    tuple of 4 floats
        ``[w, x, y, z]``: yaw about world z, then pitch up about the new right axis.
    """
    d = unit_vector(tuple(float(c) for c in direction))
    horiz = math.hypot(d[0], d[1])
    if horiz > _VERTICAL:
        yaw = math.atan2(d[1], d[0])
    elif hint is not None:
        # Heading of the hint's frame: its x axis, or its z axis tipped over when x is vertical.
        fx = rotate_s(tuple(hint), (1.0, 0.0, 0.0))
        if math.hypot(fx[0], fx[1]) > 1e-3:
            yaw = math.atan2(fx[1], fx[0])
        else:
            fz = rotate_s(tuple(hint), (0.0, 0.0, 1.0))
            # x vertical up: the level frame's z points back along -heading.
            s = -1.0 if fx[2] > 0 else 1.0
            yaw = math.atan2(s * fz[1], s * fz[0])
    else:
        yaw = 0.0
    pitch = math.atan2(d[2], horiz)
    qy = from_axis_angle_s((0.0, 0.0, 1.0), yaw)
    # Pitch up = rotation about -y (the right axis) by +pitch.
    qp = from_axis_angle_s((0.0, -1.0, 0.0), pitch)
    return mul_s(qy, qp)


def swing_to(q_from, direction) -> tuple:
    """``q_from`` turned by the shortest arc that brings its x axis onto ``direction``.

    The pointing target for a pan-tilt: only the forward axis matters, so the target keeps
    the current orientation's roll about it, and the slerp toward it moves the forward
    axis along the great circle, through the zenith with no flip (a *level* target frame
    flips its heading by 180° there).

    Parameters
    ----------
    q_from : sequence of 4 floats
        Current orientation (unit quaternion).
    direction : sequence of 3 floats
        Target forward direction, same frame (any non-zero length).
    """
    d = unit_vector(tuple(float(c) for c in direction))
    f = rotate_s(tuple(q_from), (1.0, 0.0, 0.0))
    c = f[0] * d[0] + f[1] * d[1] + f[2] * d[2]
    ax = (f[1] * d[2] - f[2] * d[1], f[2] * d[0] - f[0] * d[2], f[0] * d[1] - f[1] * d[0])
    if c < -1.0 + 1e-12:
        # (Nearly) opposite: the half-way formula loses its axis to cancellation in 1 + c.
        # Turn by exactly 180° about an axis perpendicular to f, over the top (through
        # world up), which brings f onto -f; the remaining swing from -f to d is then
        # small and well conditioned.
        up = (0.0, 0.0, 1.0) if abs(f[2]) < 0.9 else (1.0, 0.0, 0.0)
        ax = unit_vector(
            (f[1] * up[2] - f[2] * up[1], f[2] * up[0] - f[0] * up[2], f[0] * up[1] - f[1] * up[0])
        )
        flipped = mul_s((0.0, ax[0], ax[1], ax[2]), tuple(q_from))
        return swing_to(flipped, d)
    else:
        # Half-way quaternion: (1 + cos θ, sin θ · axis), normalised, is the rotation by θ.
        dq = normalize_s((1.0 + c, ax[0], ax[1], ax[2]))
    return mul_s(dq, tuple(q_from))


def forward_of(q_world_pointing) -> tuple:
    """The x axis (forward direction) of an orientation, world frame."""
    return rotate_s(tuple(q_world_pointing), (1.0, 0.0, 0.0))


__all__ = [
    "az_el_from_direction",
    "direction_from_az_el",
    "forward_of",
    "heading_of",
    "level_orientation",
    "swing_to",
]
