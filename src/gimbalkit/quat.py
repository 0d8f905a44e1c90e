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

Euler angles (:func:`from_euler`, :func:`to_euler`, :class:`GimbalLockWarning`) live in
:mod:`gimbalkit.euler` and are re-exported here.

Performance
-----------
Array functions called on a single quaternion (shape ``(4,)``, or ``(3,)`` / ``(3, 3)``
for the vector and matrix arguments) validate their input and then run the scalar code
below, costing ~2–5 µs instead of the ~25 µs of numpy dispatch over components. Batches
above ``2 * _BLOCK`` rows are evaluated in blocks of ``_BLOCK`` rows so that temporaries
stay in cache. ``benchmarks/quat.py`` times both against scipy and numpy-quaternion.

Scalar fast path
----------------
The filters run once per sample at up to 1 kHz, where a numpy call on one 4-vector
costs ~10 µs of dispatch and the same arithmetic on Python floats ~0.5–1 µs. These
functions take any sequences of floats and return plain tuples — quaternions as
4-tuples ``(w, x, y, z)``, vectors as 3-tuples — and do no validation, no broadcasting.
Where the array version accepts any non-zero quaternion, ``rotate_s``,
``rotate_inv_s``, ``to_matrix_s`` and ``slerp_s`` assume unit ones (only
:func:`normalize_s` checks for a zero norm). Each equals the batch kernels of its array
counterpart to rounding (``tests/quat/test_quat_scalar.py``).

=====================================  ===========================================
``mul_s(a, b)``                        Hamilton product ``a ⊗ b``
``conj_s(q)``                          conjugate ``(w, −x, −y, −z)``
``norm_s(q)``                          Euclidean norm
``normalize_s(q)``                     ``q / |q|`` (``ValueError`` on zero norm)
``rotate_s(q, v)``                     ``q v q*`` (sensor → world for an orientation)
``rotate_inv_s(q, v)``                 ``q* v q`` (world → sensor)
``to_matrix_s(q)``                     3×3 matrix as a tuple of three row tuples
``from_matrix_s(m)``                   3×3 rows → unit quaternion, ``w ≥ 0``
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

import math

import numpy as np

from gimbalkit import backend as _backend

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
    "GIMBAL_LOCK_TOLERANCE",
    "rotate",
    "slerp",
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
    "conj_s",
    "norm_s",
    "normalize_s",
    "rotate_s",
    "rotate_inv_s",
    "to_matrix_s",
    "from_matrix_s",
    "from_rotvec_s",
    "to_rotvec_s",
    "integrate_s",
    "slerp_s",
    "angle_between_s",
]

#: Squared norms below this count as zero (the smallest normal float64): a rotation
#: cannot be read from them.
_ZERO_NORM2 = np.finfo(np.float64).tiny

#: Below this angle θ between the two unit inputs on S³ (rad; half their relative
#: rotation angle) :func:`slerp` interpolates linearly and renormalises: the weights
#: ``sin(tθ)/sin θ`` lose precision as θ → 0, while nlerp's deviation from slerp is
#: O(θ³) (< 1e-18 rad here).
SLERP_NLERP_THRESHOLD = 1e-6


# --------------------------------------------------------------------------- validation


def _real_array(x, name: str, expected: str) -> np.ndarray:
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


def _as_array(x, name: str, last: int, what: str) -> np.ndarray:
    """``x`` as a float64 array of shape ``(..., last)``, finite, or ValueError."""
    a = _real_array(x, name, f"array_like of real numbers, shape (..., {last}) ({what})")
    if a.ndim == 0 or a.shape[-1] != last:
        raise ValueError(f"{name} must have shape (..., {last}) ({what}); got shape {a.shape}")
    _check_finite(a, name)
    return a


def _as_values(x, name: str, what: str) -> np.ndarray:
    """``x`` as a finite float64 array of any shape (angles, times), or ValueError."""
    a = _real_array(x, name, f"a real number or array of them ({what})")
    _check_finite(a, name)
    return a


def _check_finite(a: np.ndarray, name: str) -> None:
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


def _as_quat(q, name: str = "q") -> np.ndarray:
    return _as_array(q, name, 4, "quaternions [w, x, y, z]")


def _as_vec(v, name: str = "v") -> np.ndarray:
    return _as_array(v, name, 3, "3-vectors")


def _check_nonzero(n2: np.ndarray, name: str) -> None:
    """Raise if any squared norm in ``n2`` is zero (a rotation is needed)."""
    small = n2 < _ZERO_NORM2
    if small.any():
        where = tuple(int(i) for i in np.argwhere(small)[0]) if small.ndim else ()
        at = f" at index {where}" if where else ""
        raise ValueError(f"{name} must be non-zero quaternions; found a zero-norm quaternion{at}")


class _ZeroNorm(Exception):
    """Raised inside a block kernel; the caller re-checks the whole input for the message."""


def _unit_list(q: np.ndarray, name: str) -> list:
    """One quaternion (shape (4,)) as a list of floats, normalised, or ValueError."""
    w, x, y, z = q.tolist()
    n2 = w * w + x * x + y * y + z * z
    if n2 < _ZERO_NORM2:
        raise ValueError(f"{name} must be non-zero quaternions; found a zero-norm quaternion")
    if n2 == 1.0:
        return [w, x, y, z]
    k = 1.0 / math.sqrt(n2)
    return [w * k, x * k, y * k, z * k]


def _norm2(q: np.ndarray) -> np.ndarray:
    # einsum reads the rows once without the (..., 4) temporary that q*q would allocate.
    return np.einsum("...i,...i->...", q, q)


def _split(a: np.ndarray):
    """Component views of the last axis (no copies)."""
    return tuple(a[..., i] for i in range(a.shape[-1]))


def _stack(shape, *comps) -> np.ndarray:
    out = np.empty(tuple(shape) + (len(comps),), dtype=np.float64)
    for i, c in enumerate(comps):
        out[..., i] = c
    return out


#: Rows per block in :func:`_blockwise`. 8192 rows keep every temporary of a kernel
#: (64 KiB each) in L2 cache, which halves the time of a 1e6-row product against
#: whole-array expressions that stream each temporary through main memory.
_BLOCK = 8192


def _blockwise(kernel, lead, width, *ins):
    """Evaluate ``kernel(out, *ins)`` into a new ``lead + (width,)`` array.

    ``kernel`` reads components as ``a[..., i]`` and writes ``out[..., j]``. Small
    inputs run in one call with numpy broadcasting; large ones are broadcast, flattened
    to rows and run in blocks of :data:`_BLOCK` rows, so the kernel's temporaries stay
    in cache.
    """
    lead = tuple(lead)
    n = math.prod(lead)
    if n <= 2 * _BLOCK:
        out = np.empty(lead + (width,), dtype=np.float64)
        kernel(out, *ins)
        return out
    flat = [np.broadcast_to(a, lead + a.shape[-1:]).reshape(n, a.shape[-1]) for a in ins]
    out = np.empty((n, width), dtype=np.float64)
    for start in range(0, n, _BLOCK):
        stop = start + _BLOCK
        kernel(out[start:stop], *(f[start:stop] for f in flat))
    return out.reshape(lead + (width,))


# --------------------------------------------------------------------------- algebra


def identity(shape=()) -> np.ndarray:
    """Identity quaternions ``[1, 0, 0, 0]``.

    Parameters
    ----------
    shape : int or tuple of int, optional
        Leading shape; ``()`` (default) gives a single quaternion.

    Returns
    -------
    numpy.ndarray, shape ``shape + (4,)``
        float64 identity rotations.
    """
    if isinstance(shape, (int, np.integer)):
        shape = (int(shape),)
    out = np.zeros(tuple(shape) + (4,), dtype=np.float64)
    out[..., 0] = 1.0
    return out


def multiply(p, q) -> np.ndarray:
    """Hamilton product ``p ⊗ q``.

    ``(s1, v1) ⊗ (s2, v2) = (s1 s2 − v1·v2, s1 v2 + s2 v1 + v1 × v2)``. It composes
    rotations like matrices: ``R(p ⊗ q) = R(p) R(q)`` (first ``q``, then ``p``). It is
    associative but not commutative.

    Parameters
    ----------
    p, q : array_like, shape (..., 4)
        Quaternions ``[w, x, y, z]`` (any norm); leading axes broadcast.

    Returns
    -------
    numpy.ndarray, shape broadcast(p, q)
        The product, float64. Norms multiply: ``|p ⊗ q| = |p| |q|``.
    """
    if _backend.quat and (out := _backend.quat.multiply(p, q)) is not None:
        return out  # compiled core (gimbalkit.backend); None: not handled, the code below validates
    p = _as_quat(p, "p")
    q = _as_quat(q, "q")
    if p.ndim == 1 and q.ndim == 1:  # one product: float arithmetic beats numpy dispatch
        return np.array(mul_s(p.tolist(), q.tolist()))
    return _blockwise(_mul_kernel, np.broadcast_shapes(p.shape[:-1], q.shape[:-1]), 4, p, q)


def _mul_kernel(out, p, q):
    pw, px, py, pz = _split(p)
    qw, qx, qy, qz = _split(q)
    out[..., 0] = pw * qw - px * qx - py * qy - pz * qz
    out[..., 1] = pw * qx + px * qw + py * qz - pz * qy
    out[..., 2] = pw * qy - px * qz + py * qw + pz * qx
    out[..., 3] = pw * qz + px * qy - py * qx + pz * qw


def conjugate(q) -> np.ndarray:
    """Conjugate ``q̄ = (s, −v)``; for a unit quaternion, the inverse rotation.

    ``q ⊗ q̄ = (|q|², 0, 0, 0)``.

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    numpy.ndarray, shape (..., 4)
    """
    q = _as_quat(q, "q")
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def norm(q) -> np.ndarray:
    """Euclidean norm ``|q| = sqrt(w² + x² + y² + z²)``.

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    numpy.ndarray, shape (...)
    """
    q = _as_quat(q, "q")
    return np.sqrt(_norm2(q))


def inverse(q) -> np.ndarray:
    """Multiplicative inverse ``q⁻¹ = (s, −v) / |q|²`` (``q ⊗ q⁻¹ = identity``).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Non-zero quaternions.

    Returns
    -------
    numpy.ndarray, shape (..., 4)

    Raises
    ------
    ValueError
        If any quaternion has zero norm.
    """
    q = _as_quat(q, "q")
    n2 = _norm2(q)
    _check_nonzero(n2, "q")
    return q * (np.array([1.0, -1.0, -1.0, -1.0]) / n2[..., None])


def normalize(q) -> np.ndarray:
    """Unit quaternions ``q / |q|`` (same rotation, unit norm).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Non-zero quaternions.

    Returns
    -------
    numpy.ndarray, shape (..., 4)

    Raises
    ------
    ValueError
        If any quaternion has zero norm.
    """
    q = _as_quat(q, "q")
    if q.ndim == 1:
        return np.array(_unit_list(q, "q"))
    n2 = _norm2(q)
    _check_nonzero(n2, "q")
    return q / np.sqrt(n2)[..., None]


# --------------------------------------------------------------------------- axis-angle


def from_axis_angle(axis, angle) -> np.ndarray:
    """Rotation by ``angle`` about ``axis``: ``(cos θ/2, sin θ/2 n)``.

    Parameters
    ----------
    axis : array_like, shape (..., 3)
        Rotation axes (normalised here; any non-zero length).
    angle : array_like, shape (...)
        Rotation angles, rad, right-handed about ``axis``. Broadcasts with ``axis``.

    Returns
    -------
    numpy.ndarray, shape broadcast(axis[..., 0], angle) + (4,)
        Unit quaternions.

    Raises
    ------
    ValueError
        If an axis has zero length, or on wrong shapes / non-finite values.
    """
    axis = _as_vec(axis, "axis")
    angle = _as_values(angle, "angle", "rotation angles in rad")
    n = np.sqrt(np.einsum("...i,...i->...", axis, axis))
    if (n == 0).any():
        raise ValueError("axis must be non-zero 3-vectors; found a zero-length axis")
    half = 0.5 * angle
    s = np.sin(half) / n
    c = np.cos(half)
    shape = np.broadcast_shapes(axis.shape[:-1], angle.shape)
    ax, ay, az = _split(axis)
    return _stack(shape, c, s * ax, s * ay, s * az)


def to_axis_angle(q):
    """Unit axis and angle in [0, π] of the rotation ``q``.

    The angle is ``2·atan2(|v|, |s|)`` (equal to ``2·acos(|s|)`` for a unit quaternion,
    but accurate near 0 and π). ``q`` and ``−q`` give the same result.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Non-zero quaternions (need not be unit).

    Returns
    -------
    axis : numpy.ndarray, shape (..., 3)
        Unit rotation axes; ``[1, 0, 0]`` where the rotation is the identity.
    angle : numpy.ndarray, shape (...)
        Rotation angles, rad, in [0, π].
    """
    q = _as_quat(q, "q")
    _check_nonzero(_norm2(q), "q")
    w = q[..., 0]
    v = q[..., 1:]
    # |v| with the components scaled by the largest first: the squares of components
    # below ~1e-154 underflow into subnormals, and v / |v| would no longer be unit.
    m = np.max(np.abs(v), axis=-1)
    with np.errstate(all="ignore"):
        u = v / np.where(m > 0, m, 1.0)[..., None]
    vn = m * np.sqrt(np.einsum("...i,...i->...", u, u))
    angle = 2.0 * np.arctan2(vn, np.abs(w))
    # Flip the axis with the sign of w so that the angle stays in [0, π].
    sign = np.where(w < 0, -1.0, 1.0)
    with np.errstate(all="ignore"):
        axis = v * (sign / vn)[..., None]
    ident = vn == 0
    if ident.any():
        axis[ident] = (1.0, 0.0, 0.0)
    return axis, angle


# --------------------------------------------------------------------------- matrices


def to_matrix(q) -> np.ndarray:
    """Rotation matrices ``R`` with ``R v = q v q⁻¹``.

    For a unit quaternion ``(w, x, y, z)``::

        [[1 − 2(y²+z²), 2(xy − wz),   2(xz + wy)  ],
         [2(xy + wz),   1 − 2(x²+z²), 2(yz − wx)  ],
         [2(xz − wy),   2(yz + wx),   1 − 2(x²+y²)]]

    Non-unit input is read as the rotation it represents (the ``2`` becomes ``2/|q|²``).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Non-zero quaternions.

    Returns
    -------
    numpy.ndarray, shape (..., 3, 3)
        Proper orthogonal matrices; for an orientation, sensor-to-world.
    """
    if _backend.quat and (out := _backend.quat.to_matrix(q)) is not None:
        return out  # compiled core (gimbalkit.backend); None: not handled, the code below validates
    q = _as_quat(q, "q")
    if q.ndim == 1:
        return np.array(to_matrix_s(_unit_list(q, "q")))
    try:
        out = _blockwise(_matrix_kernel, q.shape[:-1], 9, q)
    except _ZeroNorm:
        _check_nonzero(_norm2(q), "q")
        raise
    return out.reshape(q.shape[:-1] + (3, 3))


def _matrix_kernel(out, q):
    w, x, y, z = _split(q)
    n2 = w * w + x * x + y * y + z * z
    if (n2 < _ZERO_NORM2).any():
        raise _ZeroNorm
    s = 2.0 / n2
    xs, ys, zs = x * s, y * s, z * s
    wx, wy, wz = w * xs, w * ys, w * zs
    xx, xy, xz = x * xs, x * ys, x * zs
    yy, yz, zz = y * ys, y * zs, z * zs
    out[..., 0] = 1.0 - (yy + zz)
    out[..., 1] = xy - wz
    out[..., 2] = xz + wy
    out[..., 3] = xy + wz
    out[..., 4] = 1.0 - (xx + zz)
    out[..., 5] = yz - wx
    out[..., 6] = xz - wy
    out[..., 7] = yz + wx
    out[..., 8] = 1.0 - (xx + yy)


def from_matrix(m) -> np.ndarray:
    """Unit quaternions (``w ≥ 0``) of rotation matrices.

    Shepperd's method as written by Markley (2008): of the four equivalent formulas,
    use the one whose pivot ``max(trace, m00, m11, m22)`` is largest, so the divisor is
    never small; the result is then normalised. Slightly non-orthogonal input (e.g.
    accumulated rounding, a float32 round trip) gives the nearby rotation without
    blowing up.

    Parameters
    ----------
    m : array_like, shape (..., 3, 3)
        Rotation matrices (proper, orthogonal up to small errors).

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Unit quaternions with non-negative scalar part.
    """
    if _backend.quat and (out := _backend.quat.from_matrix(m)) is not None:
        return out  # compiled core (gimbalkit.backend); None: not handled, the code below validates
    m = _real_array(m, "m", "array_like of real numbers, shape (..., 3, 3) (rotation matrices)")
    if m.ndim < 2 or m.shape[-2:] != (3, 3):
        raise ValueError(f"m must have shape (..., 3, 3) (rotation matrices); got shape {m.shape}")
    _check_finite(m, "m")
    if m.ndim == 2:
        return np.array(from_matrix_s(m.tolist()))
    lead = m.shape[:-2]
    return _blockwise(_from_matrix_kernel, lead, 4, m.reshape(lead + (9,)))


def _from_matrix_kernel(out, f):
    f = f.reshape(-1, 9)
    o = out.reshape(-1, 4)
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = _split(f)
    tr = m00 + m11 + m22
    # Pivot on the largest of trace and diagonal (equivalently of 4w², 4x², 4y², 4z²).
    branch = np.argmax(np.stack((tr, m00, m11, m22), axis=-1), axis=-1)
    # Branch 0 for every row first, then overwrite the rows of the other branches: each
    # formula gives 4·c·q, c the pivot component, normalised below.
    o[:, 0] = 1.0 + tr
    o[:, 1] = m21 - m12
    o[:, 2] = m02 - m20
    o[:, 3] = m10 - m01
    for b, diag in ((1, m00), (2, m11), (3, m22)):
        sel = np.flatnonzero(branch == b)
        if sel.size == 0:
            continue
        r = f[sel]
        s01, s02, s12 = r[:, 1] + r[:, 3], r[:, 2] + r[:, 6], r[:, 5] + r[:, 7]
        piv = 1.0 + 2.0 * diag[sel] - tr[sel]
        if b == 1:
            o[sel] = np.stack((r[:, 7] - r[:, 5], piv, s01, s02), axis=-1)
        elif b == 2:
            o[sel] = np.stack((r[:, 2] - r[:, 6], s01, piv, s12), axis=-1)
        else:
            o[sel] = np.stack((r[:, 3] - r[:, 1], s02, s12, piv), axis=-1)
    # The four pivots 1+tr, 1+2m_ii−tr sum to 4, so the chosen one is ≥ 1 and the norm
    # below is never small, whatever the input. Sign: w ≥ 0.
    scale = np.where(o[:, 0] < 0.0, -1.0, 1.0) / np.sqrt(np.einsum("ij,ij->i", o, o))
    o *= scale[:, None]

# --------------------------------------------------------------------------- rotation


def rotate(q, v) -> np.ndarray:
    """Rotate vectors: ``v' = q v q⁻¹`` (sensor → world for an orientation ``q``).

    Computed without forming a matrix, as ``v + w t + u × t`` with ``t = (2/|q|²) u × v``
    (``q = (w, u)``).

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Non-zero quaternions.
    v : array_like, shape (..., 3)
        Vectors, any unit; leading axes broadcast with ``q``.

    Returns
    -------
    numpy.ndarray, shape broadcast(q[..., 0], v[..., 0]) + (3,)
        Rotated vectors, same unit as ``v``.
    """
    if _backend.quat and (out := _backend.quat.rotate(q, v)) is not None:
        return out  # compiled core (gimbalkit.backend); None: not handled, the code below validates
    q = _as_quat(q, "q")
    v = _as_vec(v, "v")
    if q.ndim == 1 and v.ndim == 1:
        return np.array(rotate_s(_unit_list(q, "q"), v.tolist()))
    lead = np.broadcast_shapes(q.shape[:-1], v.shape[:-1])
    try:
        return _blockwise(_rotate_kernel, lead, 3, q, v)
    except _ZeroNorm:
        _check_nonzero(_norm2(q), "q")
        raise


def _rotate_kernel(out, q, v):
    w, x, y, z = _split(q)
    vx, vy, vz = _split(v)
    n2 = w * w + x * x + y * y + z * z
    if (n2 < _ZERO_NORM2).any():
        raise _ZeroNorm
    s = 2.0 / n2
    tx = s * (y * vz - z * vy)
    ty = s * (z * vx - x * vz)
    tz = s * (x * vy - y * vx)
    out[..., 0] = vx + w * tx + (y * tz - z * ty)
    out[..., 1] = vy + w * ty + (z * tx - x * tz)
    out[..., 2] = vz + w * tz + (x * ty - y * tx)


def slerp(q0, q1, t) -> np.ndarray:
    """Spherical linear interpolation along the shortest arc.

    ``slerp(q0, q1, t) = q0 ⊗ (q0⁻¹ ⊗ q1)^t``: constant angular velocity, ``t = 0`` gives
    ``q0`` and ``t = 1`` gives ``q1`` (as ``−q1`` when that is the shorter way: the same
    rotation). The angle θ between the inputs on the unit sphere (half their relative
    rotation angle) comes from the chord, ``2·asin(|q1 − q0| / 2)``, with the argument
    clamped to 1: exact as θ → 0, where ``acos(q0·q1)`` loses half its digits. When θ is
    below :data:`SLERP_NLERP_THRESHOLD` rad the inputs are lerped and renormalised, so
    quaternions 1e-9 rad apart give no NaN. ``t`` outside [0, 1] extrapolates.

    Parameters
    ----------
    q0, q1 : array_like, shape (..., 4)
        Non-zero quaternions (normalised here).
    t : array_like, shape (...)
        Interpolation parameters; scalar or array, broadcasting with the leading axes of
        ``q0`` and ``q1``.

    Returns
    -------
    numpy.ndarray, shape broadcast(q0[..., 0], q1[..., 0], t) + (4,)
        Unit quaternions.
    """
    if _backend.quat and (out := _backend.quat.slerp(q0, q1, t, SLERP_NLERP_THRESHOLD)) is not None:
        return out  # compiled core (gimbalkit.backend); None: not handled, the code below validates
    q0 = _as_quat(q0, "q0")
    q1 = _as_quat(q1, "q1")
    t = _as_values(t, "t", "interpolation parameters")
    if q0.ndim == 1 and q1.ndim == 1 and t.ndim == 0:
        return np.array(slerp_s(_unit_list(q0, "q0"), _unit_list(q1, "q1"), float(t)))
    lead = np.broadcast_shapes(q0.shape[:-1], q1.shape[:-1], t.shape)
    try:
        return _blockwise(_slerp_kernel, lead, 4, q0, q1, t[..., None])
    except _ZeroNorm:
        _check_nonzero(_norm2(q0), "q0")
        _check_nonzero(_norm2(q1), "q1")
        raise


def _slerp_kernel(out, q0, q1, t):
    t = t[..., 0]
    a0, a1, a2, a3 = _split(q0)
    b0, b1, b2, b3 = _split(q1)
    n0 = a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3
    n1 = b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3
    if (n0 < _ZERO_NORM2).any() or (n1 < _ZERO_NORM2).any():
        raise _ZeroNorm
    # Normalisation is folded into per-row scales k0, k1 (no normalised copies); the
    # shortest arc (q1 and −q1 are the same rotation) into the sign of k1.
    k0 = 1.0 / np.sqrt(n0)
    k1 = 1.0 / np.sqrt(n1)
    k1 = np.where(a0 * b0 + a1 * b1 + a2 * b2 + a3 * b3 < 0.0, -k1, k1)
    # θ, the angle between the unit inputs on S³ (half their relative rotation angle),
    # from the chord |q1 − q0| = 2 sin(θ/2): on the shortest arc θ ≤ π/2, so the asin
    # argument stays ≤ 1/√2 where asin is well-conditioned, and it is exact as θ → 0,
    # unlike acos(q0·q1), which also needs its argument clamped.
    d0 = b0 * k1 - a0 * k0
    d1 = b1 * k1 - a1 * k0
    d2 = b2 * k1 - a2 * k0
    d3 = b3 * k1 - a3 * k0
    theta = 2.0 * np.arcsin(np.minimum(0.5 * np.sqrt(d0 * d0 + d1 * d1 + d2 * d2 + d3 * d3), 1.0))
    small = theta < SLERP_NLERP_THRESHOLD
    with np.errstate(all="ignore"):
        # Divide (not multiply by 1/sin θ): sin(θ)/sin(θ) is exactly 1, so the
        # endpoints come out exact.
        st = np.sin(theta)
        w0 = np.sin((1.0 - t) * theta) / st
        w1 = np.sin(t * theta) / st
    any_small = small.any()
    if any_small:  # nlerp weights where the inputs nearly coincide
        w0 = np.where(small, 1.0 - t, w0)
        w1 = np.where(small, t, w1)
    w0 = w0 * k0
    w1 = w1 * k1
    r0 = w0 * a0 + w1 * b0
    r1 = w0 * a1 + w1 * b1
    r2 = w0 * a2 + w1 * b2
    r3 = w0 * a3 + w1 * b3
    if any_small:  # ... and renormalise those rows
        k = np.where(small, 1.0 / np.sqrt(r0 * r0 + r1 * r1 + r2 * r2 + r3 * r3), 1.0)
        r0, r1, r2, r3 = r0 * k, r1 * k, r2 * k, r3 * k
    out[..., 0] = r0
    out[..., 1] = r1
    out[..., 2] = r2
    out[..., 3] = r3


def angle_between(p, q) -> np.ndarray:
    """Angle of the rotation taking ``p`` to ``q`` (of ``p⁻¹ ⊗ q``), rad in [0, π].

    Uses ``2·atan2(|v|, |s|)`` of ``p̄ ⊗ q``, accurate for tiny and near-π angles and
    insensitive to the signs (double cover) and norms of ``p`` and ``q``.

    Parameters
    ----------
    p, q : array_like, shape (..., 4)
        Non-zero quaternions; leading axes broadcast.

    Returns
    -------
    numpy.ndarray, shape broadcast(p[..., 0], q[..., 0])
    """
    p = _as_quat(p, "p")
    q = _as_quat(q, "q")
    if p.ndim == 1 and q.ndim == 1:
        _unit_list(p, "p")
        _unit_list(q, "q")
        return np.float64(angle_between_s(p.tolist(), q.tolist()))
    _check_nonzero(_norm2(p), "p")
    _check_nonzero(_norm2(q), "q")
    lead = np.broadcast_shapes(p.shape[:-1], q.shape[:-1])
    return _blockwise(_angle_kernel, lead, 1, p, q)[..., 0]


def _angle_kernel(out, p, q):
    pw, px, py, pz = _split(p)
    qw, qx, qy, qz = _split(q)
    # p̄ ⊗ q
    rw = pw * qw + px * qx + py * qy + pz * qz
    rx = pw * qx - px * qw - py * qz + pz * qy
    ry = pw * qy + px * qz - py * qw - pz * qx
    rz = pw * qz - px * qy + py * qx - pz * qw
    out[..., 0] = 2.0 * np.arctan2(np.sqrt(rx * rx + ry * ry + rz * rz), np.abs(rw))

# --------------------------------------------------------------------------- exp / log


def exp(q) -> np.ndarray:
    """Quaternion exponential ``exp(s, v) = e^s (cos|v|, sin|v| v/|v|)``.

    For a pure quaternion ``(0, θ/2 n)`` this is the rotation by θ about ``n``; see
    :func:`from_rotvec` for rotation vectors.

    Parameters
    ----------
    q : array_like, shape (..., 4)

    Returns
    -------
    numpy.ndarray, shape (..., 4)
    """
    q = _as_quat(q, "q")
    w = q[..., 0]
    v = q[..., 1:]
    vn = np.sqrt(np.einsum("...i,...i->...", v, v))
    ew = np.exp(w)
    # np.sinc(x) = sin(πx)/(πx) is exact at 0, so sin|v|/|v| needs no branch.
    k = ew * np.sinc(vn / np.pi)
    out = np.empty(q.shape, dtype=np.float64)
    out[..., 0] = ew * np.cos(vn)
    out[..., 1:] = v * k[..., None]
    return out


def log(q) -> np.ndarray:
    """Quaternion logarithm ``log q = (ln|q|, atan2(|v|, s) v/|v|)``, inverse of :func:`exp`.

    The vector part has length in [0, π]; for a unit quaternion it is half the rotation
    vector (``θ/2 n``). For negative real ``q`` the direction is undefined and ``x`` is
    used.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Non-zero quaternions.

    Returns
    -------
    numpy.ndarray, shape (..., 4)
    """
    q = _as_quat(q, "q")
    n2 = _norm2(q)
    _check_nonzero(n2, "q")
    w = q[..., 0]
    v = q[..., 1:]
    vn = np.sqrt(np.einsum("...i,...i->...", v, v))
    phi = np.arctan2(vn, w)
    with np.errstate(all="ignore"):
        # φ/|v| → 1/w as |v| → 0 with w > 0.
        k = np.where(vn > 0, phi / vn, 1.0 / w)
    out = np.empty(q.shape, dtype=np.float64)
    out[..., 0] = 0.5 * np.log(n2)
    out[..., 1:] = v * k[..., None]
    neg_real = (vn == 0) & (w < 0)
    if neg_real.any():
        out[neg_real, 1:] = (np.pi, 0.0, 0.0)
    return out


def from_rotvec(r) -> np.ndarray:
    """Unit quaternions of rotation vectors: ``exp((0, r/2))``.

    Parameters
    ----------
    r : array_like, shape (..., 3)
        Rotation vectors ``θ n``: axis times angle, rad.

    Returns
    -------
    numpy.ndarray, shape (..., 4)
    """
    r = _as_vec(r, "r")
    theta = np.sqrt(np.einsum("...i,...i->...", r, r))
    # sin(θ/2)/θ = sinc(θ/2π)/2 with numpy's normalised sinc, exact at θ = 0.
    k = 0.5 * np.sinc(theta / (2.0 * np.pi))
    out = np.empty(r.shape[:-1] + (4,), dtype=np.float64)
    out[..., 0] = np.cos(0.5 * theta)
    out[..., 1:] = r * k[..., None]
    return out


def to_rotvec(q) -> np.ndarray:
    """Rotation vectors ``θ n`` (rad) of quaternions, with θ in [0, π].

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Non-zero quaternions; ``q`` and ``−q`` give the same vector.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
    """
    q = _as_quat(q, "q")
    _check_nonzero(_norm2(q), "q")
    w = q[..., 0]
    v = q[..., 1:]
    vn = np.sqrt(np.einsum("...i,...i->...", v, v))
    aw = np.abs(w)
    angle = 2.0 * np.arctan2(vn, aw)
    with np.errstate(all="ignore"):
        # θ/|v| → 2/|w| as |v| → 0.
        k = np.where(vn > 0, angle / vn, 2.0 / aw)
    k = np.where(w < 0, -k, k)
    return v * k[..., None]


def integrate(q, omega, dt) -> np.ndarray:
    """Advance an orientation by a constant body rate: ``q ⊗ exp((0, ω dt / 2))``.

    The exact exponential-map step for a rate ``ω`` constant over ``dt`` in the body
    (sensor) frame, as a gyroscope measures it; the result is renormalised, so unit norm
    holds to rounding over any number of steps.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Sensor-to-world orientations.
    omega : array_like, shape (..., 3)
        Body angular rates, rad/s, sensor frame.
    dt : float or array_like, shape (...)
        Step lengths, s (broadcast with the leading axes).

    Returns
    -------
    numpy.ndarray, shape broadcast(...) + (4,)
        Unit quaternions.
    """
    q = _as_quat(q, "q")
    omega = _as_vec(omega, "omega")
    dt = _as_values(dt, "dt", "time steps in s")
    if q.ndim == 1 and omega.ndim == 1 and dt.ndim == 0:
        c = q.tolist()
        if c[0] * c[0] + c[1] * c[1] + c[2] * c[2] + c[3] * c[3] < _ZERO_NORM2:
            raise ValueError("q must be non-zero quaternions; found a zero-norm quaternion")
        wx, wy, wz = omega.tolist()
        return np.array(integrate_s(c, wx, wy, wz, float(dt)))
    lead = np.broadcast_shapes(q.shape[:-1], omega.shape[:-1], dt.shape)
    try:
        return _blockwise(_integrate_kernel, lead, 4, q, omega, dt[..., None])
    except _ZeroNorm:
        _check_nonzero(_norm2(q), "q")
        raise


def _integrate_kernel(out, q, omega, dt):
    r = omega * dt
    theta = np.sqrt(np.einsum("...i,...i->...", r, r))
    # exp((0, r/2)) = (cos(θ/2), sin(θ/2)/θ · r); sin(θ/2)/θ = sinc(θ/2π)/2 with numpy's
    # normalised sinc, exact at θ = 0.
    c = np.cos(0.5 * theta)
    k = 0.5 * np.sinc(theta / (2.0 * np.pi))
    bx, by, bz = r[..., 0] * k, r[..., 1] * k, r[..., 2] * k
    aw, ax, ay, az = _split(q)
    w = aw * c - ax * bx - ay * by - az * bz
    x = aw * bx + ax * c + ay * bz - az * by
    y = aw * by - ax * bz + ay * c + az * bx
    z = aw * bz + ax * by - ay * bx + az * c
    n2 = w * w + x * x + y * y + z * z
    if (n2 < _ZERO_NORM2).any():
        raise _ZeroNorm
    inv = 1.0 / np.sqrt(n2)
    out[..., 0] = w * inv
    out[..., 1] = x * inv
    out[..., 2] = y * inv
    out[..., 3] = z * inv


# --------------------------------------------------------------------------- world frames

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
    v = _as_vec(v, "v")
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
    q = _as_quat(q, "q")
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


# --------------------------------------------------------------------------- scalar path
# Plain-float versions for per-sample loops: tuples in, tuples out, no numpy, no checks.


def mul_s(a, b):
    """Hamilton product ``a ⊗ b`` of two 4-tuples ``(w, x, y, z)``; returns a 4-tuple."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def conj_s(q):
    """Conjugate ``(w, −x, −y, −z)`` of a 4-tuple."""
    w, x, y, z = q
    return (w, -x, -y, -z)


def norm_s(q):
    """Euclidean norm of a 4-tuple, float."""
    w, x, y, z = q
    return math.sqrt(w * w + x * x + y * y + z * z)


def normalize_s(q):
    """``q / |q|`` for a 4-tuple; ValueError on a zero (or NaN) norm."""
    w, x, y, z = q
    n2 = w * w + x * x + y * y + z * z
    if not n2 >= _ZERO_NORM2:  # also catches NaN
        raise ValueError(f"q must be a non-zero, finite quaternion; got {tuple(q)!r}")
    k = 1.0 / math.sqrt(n2)
    return (w * k, x * k, y * k, z * k)


def rotate_s(q, v):
    """``q v q*`` for a unit 4-tuple ``q`` and a 3-tuple ``v`` (sensor → world)."""
    w, x, y, z = q
    vx, vy, vz = v
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (
        vx + w * tx + (y * tz - z * ty),
        vy + w * ty + (z * tx - x * tz),
        vz + w * tz + (x * ty - y * tx),
    )


def rotate_inv_s(q, v):
    """``q* v q`` for a unit 4-tuple ``q`` and a 3-tuple ``v`` (world → sensor)."""
    w, x, y, z = q
    return rotate_s((w, -x, -y, -z), v)


def to_matrix_s(q):
    """Rotation matrix of a unit 4-tuple, as a tuple of three row 3-tuples."""
    w, x, y, z = q
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return (
        (1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)),
        (2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)),
        (2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)),
    )


def from_matrix_s(m):
    """Unit 4-tuple (``w ≥ 0``) of a 3×3 rotation matrix given as three row sequences.

    Shepperd/Markley pivot as in :func:`from_matrix`; tolerant of slight non-orthogonality.
    """
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = m
    tr = m00 + m11 + m22
    if tr >= m00 and tr >= m11 and tr >= m22:
        w, x, y, z = 1.0 + tr, m21 - m12, m02 - m20, m10 - m01
    elif m00 >= m11 and m00 >= m22:
        w, x, y, z = m21 - m12, 1.0 + 2.0 * m00 - tr, m01 + m10, m02 + m20
    elif m11 >= m22:
        w, x, y, z = m02 - m20, m01 + m10, 1.0 + 2.0 * m11 - tr, m12 + m21
    else:
        w, x, y, z = m10 - m01, m02 + m20, m12 + m21, 1.0 + 2.0 * m22 - tr
    k = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    if w < 0.0:
        k = -k
    return (w * k, x * k, y * k, z * k)


def from_rotvec_s(r):
    """Unit 4-tuple of a rotation-vector 3-tuple ``θ n`` (rad)."""
    rx, ry, rz = r
    theta = math.sqrt(rx * rx + ry * ry + rz * rz)
    # sin(θ/2)/θ is accurate for tiny θ (sin keeps relative precision); only 0 is special.
    k = math.sin(0.5 * theta) / theta if theta > 0.0 else 0.5
    return (math.cos(0.5 * theta), rx * k, ry * k, rz * k)


def to_rotvec_s(q):
    """Rotation-vector 3-tuple (rad, angle in [0, π]) of a non-zero 4-tuple."""
    w, x, y, z = q
    vn = math.sqrt(x * x + y * y + z * z)
    aw = abs(w)
    k = 2.0 * math.atan2(vn, aw) / vn if vn > 0.0 else 2.0 / aw
    if w < 0.0:
        k = -k
    return (x * k, y * k, z * k)


def integrate_s(q, wx, wy, wz, dt):
    """``q ⊗ exp((0, ω dt/2))`` renormalised; ``ω = (wx, wy, wz)`` body rate in rad/s, ``dt`` in s."""
    rx, ry, rz = wx * dt, wy * dt, wz * dt
    theta = math.sqrt(rx * rx + ry * ry + rz * rz)
    k = math.sin(0.5 * theta) / theta if theta > 0.0 else 0.5
    c = math.cos(0.5 * theta)
    bx, by, bz = rx * k, ry * k, rz * k
    aw, ax, ay, az = q
    w = aw * c - ax * bx - ay * by - az * bz
    x = aw * bx + ax * c + ay * bz - az * by
    y = aw * by - ax * bz + ay * c + az * bx
    z = aw * bz + ax * by - ay * bx + az * c
    n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
    return (w * n, x * n, y * n, z * n)


def slerp_s(a, b, t):
    """Shortest-arc slerp of two unit 4-tuples for one float ``t`` (see :func:`slerp`)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    if aw * bw + ax * bx + ay * by + az * bz < 0.0:
        bw, bx, by, bz = -bw, -bx, -by, -bz
    dw, dx, dy, dz = bw - aw, bx - ax, by - ay, bz - az
    theta = 2.0 * math.asin(min(0.5 * math.sqrt(dw * dw + dx * dx + dy * dy + dz * dz), 1.0))
    if theta < SLERP_NLERP_THRESHOLD:
        w0, w1 = 1.0 - t, t
        w = w0 * aw + w1 * bw
        x = w0 * ax + w1 * bx
        y = w0 * ay + w1 * by
        z = w0 * az + w1 * bz
        n = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)
        return (w * n, x * n, y * n, z * n)
    st = math.sin(theta)
    w0 = math.sin((1.0 - t) * theta) / st
    w1 = math.sin(t * theta) / st
    return (w0 * aw + w1 * bw, w0 * ax + w1 * bx, w0 * ay + w1 * by, w0 * az + w1 * bz)


def angle_between_s(p, q):
    """Rotation angle of ``p⁻¹ ⊗ q`` in rad, [0, π], for two non-zero 4-tuples."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    rw = pw * qw + px * qx + py * qy + pz * qz
    rx = pw * qx - px * qw - py * qz + pz * qy
    ry = pw * qy + px * qz - py * qw - pz * qx
    rz = pw * qz - px * qy + py * qx - pz * qw
    return 2.0 * math.atan2(math.sqrt(rx * rx + ry * ry + rz * rz), abs(rw))


# Euler angles live in their own module; imported last because it builds on the above.
from gimbalkit.euler import (  # noqa: E402
    GIMBAL_LOCK_TOLERANCE,
    GimbalLockWarning,
    from_euler,
    to_euler,
)
