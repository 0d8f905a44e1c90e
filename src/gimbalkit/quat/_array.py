"""The batch array functions of :mod:`gimbalkit.quat`: quaternions ``(..., 4)``.

Each function validates its arguments (:mod:`gimbalkit.quat._checks`), hands a float
array to the compiled core when that backend is active (:mod:`gimbalkit.backend`), runs
one quaternion on the scalar path and larger inputs through a numpy kernel evaluated in
cache-sized blocks.
"""

from __future__ import annotations

import numpy as np

from gimbalkit.quat import _glue
from gimbalkit.quat._blocks import blockwise, norm2, split, stack
from gimbalkit.quat._checks import (
    ZERO_NORM2,
    ZeroNorm,
    as_quat,
    as_values,
    as_vec,
    check_finite,
    check_nonzero,
    real_array,
    unit_list,
)
from gimbalkit.quat._scalar import (
    SLERP_NLERP_THRESHOLD,
    angle_between_s,
    from_matrix_s,
    integrate_s,
    mul_s,
    rotate_s,
    slerp_s,
    to_matrix_s,
)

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
    if _glue.compiled and (out := _glue.compiled.multiply(p, q)) is not None:
        return out  # compiled core (gimbalkit.quat._glue); None: not handled, the code below validates
    p = as_quat(p, "p")
    q = as_quat(q, "q")
    if p.ndim == 1 and q.ndim == 1:  # one product: float arithmetic beats numpy dispatch
        return np.array(mul_s(p.tolist(), q.tolist()))
    return blockwise(_mul_kernel, np.broadcast_shapes(p.shape[:-1], q.shape[:-1]), 4, p, q)


def _mul_kernel(out, p, q):
    pw, px, py, pz = split(p)
    qw, qx, qy, qz = split(q)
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
    q = as_quat(q, "q")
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
    q = as_quat(q, "q")
    return np.sqrt(norm2(q))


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
    q = as_quat(q, "q")
    n2 = norm2(q)
    check_nonzero(n2, "q")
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
    q = as_quat(q, "q")
    if q.ndim == 1:
        return np.array(unit_list(q, "q"))
    n2 = norm2(q)
    check_nonzero(n2, "q")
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
    axis = as_vec(axis, "axis")
    angle = as_values(angle, "angle", "rotation angles in rad")
    n = np.sqrt(np.einsum("...i,...i->...", axis, axis))
    if (n == 0).any():
        raise ValueError("axis must be non-zero 3-vectors; found a zero-length axis")
    half = 0.5 * angle
    s = np.sin(half) / n
    c = np.cos(half)
    shape = np.broadcast_shapes(axis.shape[:-1], angle.shape)
    ax, ay, az = split(axis)
    return stack(shape, c, s * ax, s * ay, s * az)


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
    q = as_quat(q, "q")
    check_nonzero(norm2(q), "q")
    w = q[..., 0]
    v = q[..., 1:]
    # |v| with the components scaled by the largest first: the squares of components
    # below ~1e-154 underflow into subnormals, and v / |v| would no longer be unit.
    m = np.max(np.abs(v), axis=-1)
    with np.errstate(all="ignore"):
        u = v / np.where(m > 0, m, 1.0)[..., None]
    un = np.sqrt(np.einsum("...i,...i->...", u, u))
    vn = m * un
    angle = 2.0 * np.arctan2(vn, np.abs(w))
    # Flip the axis with the sign of w so that the angle stays in [0, π]. The axis is the
    # scaled u over its norm (in [1, √3]), not v / |v|: 1/|v| overflows for subnormal |v|.
    sign = np.where(w < 0, -1.0, 1.0)
    with np.errstate(all="ignore"):
        axis = u * (sign / un)[..., None]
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
    if _glue.compiled and (out := _glue.compiled.to_matrix(q)) is not None:
        return out  # compiled core (gimbalkit.quat._glue); None: not handled, the code below validates
    q = as_quat(q, "q")
    if q.ndim == 1:
        return np.array(to_matrix_s(unit_list(q, "q")))
    try:
        out = blockwise(_matrix_kernel, q.shape[:-1], 9, q)
    except ZeroNorm:
        check_nonzero(norm2(q), "q")
        raise
    return out.reshape(q.shape[:-1] + (3, 3))


def _matrix_kernel(out, q):
    w, x, y, z = split(q)
    n2 = w * w + x * x + y * y + z * z
    if (n2 < ZERO_NORM2).any():
        raise ZeroNorm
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
    if _glue.compiled and (out := _glue.compiled.from_matrix(m)) is not None:
        return out  # compiled core (gimbalkit.quat._glue); None: not handled, the code below validates
    m = real_array(m, "m", "array_like of real numbers, shape (..., 3, 3) (rotation matrices)")
    if m.ndim < 2 or m.shape[-2:] != (3, 3):
        raise ValueError(f"m must have shape (..., 3, 3) (rotation matrices); got shape {m.shape}")
    check_finite(m, "m")
    if m.ndim == 2:
        return np.array(from_matrix_s(m.tolist()))
    lead = m.shape[:-2]
    return blockwise(_from_matrix_kernel, lead, 4, m.reshape(lead + (9,)))


def _from_matrix_kernel(out, f):
    f = f.reshape(-1, 9)
    o = out.reshape(-1, 4)
    m00, m01, m02, m10, m11, m12, m20, m21, m22 = split(f)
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
    if _glue.compiled and (out := _glue.compiled.rotate(q, v)) is not None:
        return out  # compiled core (gimbalkit.quat._glue); None: not handled, the code below validates
    q = as_quat(q, "q")
    v = as_vec(v, "v")
    if q.ndim == 1 and v.ndim == 1:
        return np.array(rotate_s(unit_list(q, "q"), v.tolist()))
    lead = np.broadcast_shapes(q.shape[:-1], v.shape[:-1])
    try:
        return blockwise(_rotate_kernel, lead, 3, q, v)
    except ZeroNorm:
        check_nonzero(norm2(q), "q")
        raise


def _rotate_kernel(out, q, v):
    w, x, y, z = split(q)
    vx, vy, vz = split(v)
    n2 = w * w + x * x + y * y + z * z
    if (n2 < ZERO_NORM2).any():
        raise ZeroNorm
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
    if _glue.compiled and (out := _glue.compiled.slerp(q0, q1, t, SLERP_NLERP_THRESHOLD)) is not None:
        return out  # compiled core (gimbalkit.quat._glue); None: not handled, the code below validates
    q0 = as_quat(q0, "q0")
    q1 = as_quat(q1, "q1")
    t = as_values(t, "t", "interpolation parameters")
    if q0.ndim == 1 and q1.ndim == 1 and t.ndim == 0:
        return np.array(slerp_s(unit_list(q0, "q0"), unit_list(q1, "q1"), float(t)))
    lead = np.broadcast_shapes(q0.shape[:-1], q1.shape[:-1], t.shape)
    try:
        return blockwise(_slerp_kernel, lead, 4, q0, q1, t[..., None])
    except ZeroNorm:
        check_nonzero(norm2(q0), "q0")
        check_nonzero(norm2(q1), "q1")
        raise


def _slerp_kernel(out, q0, q1, t):
    t = t[..., 0]
    a0, a1, a2, a3 = split(q0)
    b0, b1, b2, b3 = split(q1)
    n0 = a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3
    n1 = b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3
    if (n0 < ZERO_NORM2).any() or (n1 < ZERO_NORM2).any():
        raise ZeroNorm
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


def angle_between(p, q) -> np.ndarray | np.float64:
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
    p = as_quat(p, "p")
    q = as_quat(q, "q")
    if p.ndim == 1 and q.ndim == 1:
        unit_list(p, "p")
        unit_list(q, "q")
        return np.float64(angle_between_s(p.tolist(), q.tolist()))
    check_nonzero(norm2(p), "p")
    check_nonzero(norm2(q), "q")
    lead = np.broadcast_shapes(p.shape[:-1], q.shape[:-1])
    return blockwise(_angle_kernel, lead, 1, p, q)[..., 0]


def _angle_kernel(out, p, q):
    pw, px, py, pz = split(p)
    qw, qx, qy, qz = split(q)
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
    q = as_quat(q, "q")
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
    q = as_quat(q, "q")
    n2 = norm2(q)
    check_nonzero(n2, "q")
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
    r = as_vec(r, "r")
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
    q = as_quat(q, "q")
    check_nonzero(norm2(q), "q")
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
    q = as_quat(q, "q")
    omega = as_vec(omega, "omega")
    dt = as_values(dt, "dt", "time steps in s")
    if q.ndim == 1 and omega.ndim == 1 and dt.ndim == 0:
        c = q.tolist()
        if c[0] * c[0] + c[1] * c[1] + c[2] * c[2] + c[3] * c[3] < ZERO_NORM2:
            raise ValueError("q must be non-zero quaternions; found a zero-norm quaternion")
        wx, wy, wz = omega.tolist()
        return np.array(integrate_s(c, wx, wy, wz, float(dt)))
    lead = np.broadcast_shapes(q.shape[:-1], omega.shape[:-1], dt.shape)
    try:
        return blockwise(_integrate_kernel, lead, 4, q, omega, dt[..., None])
    except ZeroNorm:
        check_nonzero(norm2(q), "q")
        raise


def _integrate_kernel(out, q, omega, dt):
    r = omega * dt
    theta = np.sqrt(np.einsum("...i,...i->...", r, r))
    # exp((0, r/2)) = (cos(θ/2), sin(θ/2)/θ · r); sin(θ/2)/θ = sinc(θ/2π)/2 with numpy's
    # normalised sinc, exact at θ = 0.
    c = np.cos(0.5 * theta)
    k = 0.5 * np.sinc(theta / (2.0 * np.pi))
    bx, by, bz = r[..., 0] * k, r[..., 1] * k, r[..., 2] * k
    aw, ax, ay, az = split(q)
    w = aw * c - ax * bx - ay * by - az * bz
    x = aw * bx + ax * c + ay * bz - az * by
    y = aw * by - ax * bz + ay * c + az * bx
    z = aw * bz + ax * by - ay * bx + az * c
    n2 = w * w + x * x + y * y + z * z
    if (n2 < ZERO_NORM2).any():
        raise ZeroNorm
    inv = 1.0 / np.sqrt(n2)
    out[..., 0] = w * inv
    out[..., 1] = x * inv
    out[..., 2] = y * inv
    out[..., 3] = z * inv
