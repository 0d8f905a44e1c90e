"""Argument validation shared by the array functions of :mod:`gimbalkit.quat`.

Every check raises :class:`ValueError` naming the argument and what was expected: wrong
shape, a dtype that only converts by losing information, NaN or infinity, a zero-norm
quaternion where a rotation is needed.
"""

from __future__ import annotations

import math

import numpy as np

from gimbalkit.errors import GimbalkitError

#: Squared norms below this count as zero (the smallest normal float64): a rotation
#: cannot be read from them.
ZERO_NORM2 = np.finfo(np.float64).tiny


def real_array(x, name: str, expected: str) -> np.ndarray:
    """``x`` as a float64 array, refusing what only converts by losing information."""
    if type(x) is np.ndarray and x.dtype == np.float64:
        return x  # the common case, without a second look
    try:
        a = np.asarray(x)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be {expected}; got {type(x).__name__}: {exc}") from None
    # Complex numbers would drop their imaginary parts, strings and objects parse or fail
    # at random: only booleans, integers and floats are numbers here.
    if a.dtype.kind not in "biuf":
        raise ValueError(f"{name} must be {expected}; got an array of dtype {a.dtype}")
    return a.astype(np.float64, copy=False)


def as_array(x, name: str, last: int, what: str) -> np.ndarray:
    """``x`` as a float64 array of shape ``(..., last)``, finite, or ValueError."""
    a = real_array(x, name, f"array_like of real numbers, shape (..., {last}) ({what})")
    if a.ndim == 0 or a.shape[-1] != last:
        raise ValueError(f"{name} must have shape (..., {last}) ({what}); got shape {a.shape}")
    check_finite(a, name)
    return a


def as_values(x, name: str, what: str) -> np.ndarray:
    """``x`` as a finite float64 array of any shape (angles, times), or ValueError."""
    a = real_array(x, name, f"a real number or array of them ({what})")
    check_finite(a, name)
    return a


def check_finite(a: np.ndarray, name: str) -> None:
    if a.size <= 64:
        # Small inputs: a Python sum of the floats costs ~0.2 µs against ~1 µs for a
        # numpy reduction; NaN and infinity survive either.
        ok = math.isfinite(sum(a.ravel().tolist()))
    else:
        # One reduction is ~3x cheaper than isfinite().all() on large arrays.
        ok = math.isfinite(float(np.add.reduce(a, axis=None)))
    if not ok:
        bad = ~np.isfinite(a)
        if bad.any():  # else a finite sum overflowed: values near 1e308, accepted
            where = tuple(int(i) for i in np.argwhere(bad)[0])
            raise ValueError(f"{name} must be finite; found {a[where]} at index {where}")


def as_quat(q, name: str = "q") -> np.ndarray:
    return as_array(q, name, 4, "quaternions [w, x, y, z]")


def as_vec(v, name: str = "v") -> np.ndarray:
    return as_array(v, name, 3, "3-vectors")


def check_nonzero(n2: np.ndarray, name: str) -> None:
    """Raise if any squared norm in ``n2`` is zero (a rotation is needed)."""
    small = n2 < ZERO_NORM2
    if small.any():
        where = tuple(int(i) for i in np.argwhere(small)[0]) if small.ndim else ()
        at = f" at index {where}" if where else ""
        raise ValueError(f"{name} must be non-zero quaternions; found a zero-norm quaternion{at}")


class ZeroNorm(GimbalkitError):
    """Raised inside a block kernel; the caller re-checks the whole input for the message."""


def unit_list(q: np.ndarray, name: str) -> list:
    """One quaternion (shape (4,)) as a list of floats, normalised, or ValueError."""
    w, x, y, z = q.tolist()
    n2 = w * w + x * x + y * y + z * z
    if n2 < ZERO_NORM2:
        raise ValueError(f"{name} must be non-zero quaternions; found a zero-norm quaternion")
    if n2 == 1.0:
        return [w, x, y, z]
    k = 1.0 / math.sqrt(n2)
    return [w * k, x * k, y * k, z * k]
