"""gimbalkit: a quaternion orientation pipeline for real IMU and pan-tilt servo hardware.

Conventions (one set, everywhere):

* Quaternions are Hamilton, scalar first ``[w, x, y, z]``, float64, shape ``(..., 4)``;
  ``multiply(p, q)`` composes like rotation matrices, ``R(p ⊗ q) = R(p) R(q)``.
* An orientation is sensor-to-world: it rotates sensor-frame vectors into the world
  frame, and the world frame is ENU (x East, y North, z Up).
* Units are SI: rad, rad/s, m/s², µT, seconds. Degrees only at user-facing edges.
"""

__version__ = "0.1.0"

__all__ = ["__version__"]
