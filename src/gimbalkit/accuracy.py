"""Orientation accuracy against a reference, scored as the BROAD dataset's authors do.

The procedure (Laidig et al., "BROAD — A Benchmark for Robust Inertial Orientation
Estimation", Data 6(7), 2021, doi:10.3390/data6070072):

1. Error quaternion in the earth frame, ``q_err = normalize(q_est ⊗ conj(q_ref))``.
   Both orientations are sensor-to-ENU, so ``q_err`` is the rotation, expressed in
   the earth frame, that takes the true sensor attitude to the estimated one.
2. Per-sample angles of ``q_err = [w, x, y, z]``:

   - total error       ``2·acos(|w|)``
   - heading error     ``2·atan(|z / w|)``   (rotation about the vertical axis)
   - inclination error ``2·acos(sqrt(w² + z²))``  (the part that tilts the vertical)

3. Per trial, ``RMSE = sqrt(nanmean(e²))`` over the samples with ``movement == 1``;
   rows whose reference is NaN (occluded markers) drop out.
4. Per group, the plain mean of the per-trial RMSEs (done by the caller).

For 6D estimates (no magnetometer) heading is unobservable, so before scoring the one
constant rotation about the vertical axis that minimises the trial's heading RMSE is
removed (:func:`heading_offset`). That minimiser is computed exactly, not searched:
see the function's notes. Inclination is unaffected by the step, since a rotation about
the vertical changes only the ``(w, z)`` phase of ``q_err``, not ``w² + z²``.

Angles are radians in the functions; :class:`Score` carries degrees because it is a
report (its fields say so in their names).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from gimbalkit.quat import mul_unpacked_s


def _as_quats(q, name: str) -> np.ndarray:
    q = np.asarray(q, dtype=np.float64)
    if q.ndim < 1 or q.shape[-1] != 4:
        raise ValueError(f"{name} must have shape (..., 4), got {q.shape}")
    return q


def error_quaternion(q_est, q_ref) -> np.ndarray:
    """Earth-frame error quaternion ``normalize(q_est ⊗ conj(q_ref))``.

    Parameters
    ----------
    q_est, q_ref : array_like, shape (..., 4)
        Estimated and reference sensor-to-ENU orientations, ``[w, x, y, z]``;
        broadcast against each other. NaN rows stay NaN.

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        Unit error quaternions; ``q_err ⊗ q_ref = q_est``.
    """
    a = _as_quats(q_est, "q_est")
    b = _as_quats(q_ref, "q_ref")
    # The product on component arrays rather than gimbalkit.quat.multiply: references
    # carry NaN rows (occluded markers) that must flow through and drop out later, and
    # multiply rejects NaN. conj(q_ref) = [w, -x, -y, -z].
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    out = np.stack(mul_unpacked_s(w1, x1, y1, z1, w2, -x2, -y2, -z2), axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return out / np.linalg.norm(out, axis=-1, keepdims=True)


def error_angles(q_err) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Total, heading and inclination error angles of error quaternions, radians.

    Parameters
    ----------
    q_err : array_like, shape (..., 4)
        Unit earth-frame error quaternions (from :func:`error_quaternion`).

    Returns
    -------
    total, heading, inclination : numpy.ndarray, shape (...)
        ``2·acos(|w|)``, ``2·atan(|z/w|)``, ``2·acos(sqrt(w² + z²))``, each in
        ``[0, π]``. NaN where ``q_err`` is NaN.

    Notes
    -----
    ``2·atan(|z/w|)`` is evaluated as ``2·atan2(|z|, |w|)``, identical for ``w ≠ 0`` and
    defined (π) at ``w = 0``. Arguments of ``acos`` are clipped to 1 so that rounding
    on a unit quaternion cannot produce NaN.
    """
    q = _as_quats(q_err, "q_err")
    w = np.abs(q[..., 0])
    z = np.abs(q[..., 3])
    total = 2.0 * np.arccos(np.minimum(w, 1.0))
    heading = 2.0 * np.arctan2(z, w)
    inclination = 2.0 * np.arccos(np.minimum(np.sqrt(w * w + z * z), 1.0))
    return total, heading, inclination


def rmse(e, mask=None) -> float:
    """Root mean square of ``e`` over ``mask``, ignoring NaN (``sqrt(nanmean(e²))``).

    Parameters
    ----------
    e : array_like, shape (N,)
        Errors (any unit; the result has the same unit).
    mask : array_like of bool, shape (N,), optional
        Samples to include; all when omitted.

    Returns
    -------
    float
        NaN when no finite sample is selected.
    """
    e = np.asarray(e, dtype=np.float64)
    if mask is not None:
        e = e[np.asarray(mask, dtype=bool)]
    e = e[np.isfinite(e)]
    if e.size == 0:
        return float("nan")
    return float(np.sqrt(np.mean(e * e)))


def heading_angles(q_err) -> np.ndarray:
    """Signed heading part of error quaternions, ``2·atan2(z, w)`` wrapped to (-π, π].

    Parameters
    ----------
    q_err : array_like, shape (..., 4)

    Returns
    -------
    numpy.ndarray, shape (...)
        Radians; ``abs`` of it is the heading error of :func:`error_angles`. The sign
        ambiguity ``q ≡ -q`` is harmless: it shifts ``2·atan2`` by 2π, removed by
        the wrap.
    """
    q = _as_quats(q_err, "q_err")
    return _wrap(2.0 * np.arctan2(q[..., 3], q[..., 0]))


def _wrap(a):
    """Wrap angles to [-π, π)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def circular_least_squares_mean(angles) -> float:
    """The angle δ minimising ``Σ wrap(ψᵢ − δ)²``, exactly (radians, in [-π, π)).

    Parameters
    ----------
    angles : array_like, shape (N,)
        Finite angles ψᵢ, radians.

    Returns
    -------
    float
        The minimiser; NaN for an empty input.

    Notes
    -----
    With the ψᵢ sorted, the objective is a sum of parabolas whose wrap points sit at
    ψᵢ + π; between two consecutive wrap points it is one parabola, minimised by the
    arithmetic mean of the ψᵢ unwrapped onto that arc. Cutting the circle at each of
    the N wrap points in turn (equivalently: adding 2π to the first k sorted angles,
    k = 0…N−1) gives every candidate; the objective of each follows from running sums
    of ψ and ψ², so the whole search is O(N log N) and exact, unlike a grid search.
    """
    psi = np.sort(_wrap(np.asarray(angles, dtype=np.float64).ravel()))
    n = psi.size
    if n == 0:
        return float("nan")
    two_pi = 2.0 * np.pi
    # Candidate k: angles psi[:k] shifted by +2π (the arc starts at psi[k]).
    k = np.arange(n)
    csum = np.concatenate(([0.0], np.cumsum(psi)))
    csum2 = np.concatenate(([0.0], np.cumsum(psi * psi)))
    s1 = csum[n] + two_pi * k
    # Σ(ψ + 2π·[i<k])² = Σψ² + 4π·Σ_{i<k}ψ + 4π²·k
    s2 = csum2[n] + 2.0 * two_pi * csum[k] + two_pi * two_pi * k
    mean = s1 / n
    cost = s2 - s1 * mean  # n·variance of the unwrapped set
    best = int(np.argmin(cost))
    return float(_wrap(mean[best]))


def heading_offset(q_est, q_ref, mask=None) -> float:
    """The constant heading offset δ (rad) whose removal minimises the heading RMSE.

    Parameters
    ----------
    q_est, q_ref : array_like, shape (N, 4)
        Estimated and reference sensor-to-ENU orientations.
    mask : array_like of bool, shape (N,), optional
        Samples to score (``movement == 1``); rows with NaN drop out.

    Returns
    -------
    float
        δ in [-π, π), such that ``from_axis_angle(z, -δ) ⊗ q_est`` has the smallest
        heading RMSE against ``q_ref``. NaN when no sample is usable.

    Notes
    -----
    Left-multiplying ``q_err = [w, x, y, z]`` by a rotation of −δ about the earth's
    vertical turns the complex number ``w + i·z`` by −δ/2 and leaves ``w² + z²``
    unchanged, so the heading error of each sample becomes ``|wrap(ψᵢ − δ)|`` with
    ``ψᵢ = 2·atan2(z, w)``; δ is then the circular least-squares mean of the ψᵢ
    (:func:`circular_least_squares_mean`).
    """
    psi = heading_angles(error_quaternion(q_est, q_ref))
    if mask is not None:
        psi = psi[np.asarray(mask, dtype=bool)]
    psi = psi[np.isfinite(psi)]
    return circular_least_squares_mean(psi)


def remove_heading_offset(q_est, offset: float) -> np.ndarray:
    """Rotate estimates by ``-offset`` about the earth's vertical (ENU z).

    Parameters
    ----------
    q_est : array_like, shape (..., 4)
        Sensor-to-ENU orientations.
    offset : float
        Heading offset to remove, rad (from :func:`heading_offset`).

    Returns
    -------
    numpy.ndarray, shape (..., 4)
        ``[cos(-δ/2), 0, 0, sin(-δ/2)] ⊗ q_est``.
    """
    q = _as_quats(q_est, "q_est")
    c = np.cos(-offset / 2.0)
    s = np.sin(-offset / 2.0)
    w, x, y, z = np.moveaxis(q, -1, 0)
    # The factor's x and y are zero; NaN rows flow through (see error_quaternion).
    return np.stack(mul_unpacked_s(c, 0.0, 0.0, s, w, x, y, z), axis=-1)


@dataclass(frozen=True)
class Score:
    """Accuracy of one estimate against its reference (degrees: this is a report).

    Attributes
    ----------
    total_rmse_deg, heading_rmse_deg, inclination_rmse_deg : float
        RMSE of the total, heading and inclination errors over the scored samples, °.
    samples : int
        Number of scored samples (``movement == 1`` and reference not NaN).
    heading_offset_deg : float
        The constant heading offset removed before scoring (6D), °; 0 for 9D.
    """

    total_rmse_deg: float
    heading_rmse_deg: float
    inclination_rmse_deg: float
    samples: int
    heading_offset_deg: float = 0.0

    def as_dict(self) -> dict:
        """The fields as a plain dict (for JSON)."""
        return asdict(self)


def score(q_est, q_ref, movement=None, remove_heading: bool = False) -> Score:
    """Score an orientation estimate the BROAD way.

    Parameters
    ----------
    q_est : array_like, shape (N, 4)
        Estimated sensor-to-ENU orientations, one per sample.
    q_ref : array_like, shape (N, 4)
        Reference orientations; NaN rows are dropped.
    movement : array_like, shape (N,) or (N, 1), optional
        Nonzero where the sample belongs to the scored movement phase; all samples
        when omitted.
    remove_heading : bool
        6D scoring: remove the constant heading offset that minimises the heading
        RMSE first (:func:`heading_offset`).

    Returns
    -------
    Score

    Raises
    ------
    ValueError
        On mismatched shapes, or when ``q_est`` has NaN where the sample is scored (a
        filter must never put NaN into its output).
    """
    q_est = _as_quats(q_est, "q_est")
    q_ref = _as_quats(q_ref, "q_ref")
    if q_est.ndim != 2 or q_est.shape != q_ref.shape:
        raise ValueError(f"q_est {q_est.shape} and q_ref {q_ref.shape} must both be (N, 4)")
    n = q_est.shape[0]
    if movement is None:
        mask = np.ones(n, dtype=bool)
    else:
        mask = np.asarray(movement).reshape(-1) != 0
        if mask.shape[0] != n:
            raise ValueError(f"movement has {mask.shape[0]} samples, q_est has {n}")
    mask = mask & np.all(np.isfinite(q_ref), axis=1)
    bad = mask & ~np.all(np.isfinite(q_est), axis=1)
    if bad.any():
        raise ValueError(
            f"q_est has {int(bad.sum())} non-finite rows where the sample is scored "
            f"(first at index {int(np.flatnonzero(bad)[0])})"
        )
    offset = 0.0
    if remove_heading:
        offset = heading_offset(q_est, q_ref, mask)
        if np.isfinite(offset):
            q_est = remove_heading_offset(q_est, offset)
    total, heading, inclination = error_angles(error_quaternion(q_est, q_ref))
    return Score(
        total_rmse_deg=float(np.degrees(rmse(total, mask))),
        heading_rmse_deg=float(np.degrees(rmse(heading, mask))),
        inclination_rmse_deg=float(np.degrees(rmse(inclination, mask))),
        samples=int(mask.sum()),
        heading_offset_deg=float(np.degrees(offset)) if np.isfinite(offset) else float("nan"),
    )


__all__ = [
    "Score",
    "circular_least_squares_mean",
    "error_angles",
    "error_quaternion",
    "heading_angles",
    "heading_offset",
    "remove_heading_offset",
    "rmse",
    "score",
]
