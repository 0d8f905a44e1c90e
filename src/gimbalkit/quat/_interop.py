"""Quaternions to and from other libraries' conventions, explicitly named.

gimbalkit is scalar first ``[w, x, y, z]`` (Hamilton). Others are not:

==============================  =============================================  ===================
library                         order                                          here
==============================  =============================================  ===================
ROS ``geometry_msgs/Quaternion`` ``x, y, z, w`` fields                         :func:`from_xyzw`
Eigen ``Quaterniond::coeffs()``  ``[x, y, z, w]`` (the constructor takes w first) :func:`from_xyzw`
scipy ``Rotation.as_quat()``     ``[x, y, z, w]`` by default (``scalar_first``) :func:`from_scipy`
==============================  =============================================  ===================

All three are Hamilton quaternions, so only the order changes; the rotation is the same.
ROS's roll/pitch/yaw (tf2 ``Quaternion::setRPY``, REP 103) are rotations about the FIXED
axes X (roll), then Y (pitch), then Z (yaw): ``q = q_z(yaw) ⊗ q_y(pitch) ⊗ q_x(roll)``,
which is scipy's extrinsic ``"xyz"`` with ``[roll, pitch, yaw]`` and its intrinsic
``"ZYX"`` with ``[yaw, pitch, roll]``.
"""

from __future__ import annotations

import numpy as np

from gimbalkit.quat._checks import as_array
from gimbalkit.quat._euler import from_euler, to_euler

#: The Euler sequence of ROS roll/pitch/yaw (scipy spelling: extrinsic x, then y, then z).
ROS_RPY_SEQUENCE = "xyz"


def from_xyzw(q) -> np.ndarray:
    """Scalar-first ``[w, x, y, z]`` from a scalar-last ``[x, y, z, w]`` quaternion.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        ``[x, y, z, w]``: ROS ``geometry_msgs/Quaternion`` fields, Eigen's ``coeffs()``,
        scipy's ``Rotation.as_quat()`` default.

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        The same quaternion as ``[w, x, y, z]`` (not normalised).

    Raises
    ------
    ValueError
        Wrong shape or non-finite components.
    """
    a = as_array(q, "q", 4, "scalar-last [x, y, z, w]")
    return np.concatenate((a[..., 3:4], a[..., 0:3]), axis=-1)


def to_xyzw(q) -> np.ndarray:
    """Scalar-last ``[x, y, z, w]`` (ROS, Eigen coefficients, scipy) from ``[w, x, y, z]``.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        gimbalkit's scalar-first quaternion.

    Returns
    -------
    numpy.ndarray, shape (..., 4)

    Raises
    ------
    ValueError
        Wrong shape or non-finite components.
    """
    a = as_array(q, "q", 4, "scalar-first [w, x, y, z]")
    return np.concatenate((a[..., 1:4], a[..., 0:1]), axis=-1)


def _rotation_class():
    try:
        from scipy.spatial.transform import Rotation
    except ImportError:
        raise ImportError(
            "gimbalkit.quat.to_scipy needs scipy, which is not installed (pip install scipy)"
        ) from None
    return Rotation


def from_scipy(rotation) -> np.ndarray:
    """Scalar-first quaternion(s) of a ``scipy.spatial.transform.Rotation``.

    Parameters
    ----------
    rotation : scipy.spatial.transform.Rotation
        One rotation or a stack of them.

    Returns
    -------
    numpy.ndarray, shape (4,) or (N, 4)
        ``[w, x, y, z]``, unit norm (scipy's canonical sign is kept).

    Raises
    ------
    TypeError
        ``rotation`` is not a Rotation (has no ``as_quat``).
    """
    as_quat = getattr(rotation, "as_quat", None)
    if as_quat is None:
        raise TypeError(
            f"from_scipy expects a scipy.spatial.transform.Rotation, got {type(rotation).__name__}"
        )
    return from_xyzw(as_quat())


def to_scipy(q):
    """A ``scipy.spatial.transform.Rotation`` from scalar-first quaternion(s).

    Parameters
    ----------
    q : array_like, shape (4,) or (N, 4)
        ``[w, x, y, z]``, any non-zero norm (scipy normalises).

    Returns
    -------
    scipy.spatial.transform.Rotation

    Raises
    ------
    ImportError
        scipy is not installed (it is optional; imported only here).
    ValueError
        Wrong shape or non-finite components.
    """
    xyzw = to_xyzw(q)
    return _rotation_class().from_quat(xyzw)


def from_ros_rpy(roll, pitch, yaw) -> np.ndarray:
    """Quaternion of ROS roll/pitch/yaw (tf2 ``setRPY``: fixed axes X, then Y, then Z).

    Parameters
    ----------
    roll, pitch, yaw : float or array_like
        rad; about the fixed X, Y and Z axes, applied in that order (REP 103).

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        ``[w, x, y, z]`` = ``q_z(yaw) ⊗ q_y(pitch) ⊗ q_x(roll)``.
    """
    angles = np.stack(np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (roll, pitch, yaw))), -1)
    return from_euler(ROS_RPY_SEQUENCE, angles)


def to_ros_rpy(q) -> np.ndarray:
    """ROS roll/pitch/yaw of a quaternion (what tf2 ``Matrix3x3::getRPY`` returns).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        ``[w, x, y, z]``.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        ``[roll, pitch, yaw]``, rad; pitch in [-π/2, π/2]. At pitch ±90° (gimbal lock)
        the triple is valid with its third angle 0 and a ``GimbalLockWarning``.
    """
    return to_euler(q, ROS_RPY_SEQUENCE)


__all__ = ["ROS_RPY_SEQUENCE", "from_ros_rpy", "from_scipy", "from_xyzw", "to_ros_rpy", "to_scipy", "to_xyzw"]
