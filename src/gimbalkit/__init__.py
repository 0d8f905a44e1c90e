"""gimbalkit: a quaternion orientation pipeline for real IMU and pan-tilt servo hardware.

Conventions (one set, everywhere):

* Quaternions are Hamilton, scalar first ``[w, x, y, z]``, float64, shape ``(..., 4)``;
  ``multiply(p, q)`` composes like rotation matrices, ``R(p ⊗ q) = R(p) R(q)``.
* An orientation is sensor-to-world: it rotates sensor-frame vectors into the world
  frame, and the world frame is ENU (x East, y North, z Up).
* Units are SI: rad, rad/s, m/s², µT, seconds. Degrees only at user-facing edges.
"""

__all__ = ["__version__"]


def __getattr__(name: str) -> str:
    """``__version__``: the installed distribution's version, read on first use.

    Its one source is ``pyproject.toml``. It is looked up lazily because
    ``importlib.metadata`` costs ~50 ms to import, more than the rest of ``import gimbalkit``.
    """
    if name != "__version__":
        raise AttributeError(f"module 'gimbalkit' has no attribute {name!r}")
    from importlib.metadata import PackageNotFoundError, version

    try:
        value = version("gimbalkit")
    except PackageNotFoundError:  # a source tree that was never installed
        value = "0+unknown"
    globals()["__version__"] = value
    return value
