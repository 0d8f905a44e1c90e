"""Quaternion algebra for orientations: numpy arrays ``(..., 4)`` plus a scalar fast path.

Conventions
-----------
* Hamilton quaternions, scalar first ``[w, x, y, z]``, float64. Every array function is
  vectorised over leading axes and broadcasts like numpy: quaternions have shape
  ``(..., 4)``, vectors ``(..., 3)``, rotation matrices ``(..., 3, 3)``, angles ``(...)``.
* ``multiply(p, q)`` is the Hamilton product ``p ⊗ q`` and composes like rotation
  matrices: ``to_matrix(multiply(p, q)) == to_matrix(p) @ to_matrix(q)``. The product of
  ``(s1, v1)`` and ``(s2, v2)`` is ``(s1 s2 − v1·v2, s1 v2 + s2 v1 + v1 × v2)``.
* A rotation acts on a vector as ``v' = q v q⁻¹`` (active rotation). An orientation
  ``q`` is sensor-to-world: ``rotate(q, v_sensor) == v_world``; the world frame is ENU
  (x East, y North, z Up). :func:`convert_vector` / :func:`convert_orientation` change the
  world frame to NED or NWU (the sensor frame is left alone).
* Units: radians (``degrees=True`` only in the Euler functions, for user-facing edges),
  rad/s for body rates, seconds for ``dt``.
* ``q`` and ``−q`` are the same rotation. Functions that read a quaternion as a rotation
  (``to_matrix``, ``rotate``, ``to_euler``, ``to_axis_angle``, ``to_rotvec``, ``slerp``,
  ``angle_between``) accept any non-zero quaternion and use the rotation it represents
  (``q v q⁻¹`` is scale-invariant); normalisation of stored state is explicit and cheap
  with :func:`normalize`.

Bad input (wrong shape, NaN or infinity, a zero-norm quaternion where a rotation is
needed, an unknown Euler sequence) raises :class:`ValueError` naming the argument and what
was expected.

This package is the only quaternion algebra in gimbalkit: every other module composes,
rotates and normalises through it. Its private modules each do one job: argument
validation (``_checks``), blockwise batch evaluation (``_blocks``), the array functions
(``_array``), the scalar fast path (``_scalar``), Euler angles (``_euler``), world
frames (``_frames``) and the glue to the compiled core (``_compiled``); import every
name from ``gimbalkit.quat`` itself.

Performance
-----------
Array functions called on a single quaternion (shape ``(4,)``, or ``(3,)`` / ``(3, 3)``
for the vector and matrix arguments) validate their input and then run the scalar path
below, costing ~2–5 µs instead of the ~25 µs of numpy dispatch over components. Batches
above 16384 rows are evaluated in blocks of 8192 rows so that temporaries stay in
cache. ``benchmarks/quat.py`` times both against scipy and numpy-quaternion.

Scalar fast path
----------------
The filters run once per sample at up to 1 kHz, where a numpy call on one 4-vector
costs ~10 µs of dispatch and the same arithmetic on Python floats ~0.5–1 µs. These
functions take any sequences of floats and return plain tuples — quaternions as
4-tuples ``(w, x, y, z)``, vectors as 3-tuples — and do no validation, no broadcasting.
``mul_s``, ``mul_unpacked_s``, ``conj_s``, ``rotate_s``, ``rotate_inv_s`` and
``to_matrix_s`` only do arithmetic on the components they unpack, so they also run
elementwise on numpy arrays given component-first (``mul_s(p.T, q.T)`` for two
``(N, 4)`` arrays returns four ``(N,)`` arrays) in the same order of operations, e.g.
where NaN rows must flow through, which the array API rejects.
Where the array version accepts any non-zero quaternion, ``rotate_s``,
``rotate_inv_s``, ``to_matrix_s`` and ``slerp_s`` assume unit ones (only
:func:`normalize_s` checks the norm). Each equals the batch kernels of its array
counterpart to rounding (``tests/quat/test_quat_scalar.py``).

=====================================  ===========================================
``mul_s(a, b)``                        Hamilton product ``a ⊗ b``
``mul_unpacked_s(aw, …, bz)``          the same on eight separate components
``conj_s(q)``                          conjugate ``(w, −x, −y, −z)``
``norm_s(q)``                          Euclidean norm
``normalize_s(q)``                     ``q / |q|`` (``ValueError`` unless finite, non-zero)
``rotate_s(q, v)``                     ``q v q*`` (sensor → world for an orientation)
``rotate_inv_s(q, v)``                 ``q* v q`` (world → sensor)
``to_matrix_s(q)``                     3×3 matrix as a tuple of three row tuples
``from_matrix_s(m)``                   3×3 rows → unit quaternion, ``w ≥ 0``
``from_axis_angle_s(axis, angle)``     unit axis 3-tuple and angle (rad) → quaternion
``from_rotvec_s(r)``                   rotation vector (rad) → quaternion
``to_rotvec_s(q)``                     quaternion → rotation vector, angle in [0, π]
``integrate_s(q, wx, wy, wz, dt)``     ``q ⊗ exp(ω dt / 2)``, renormalised
``slerp_s(a, b, t)``                   shortest-arc slerp for one ``t``
``angle_between_s(p, q)``              rotation angle of ``p⁻¹ q``, rad in [0, π]
=====================================  ===========================================

References
----------
J. Solà, "Quaternion kinematics for the error-state Kalman filter", arXiv:1711.02508
(2017) — Hamilton convention, exponential map, integration.
S. W. Shepperd, "Quaternion from rotation matrix", J. Guidance and Control 1(3), 1978;
F. L. Markley, "Unit quaternion from rotation matrix", J. Guidance, Control, and
Dynamics 31(2), 2008, doi:10.2514/1.31730 — :func:`from_matrix`.
K. Shoemake, "Animating rotation with quaternion curves", SIGGRAPH 1985 — :func:`slerp`.
"""

from __future__ import annotations

from gimbalkit.quat._array import (
    angle_between,
    conjugate,
    exp,
    from_axis_angle,
    from_matrix,
    from_rotvec,
    identity,
    integrate,
    inverse,
    log,
    multiply,
    norm,
    normalize,
    rotate,
    slerp,
    to_axis_angle,
    to_matrix,
    to_rotvec,
)
from gimbalkit.quat._euler import GIMBAL_LOCK_TOLERANCE, GimbalLockWarning, from_euler, to_euler
from gimbalkit.quat._frames import (
    FRAMES,
    convert_orientation,
    convert_vector,
    enu_to_ned_orientation,
    enu_to_ned_vector,
    enu_to_nwu_orientation,
    enu_to_nwu_vector,
    frame_rotation,
    ned_to_enu_orientation,
    ned_to_enu_vector,
    ned_to_nwu_orientation,
    ned_to_nwu_vector,
    nwu_to_enu_orientation,
    nwu_to_enu_vector,
    nwu_to_ned_orientation,
    nwu_to_ned_vector,
)
from gimbalkit.quat._interop import (
    ROS_RPY_SEQUENCE,
    from_ros_rpy,
    from_scipy,
    from_xyzw,
    to_ros_rpy,
    to_scipy,
    to_xyzw,
)
from gimbalkit.quat._scalar import (
    SLERP_NLERP_THRESHOLD,
    angle_between_s,
    conj_s,
    from_axis_angle_s,
    from_matrix_s,
    from_rotvec_s,
    integrate_s,
    mul_s,
    mul_unpacked_s,
    norm_s,
    normalize_s,
    rotate_inv_s,
    rotate_s,
    slerp_s,
    to_matrix_s,
    to_rotvec_s,
)

__all__ = [
    # array API
    "identity",
    "multiply",
    "conjugate",
    "inverse",
    "norm",
    "normalize",
    "from_axis_angle",
    "to_axis_angle",
    "to_matrix",
    "from_matrix",
    "from_euler",
    "to_euler",
    "GimbalLockWarning",
    "from_xyzw",
    "to_xyzw",
    "from_scipy",
    "to_scipy",
    "from_ros_rpy",
    "to_ros_rpy",
    "ROS_RPY_SEQUENCE",
    "GIMBAL_LOCK_TOLERANCE",
    "rotate",
    "slerp",
    "SLERP_NLERP_THRESHOLD",
    "angle_between",
    "exp",
    "log",
    "from_rotvec",
    "to_rotvec",
    "integrate",
    # world-frame converters
    "FRAMES",
    "frame_rotation",
    "convert_vector",
    "convert_orientation",
    "enu_to_ned_vector",
    "ned_to_enu_vector",
    "enu_to_nwu_vector",
    "nwu_to_enu_vector",
    "ned_to_nwu_vector",
    "nwu_to_ned_vector",
    "enu_to_ned_orientation",
    "ned_to_enu_orientation",
    "enu_to_nwu_orientation",
    "nwu_to_enu_orientation",
    "ned_to_nwu_orientation",
    "nwu_to_ned_orientation",
    # scalar fast path
    "mul_s",
    "mul_unpacked_s",
    "conj_s",
    "norm_s",
    "normalize_s",
    "rotate_s",
    "rotate_inv_s",
    "to_matrix_s",
    "from_matrix_s",
    "from_axis_angle_s",
    "from_rotvec_s",
    "to_rotvec_s",
    "integrate_s",
    "slerp_s",
    "angle_between_s",
]
