"""Euler angles ⇄ quaternions, all 12 sequences, with gimbal-lock detection.

Part of :mod:`gimbalkit.quat`; import the names from there.

Conventions
-----------
* Sequences are spelled as in scipy: three letters from ``xyz``, no two consecutive
  equal. Uppercase is intrinsic (rotations about the moving, body axes), lowercase is
  extrinsic (about the fixed, world axes). The six Tait–Bryan sequences use three
  distinct axes (``"ZYX"``: yaw, pitch, roll), the six proper-Euler ones repeat the first
  axis (``"ZXZ"``).
* Intrinsic ``"ABC"`` with angles ``(a, b, c)`` is ``q = e_A(a) ⊗ e_B(b) ⊗ e_C(c)``;
  extrinsic ``"abc"`` is ``q = e_c(c) ⊗ e_b(b) ⊗ e_a(a)`` (``e_A(θ)`` the rotation by θ
  about axis A). So ``"ZYX"`` with (yaw, pitch, roll) is the usual sensor-to-world
  aerospace orientation, and equals ``"xyz"`` with (roll, pitch, yaw).
* Angles are radians unless ``degrees=True``; shapes ``(..., 3)`` ⇄ ``(..., 4)``.
* :func:`to_euler` returns the first and third angles in [−π, π]; the middle angle in
  [−π/2, π/2] (Tait–Bryan) or [0, π] (proper Euler).

Gimbal lock
-----------
When the middle angle is within ``tolerance`` (default :data:`GIMBAL_LOCK_TOLERANCE`,
1e-7 rad) of its singular value (±π/2 Tait–Bryan; 0 or π proper Euler), only the sum or
difference of the first and third angles is defined. :func:`to_euler` then sets the third
angle to 0, puts the whole rotation about the locked axis into the first, keeps the
middle angle as measured, and warns once per call with :class:`GimbalLockWarning`. The
triple is valid and ``from_euler(seq, to_euler(q, seq))`` gives the same rotation: to
rounding at the lock itself, and within twice the distance from the lock (so at most
``2·tolerance`` rad) inside the band, because a triple with a zero third angle cannot
hold the tiny out-of-lock part. Outside the band the general formula is used; it
reproduces the rotation to rounding, though its first and third angles are individually
ill-conditioned there (error ≈ 1e-16 / distance rad), as any Euler decomposition is.

Algorithm
---------
``to_euler`` follows the direct quaternion method of Bernardes & Viollet, "Quaternion to
Euler angles conversion: a direct, general and computationally efficient method",
PLoS ONE 17(11): e0276302 (2022), doi:10.1371/journal.pone.0276302, written here for the
product form above: a Tait–Bryan sequence ``i, j, k`` is turned into the proper sequence
``i, j, i`` by right-multiplying with a fixed 90° rotation about ``j``, and every angle
comes from ``atan2`` of quaternion components (no ``asin``), so precision holds up to
the singularity.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from gimbalkit.quat import _glue
from gimbalkit.quat._blocks import blockwise, norm2
from gimbalkit.quat._checks import ZERO_NORM2, ZeroNorm, as_array, as_quat, check_nonzero

__all__ = ["GimbalLockWarning", "GIMBAL_LOCK_TOLERANCE", "from_euler", "to_euler"]

#: Default distance (rad) of the middle angle from its singular value within which
#: :func:`to_euler` reports gimbal lock and sets the third angle to 0 (as scipy does).
#: Just outside it the first and third angles alone carry ~1e-9 rad rounding error
#: (∝ 1e-16 / distance); inside it the round trip is off by at most twice the distance.
GIMBAL_LOCK_TOLERANCE = 1e-7


class GimbalLockWarning(UserWarning):
    """:func:`to_euler` met a gimbal lock: the third angle was set to 0.

    Filter it like any warning, e.g.
    ``warnings.simplefilter("ignore", gimbalkit.quat.GimbalLockWarning)``.
    """


_AXES = {"x": 0, "y": 1, "z": 2}


def _parse_seq(seq):
    """(i, j, k) axis indices in product (left-to-right) order, and intrinsic flag."""
    ok = (
        isinstance(seq, str)
        and len(seq) == 3
        and (seq.isupper() or seq.islower())
        and all(c in "xyz" for c in seq.lower())
        and seq[0].lower() != seq[1].lower()
        and seq[1].lower() != seq[2].lower()
    )
    if not ok:
        raise ValueError(
            "seq must be three axes from 'xyz', all uppercase (intrinsic, e.g. 'ZYX') or "
            f"all lowercase (extrinsic, e.g. 'xyz'), no two consecutive equal; got {seq!r}"
        )
    intrinsic = seq.isupper()
    axes = [_AXES[c] for c in seq.lower()]
    if not intrinsic:
        axes.reverse()
    return axes, intrinsic


def _right_mul_axis(q, k, c, s):
    """``q ⊗ (c + s e_k)`` on a list of four components (arrays or floats alike)."""
    w, v = q[0], q[1:]
    a1, a2 = (k + 1) % 3, (k + 2) % 3
    nv = [vi * c for vi in v]
    nv[k] = nv[k] + w * s
    # v × e_k has component v[a2] on a1 and −v[a1] on a2.
    nv[a1] = nv[a1] + v[a2] * s
    nv[a2] = nv[a2] - v[a1] * s
    return [w * c - v[k] * s] + nv


def _compose(axes, c, s):
    """e_i ⊗ e_j ⊗ e_k from half-angle cosines and sines in product order."""
    i, j, k = axes
    zero = c[0] * 0.0
    q = [c[0], zero, zero, zero]
    q[1 + i] = s[0]
    q = _right_mul_axis(q, j, c[1], s[1])
    return _right_mul_axis(q, k, c[2], s[2])


def from_euler(seq, angles, degrees: bool = False) -> np.ndarray:
    """Unit quaternions from Euler angles.

    Parameters
    ----------
    seq : str
        Three-letter axis sequence, scipy spelling: uppercase intrinsic (``"ZYX"``),
        lowercase extrinsic (``"xyz"``); all 12 sequences of each kind.
    angles : array_like, shape (..., 3)
        Angles in the order of ``seq``, rad (degrees if ``degrees``).
    degrees : bool, optional
        Read ``angles`` in degrees.

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Unit quaternions ``[w, x, y, z]``: intrinsic ``e_A(a) ⊗ e_B(b) ⊗ e_C(c)``,
        extrinsic ``e_c(c) ⊗ e_b(b) ⊗ e_a(a)``.

    Raises
    ------
    ValueError
        On an unknown ``seq``, a wrong shape, or non-finite angles.
    """
    axes, intrinsic = _parse_seq(seq)
    if _glue.compiled and (out := _glue.compiled.from_euler(axes, intrinsic, angles, degrees)) is not None:
        return out  # compiled core (gimbalkit.quat._glue); None: not handled, the code below validates
    a = as_array(angles, "angles", 3, f"Euler angles for {seq!r}")
    order = (0, 1, 2) if intrinsic else (2, 1, 0)
    scale = 0.5 * (math.pi / 180.0 if degrees else 1.0)
    if a.ndim == 1:  # one rotation: plain floats
        h = [a.item(n) * scale for n in order]
        return np.array(_compose(axes, [math.cos(x) for x in h], [math.sin(x) for x in h]))

    def kernel(out, a):
        half = a * scale
        c = np.cos(half)
        s = np.sin(half)
        q = _compose(axes, [c[..., n] for n in order], [s[..., n] for n in order])
        for n in range(4):
            out[..., n] = q[n]

    return blockwise(kernel, a.shape[:-1], 4, a)


def _wrap(x):
    # Inputs lie in (−2π, 2π]; fold into [−π, π] without a remainder's rounding.
    x = np.where(x > np.pi, x - 2.0 * np.pi, x)
    return np.where(x < -np.pi, x + 2.0 * np.pi, x)


def _wrap_f(x):
    if x > math.pi:
        return x - 2.0 * math.pi
    if x < -math.pi:
        return x + 2.0 * math.pi
    return x


def to_euler(q, seq, degrees: bool = False, *, tolerance: float = GIMBAL_LOCK_TOLERANCE) -> np.ndarray:
    """Euler angles of rotations, any of the 12 sequences, intrinsic or extrinsic.

    Parameters
    ----------
    q : array_like, shape (..., 4)
        Non-zero quaternions (need not be unit; ``q`` and ``−q`` give the same angles).
    seq : str
        Axis sequence as in :func:`from_euler`.
    degrees : bool, optional
        Return degrees instead of radians.
    tolerance : float, optional
        Gimbal-lock band half-width, rad (always radians, even with ``degrees``); 0
        reports only exact locks.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
        Angles in the order of ``seq``. First and third in [−π, π]; middle in
        [−π/2, π/2] (Tait–Bryan) or [0, π] (proper Euler). At gimbal lock (middle angle
        within ``tolerance`` of its singular value) the third angle is 0.

    Warns
    -----
    GimbalLockWarning
        Once per call when any rotation is at gimbal lock.

    Raises
    ------
    ValueError
        On an unknown ``seq``, a wrong shape, NaN, or a zero-norm quaternion.
    """
    axes, intrinsic = _parse_seq(seq)
    tol = float(tolerance)
    if not (0.0 <= tol < 0.5):
        raise ValueError(f"tolerance must be a small angle in rad, 0 <= tolerance < 0.5; got {tolerance!r}")
    # compiled core (gimbalkit.quat._glue); None: not handled, the code below validates
    if _glue.compiled and (res := _glue.compiled.to_euler(axes, intrinsic, q, degrees, tol)) is not None:
        if res[1]:
            _warn_lock(seq, res[1], math.prod(res[0].shape[:-1]))
        return res[0]
    q = as_quat(q, "q")
    i, j, k = axes
    proper = i == k
    m = 3 - i - j  # the axis that is neither i nor j
    eps = 1.0 if (j - i) % 3 == 1 else -1.0  # sign of the permutation (i, j, m)
    unit = 180.0 / math.pi if degrees else 1.0
    if q.ndim == 1:  # one rotation: plain floats
        c = q.tolist()
        if c[0] * c[0] + c[1] * c[1] + c[2] * c[2] + c[3] * c[3] < ZERO_NORM2:
            raise ValueError("q must be non-zero quaternions; found a zero-norm quaternion")
        first, beta, third, locked = _to_euler_f(
            c[0], c[1 + i], c[1 + j], c[1 + m], proper, eps, intrinsic, tol
        )
        if locked:
            _warn_lock(seq, 1, 1)
        return np.array((first * unit, beta * unit, third * unit))

    n_locked = [0]

    def kernel(out, q):
        w, qi, qj, qm = q[..., 0], q[..., 1 + i], q[..., 1 + j], q[..., 1 + m]
        n2 = w * w + qi * qi + qj * qj + qm * qm
        if (n2 < ZERO_NORM2).any():
            raise ZeroNorm
        if not proper:
            # q ⊗ e_j(π/2) = e_i(α) ⊗ e_j(β + π/2) ⊗ e_i(−ε γ) (the 1/√2 scale drops out).
            w, qi, qj, qm = w - qj, qi - eps * qm, qj + w, qm + eps * qi
        # Proper form e_i(α) e_j(β) e_i(γ) = (cb cosΣ, cb sinΣ e_i, sb cosΔ e_j, ε sb sinΔ e_m)
        # with cb, sb = cos, sin of β/2, Σ = (α+γ)/2, Δ = (α−γ)/2.
        # sqrt of a sum of squares, not hypot: no overflow risk for quaternions, and ~2x
        # cheaper.
        beta = 2.0 * np.arctan2(np.sqrt(qj * qj + qm * qm), np.sqrt(w * w + qi * qi))
        sigma = np.arctan2(qi, w)
        delta = np.arctan2(eps * qm, qj)
        alpha = sigma + delta
        gamma = sigma - delta
        lock0 = beta <= tol
        lock_pi = beta >= math.pi - tol
        locked = lock0 | lock_pi
        if locked.any():
            # Only α+γ (β≈0) or α−γ (β≈π) is defined; zero the user's third angle: γ
            # (rightmost factor) for intrinsic, α (leftmost) for extrinsic sequences.
            if intrinsic:
                alpha = np.where(lock0, 2.0 * sigma, np.where(lock_pi, 2.0 * delta, alpha))
                gamma = np.where(locked, 0.0, gamma)
            else:
                gamma = np.where(lock0, 2.0 * sigma, np.where(lock_pi, -2.0 * delta, gamma))
                alpha = np.where(locked, 0.0, alpha)
            n_locked[0] += int(np.count_nonzero(locked))
        if not proper:
            beta = beta - 0.5 * math.pi
            gamma = -eps * gamma
        alpha = _wrap(alpha)
        gamma = _wrap(gamma)
        first, third = (alpha, gamma) if intrinsic else (gamma, alpha)
        out[..., 0] = first
        out[..., 1] = beta
        out[..., 2] = third
        if degrees:
            out *= unit

    try:
        out = blockwise(kernel, q.shape[:-1], 3, q)
    except ZeroNorm:
        check_nonzero(norm2(q), "q")
        raise
    if n_locked[0]:
        _warn_lock(seq, n_locked[0], math.prod(q.shape[:-1]))
    return out


def _to_euler_f(w, qi, qj, qm, proper, eps, intrinsic, tol):
    """Float version of the kernel in :func:`to_euler`: (first, middle, third, locked)."""
    if not proper:
        w, qi, qj, qm = w - qj, qi - eps * qm, qj + w, qm + eps * qi
    beta = 2.0 * math.atan2(math.hypot(qj, qm), math.hypot(w, qi))
    sigma = math.atan2(qi, w)
    delta = math.atan2(eps * qm, qj)
    alpha = sigma + delta
    gamma = sigma - delta
    lock0 = beta <= tol
    lock_pi = beta >= math.pi - tol
    if lock0 or lock_pi:
        if intrinsic:
            alpha = 2.0 * sigma if lock0 else 2.0 * delta
            gamma = 0.0
        else:
            gamma = 2.0 * sigma if lock0 else -2.0 * delta
            alpha = 0.0
    if not proper:
        beta -= 0.5 * math.pi
        gamma = -eps * gamma
    alpha = _wrap_f(alpha)
    gamma = _wrap_f(gamma)
    if intrinsic:
        return alpha, beta, gamma, lock0 or lock_pi
    return gamma, beta, alpha, lock0 or lock_pi


def _warn_lock(seq, n, total):
    # stacklevel 3: the caller of to_euler.
    warnings.warn(
        GimbalLockWarning(
            f"gimbal lock in to_euler(seq={seq!r}) for {n} of {total} "
            "rotation(s): the third angle was set to 0"
        ),
        stacklevel=3,
    )
