"""The scalar fast path of :mod:`gimbalkit.quat`: plain floats for per-sample loops.

Tuples in, tuples out, no numpy, no validation, no broadcasting (see the table in
:mod:`gimbalkit.quat`).
"""

from __future__ import annotations

import math

from gimbalkit.quat._checks import ZERO_NORM2

#: Below this angle θ between the two unit inputs on S³ (rad; half their relative
#: rotation angle) :func:`slerp` interpolates linearly and renormalises: the weights
#: ``sin(tθ)/sin θ`` lose precision as θ → 0, while nlerp's deviation from slerp is
#: O(θ³) (< 1e-18 rad here).
SLERP_NLERP_THRESHOLD = 1e-6


def mul_unpacked_s(aw, ax, ay, az, bw, bx, by, bz):
    """Hamilton product ``a ⊗ b`` on the eight components; returns a 4-tuple.

    The form of :func:`mul_s` for loops that hold quaternions as separate floats (no
    tuple to build per product). The components may also be numpy arrays of one shape:
    the arithmetic is elementwise, in the same order.
    """
    return (
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    )


def mul_s(a, b):
    """Hamilton product ``a ⊗ b`` of two 4-tuples ``(w, x, y, z)``; returns a 4-tuple."""
    return mul_unpacked_s(*a, *b)


def conj_s(q):
    """Conjugate ``(w, −x, −y, −z)`` of a 4-tuple."""
    w, x, y, z = q
    return (w, -x, -y, -z)


def norm_s(q):
    """Euclidean norm of a 4-tuple, float."""
    w, x, y, z = q
    return math.sqrt(w * w + x * x + y * y + z * z)


def normalize_s(q):
    """``q / |q|`` for a 4-tuple; ValueError on a zero, infinite or NaN norm."""
    w, x, y, z = q
    n2 = w * w + x * x + y * y + z * z
    if not ZERO_NORM2 <= n2 < math.inf:  # also catches NaN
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


def from_axis_angle_s(axis, angle):
    """Unit 4-tuple of the rotation by ``angle`` (rad) about a unit 3-tuple ``axis``."""
    ax, ay, az = axis
    s = math.sin(0.5 * angle)
    return (math.cos(0.5 * angle), ax * s, ay * s, az * s)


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
