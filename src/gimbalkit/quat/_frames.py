"""World-frame converters of :mod:`gimbalkit.quat`: ENU, NED and NWU.

Only the world frame changes; the sensor (body) frame is left alone.
"""

from __future__ import annotations

import numpy as np

from gimbalkit.quat._array import from_matrix, multiply
from gimbalkit.quat._checks import as_quat, as_vec

#: Supported world frames: ENU (x East, y North, z Up), NED (x North, y East, z Down),
#: NWU (x North, y West, z Up). All are right-handed, so each change is a rotation.
FRAMES = ("ENU", "NED", "NWU")

# Matrix taking ENU coordinates to each frame's coordinates: rows are the frame's axes
# written in ENU.
_FROM_ENU = {
    "ENU": np.eye(3),
    "NED": np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
    "NWU": np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
}


def _frame(name, arg: str) -> str:
    key = str(name).upper() if isinstance(name, str) else None
    if key not in _FROM_ENU:
        raise ValueError(f"{arg} must be one of {FRAMES}; got {name!r}")
    return key


def frame_rotation(src: str, dst: str) -> np.ndarray:
    """Unit quaternion ``r`` with ``v_dst = rotate(r, v_src)`` for world-frame coordinates.

    Parameters
    ----------
    src, dst : {"ENU", "NED", "NWU"}
        World frames (case-insensitive).

    Returns
    -------
    numpy.ndarray, shape (4,)
    """
    s = _frame(src, "src")
    d = _frame(dst, "dst")
    return from_matrix(_FROM_ENU[d] @ _FROM_ENU[s].T)


def convert_vector(v, src: str, dst: str) -> np.ndarray:
    """Re-express world-frame vectors given in ``src`` coordinates in ``dst`` coordinates.

    Parameters
    ----------
    v : array_like, shape (..., 3)
        Vectors in frame ``src`` (any unit).
    src, dst : {"ENU", "NED", "NWU"}

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        The same vectors in ``dst`` coordinates (an exact axis permutation and sign flip).
    """
    v = as_vec(v, "v")
    m = _FROM_ENU[_frame(dst, "dst")] @ _FROM_ENU[_frame(src, "src")].T
    return v @ m.T


def convert_orientation(q, src: str, dst: str) -> np.ndarray:
    """Change the world frame of sensor-to-world orientations: ``r ⊗ q``.

    Only the world frame changes; the sensor (body) frame is untouched. An aerospace
    body convention (forward-right-down) is a mounting rotation, not a world frame.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Sensor-to-``src`` orientations.
    src, dst : {"ENU", "NED", "NWU"}

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Sensor-to-``dst`` orientations.
    """
    q = as_quat(q, "q")
    return multiply(frame_rotation(src, dst), q)


def enu_to_ned_vector(v):
    """ENU → NED vector coordinates, ``(e, n, u) → (n, e, −u)``; shape (..., 3)."""
    return convert_vector(v, "ENU", "NED")


def ned_to_enu_vector(v):
    """NED → ENU vector coordinates, ``(n, e, d) → (e, n, −d)``; shape (..., 3)."""
    return convert_vector(v, "NED", "ENU")


def enu_to_nwu_vector(v):
    """ENU → NWU vector coordinates, ``(e, n, u) → (n, −e, u)``; shape (..., 3)."""
    return convert_vector(v, "ENU", "NWU")


def nwu_to_enu_vector(v):
    """NWU → ENU vector coordinates, ``(n, w, u) → (−w, n, u)``; shape (..., 3)."""
    return convert_vector(v, "NWU", "ENU")


def ned_to_nwu_vector(v):
    """NED → NWU vector coordinates, ``(n, e, d) → (n, −e, −d)``; shape (..., 3)."""
    return convert_vector(v, "NED", "NWU")


def nwu_to_ned_vector(v):
    """NWU → NED vector coordinates, ``(n, w, u) → (n, −w, −u)``; shape (..., 3)."""
    return convert_vector(v, "NWU", "NED")


def enu_to_ned_orientation(q):
    """Sensor-to-ENU → sensor-to-NED orientations; shape (..., 4)."""
    return convert_orientation(q, "ENU", "NED")


def ned_to_enu_orientation(q):
    """Sensor-to-NED → sensor-to-ENU orientations; shape (..., 4)."""
    return convert_orientation(q, "NED", "ENU")


def enu_to_nwu_orientation(q):
    """Sensor-to-ENU → sensor-to-NWU orientations; shape (..., 4)."""
    return convert_orientation(q, "ENU", "NWU")


def nwu_to_enu_orientation(q):
    """Sensor-to-NWU → sensor-to-ENU orientations; shape (..., 4)."""
    return convert_orientation(q, "NWU", "ENU")


def ned_to_nwu_orientation(q):
    """Sensor-to-NED → sensor-to-NWU orientations; shape (..., 4)."""
    return convert_orientation(q, "NED", "NWU")


def nwu_to_ned_orientation(q):
    """Sensor-to-NWU → sensor-to-NED orientations; shape (..., 4)."""
    return convert_orientation(q, "NWU", "NED")
