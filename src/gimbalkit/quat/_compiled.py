"""The batch functions of :mod:`gimbalkit.quat` on the compiled core.

Each function here takes the same arguments as its namesake in :mod:`gimbalkit.quat`
and returns the same result, or None when it does not handle the input: anything that
is not a float array of the right shape, NaN or infinity, a zero-norm quaternion where
a rotation is needed. The caller then runs its Python path, which validates and raises
the error that names the argument (or, for a valid input the core declined, computes
the result). So validation and its messages live in one place, the reference, and the
core only flags trouble in the same pass that computes the result.

Broadcasting: an input whose leading shape equals the broadcast shape is used in place;
one single quaternion (or vector, or ``t``) is reused for every row without a copy;
any other broadcast is materialised first.
"""

from __future__ import annotations

import math

import numpy as np

from gimbalkit import backend

_ccore = backend.core()  # imported only while the C backend is active (gimbalkit.quat._glue)

_OK = _ccore.OK
_DEG_HALF = 0.5 * (math.pi / 180.0)
_RAD_PER_DEG = 180.0 / math.pi


def _as(x, width):
    """``x`` as a float64 array with last axis ``width``, or None."""
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    if a.ndim == 0 or a.shape[-1] != width:
        return None
    return a


def _rows(a, lead, width):
    """``a`` as C-contiguous rows for an output of leading shape ``lead``."""
    if a.shape[:-1] == lead or a.size == width:
        return a if a.flags.c_contiguous else np.ascontiguousarray(a)
    return np.ascontiguousarray(np.broadcast_to(a, lead + (width,)))


def _lead(*shapes):
    try:
        return np.broadcast_shapes(*shapes)
    except ValueError:
        return None


def multiply(p, q):
    """Hamilton product, as :func:`gimbalkit.quat.multiply`; None if not handled."""
    p = _as(p, 4)
    q = _as(q, 4)
    if p is None or q is None:
        return None
    lead = _lead(p.shape[:-1], q.shape[:-1])
    if lead is None:
        return None
    out = np.empty(lead + (4,))
    if _ccore.multiply(_rows(p, lead, 4), _rows(q, lead, 4), out) != _OK:
        return None
    return out


def rotate(q, v):
    """``q v q⁻¹``, as :func:`gimbalkit.quat.rotate`; None if not handled."""
    q = _as(q, 4)
    v = _as(v, 3)
    if q is None or v is None:
        return None
    lead = _lead(q.shape[:-1], v.shape[:-1])
    if lead is None:
        return None
    out = np.empty(lead + (3,))
    if _ccore.rotate(_rows(q, lead, 4), _rows(v, lead, 3), out) != _OK:
        return None
    return out


def slerp(q0, q1, t, threshold):
    """Shortest-arc slerp, as :func:`gimbalkit.quat.slerp`; None if not handled."""
    q0 = _as(q0, 4)
    q1 = _as(q1, 4)
    try:
        t = np.asarray(t, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    if q0 is None or q1 is None:
        return None
    lead = _lead(q0.shape[:-1], q1.shape[:-1], t.shape)
    if lead is None:
        return None
    out = np.empty(lead + (4,))
    if (
        _ccore.slerp(
            _rows(q0, lead, 4), _rows(q1, lead, 4), _rows(t[..., None], lead, 1), float(threshold), out
        )
        != _OK
    ):
        return None
    return out


def to_matrix(q):
    """Rotation matrices, as :func:`gimbalkit.quat.to_matrix`; None if not handled."""
    q = _as(q, 4)
    if q is None:
        return None
    out = np.empty(q.shape[:-1] + (3, 3))
    if _ccore.to_matrix(np.ascontiguousarray(q), out) != _OK:
        return None
    return out


def from_matrix(m):
    """Unit quaternions of matrices, as :func:`gimbalkit.quat.from_matrix`; None if not handled."""
    try:
        m = np.asarray(m, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    if m.ndim < 2 or m.shape[-2:] != (3, 3):
        return None
    out = np.empty(m.shape[:-2] + (4,))
    if _ccore.from_matrix(np.ascontiguousarray(m), out) != _OK:
        return None
    return out


def from_euler(axes, intrinsic, angles, degrees):
    """Quaternions from Euler angles for a parsed sequence (``axes`` in product order,
    as the Euler module's sequence parser gives them); None if not handled."""
    a = _as(angles, 3)
    if a is None:
        return None
    out = np.empty(a.shape[:-1] + (4,))
    scale = _DEG_HALF if degrees else 0.5
    if _ccore.from_euler(tuple(axes), bool(intrinsic), np.ascontiguousarray(a), scale, out) != _OK:
        return None
    return out


def to_euler(axes, intrinsic, q, degrees, tolerance):
    """``(angles, n_locked)`` for a parsed sequence; None if not handled.

    The caller warns about gimbal lock when ``n_locked`` is non-zero.
    """
    q = _as(q, 4)
    if q is None:
        return None
    out = np.empty(q.shape[:-1] + (3,))
    unit = _RAD_PER_DEG if degrees else 1.0
    status, locked = _ccore.to_euler(
        tuple(axes), bool(intrinsic), np.ascontiguousarray(q), float(tolerance), unit, out
    )
    if status != _OK:
        return None
    return out, locked
