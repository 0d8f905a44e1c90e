"""Ellipsoid fits to 3-D point clouds: the algebraic fits and the geometric refinement.

An ellipsoid is written ``(x − c)ᵀ A (x − c) = 1`` with ``A`` symmetric positive definite,
or through its symmetric square root ``W = sqrtm(A)`` as ``‖W (x − c)‖ = 1``.

* :func:`algebraic_fit` — the plain 10-coefficient fit: the quadric whose coefficient
  vector (unit norm) minimises the algebraic distance, i.e. the eigenvector of the smallest
  eigenvalue of ``DᵀD`` (Ozyagcilar, NXP AN4246). Kept as the baseline the calibration is
  measured against; it can return a hyperboloid when the data cover little of the sphere.
* :func:`ellipsoid_specific_fit` — Li & Griffiths' constrained fit (Proc. GMP 2004,
  doi:10.1109/GMAP.2004.1290055): ``4J − I² = 1`` guarantees an ellipsoid (for shapes
  whose shortest semi-axis is at least half the longest, which covers magnetometer soft
  iron).
* :func:`geometric_refine` — maximum likelihood under isotropic noise on the sphere
  residual ``‖W (x − c)‖ − 1`` with ``W`` symmetric (9 unknowns), by Levenberg–Marquardt
  (Vasconcelos et al. 2011, doi:10.1109/TAES.2011.5751259).
* :func:`direction_refine` — with the sensor's orientation known from the gyro and
  accelerometer, the *direction* of the corrected field turned into the world frame must
  be constant: residual ``R_k û_k − ĥ`` with ``û = W (x − c) / ‖W (x − c)‖`` (the idea of
  Kok & Schön 2016, doi:10.1109/JSEN.2016.2569160, in a direction-only form). It ignores
  the field's magnitude, so a field whose strength changes from place to place (a lab, a
  desk) does not bend the fit the way it bends the norm fits.

The algebraic fits work on data centred and scaled to unit RMS radius first: ``DᵀD``
holds fourth powers, and raw sensor units would make it hopelessly ill-conditioned.
"""

from __future__ import annotations

import numpy as np

from gimbalkit.calibration.levenberg import levenberg_marquardt

__all__ = [
    "algebraic_fit",
    "ellipsoid_specific_fit",
    "geometric_refine",
    "spd_sqrt",
    "sym_from_params",
    "sym_params",
]

# Upper-triangle index pairs of a symmetric 3×3 matrix, in parameter order (11 22 33 12 13 23).
_PAIRS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def sym_params(w: np.ndarray) -> np.ndarray:
    """The six free entries (11, 22, 33, 12, 13, 23) of a symmetric 3×3 matrix."""
    return np.array([w[i, j] for i, j in _PAIRS])


def sym_from_params(p: np.ndarray) -> np.ndarray:
    """The symmetric 3×3 matrix of six entries ordered as in :func:`sym_params`."""
    w = np.empty((3, 3))
    for k, (i, j) in enumerate(_PAIRS):
        w[i, j] = w[j, i] = p[k]
    return w


def spd_sqrt(a: np.ndarray) -> np.ndarray:
    """Symmetric positive-definite square root of SPD ``a`` (3×3), by eigen-decomposition."""
    vals, vecs = np.linalg.eigh(0.5 * (a + a.T))
    return (vecs * np.sqrt(vals)) @ vecs.T


def _normalise(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    mu = points.mean(axis=0)
    scale = float(np.sqrt(np.mean(np.sum((points - mu) ** 2, axis=1))))
    if not scale > 0:
        raise ValueError("points are all equal: no ellipsoid through them")
    return (points - mu) / scale, mu, scale


def _design(x: np.ndarray) -> np.ndarray:
    # Columns x², y², z², 2yz, 2xz, 2xy, 2x, 2y, 2z, 1 (coefficients a b c f g h p q r d).
    X, Y, Z = x[:, 0], x[:, 1], x[:, 2]
    return np.column_stack(
        [X * X, Y * Y, Z * Z, 2 * Y * Z, 2 * X * Z, 2 * X * Y, 2 * X, 2 * Y, 2 * Z, np.ones(len(x))]
    )


def _from_coefficients(v: np.ndarray, mu: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Centre and shape ``A`` in the caller's units, or None when ``v`` is not an ellipsoid."""
    a, b, c, f, g, h, p, q, r, d = v
    m = np.array([[a, h, g], [h, b, f], [g, f, c]])
    n = np.array([p, q, r])
    if np.linalg.eigvalsh(m)[0] < 0:  # overall sign is free: make M positive where it can be
        m, n, d = -m, -n, -d
    if np.linalg.eigvalsh(m)[0] <= 0:
        return None
    centre = -np.linalg.solve(m, n)
    kappa = float(n @ np.linalg.solve(m, n) - d)
    if not kappa > 0:
        return None
    shape = m / kappa
    return mu + scale * centre, shape / (scale * scale)


def algebraic_fit(points: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Plain algebraic ellipsoid fit (unit-norm coefficient vector).

    Parameters
    ----------
    points : numpy.ndarray, shape (N, 3), N >= 10

    Returns
    -------
    (centre, A) or None
        ``centre`` shape (3,) and SPD ``A`` shape (3, 3) in the points' units, or None when
        the best quadric is not an ellipsoid.
    """
    x, mu, scale = _normalise(points)
    dd = _design(x)
    _, _, vt = np.linalg.svd(dd, full_matrices=False)
    return _from_coefficients(vt[-1], mu, scale)


def ellipsoid_specific_fit(points: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Li & Griffiths' ellipsoid-specific least-squares fit (k = 4).

    Parameters
    ----------
    points : numpy.ndarray, shape (N, 3), N >= 10

    Returns
    -------
    (centre, A) or None
        As :func:`algebraic_fit`; None when the constrained problem has no solution (data
        too degenerate).
    """
    x, mu, scale = _normalise(points)
    dd = _design(x)
    s = dd.T @ dd
    s11, s12, s22 = s[:6, :6], s[:6, 6:], s[6:, 6:]
    try:
        s22_inv_s21 = np.linalg.solve(s22, s12.T)
    except np.linalg.LinAlgError:
        return None
    reduced = s11 - s12 @ s22_inv_s21
    # The constraint kJ − I² = 1 as v1ᵀ C1 v1 with k = 4 (Li & Griffiths, eq. 8).
    c1 = np.zeros((6, 6))
    c1[:3, :3] = [[-1.0, 1.0, 1.0], [1.0, -1.0, 1.0], [1.0, 1.0, -1.0]]
    c1[3:, 3:] = -4.0 * np.eye(3)
    vals, vecs = np.linalg.eig(np.linalg.solve(c1, reduced))
    vals, vecs = vals.real, vecs.real
    positive = np.flatnonzero(vals > 0)
    if positive.size == 0:
        return None
    v1 = vecs[:, positive[np.argmax(vals[positive])]] if positive.size > 1 else vecs[:, positive[0]]
    v2 = -s22_inv_s21 @ v1
    return _from_coefficients(np.concatenate([v1, v2]), mu, scale)


def _sphere_residuals(points: np.ndarray):
    def fun(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, w = theta[:3], sym_from_params(theta[3:])
        d = points - c
        u = d @ w  # w symmetric: rows are W (x − c)
        rho = np.linalg.norm(u, axis=1)
        rho_safe = np.where(rho > 0, rho, 1.0)
        jac = np.empty((len(points), 9))
        jac[:, :3] = -(u @ w) / rho_safe[:, None]
        for k, (i, j) in enumerate(_PAIRS):
            if i == j:
                jac[:, 3 + k] = u[:, i] * d[:, i] / rho_safe
            else:
                jac[:, 3 + k] = (u[:, i] * d[:, j] + u[:, j] * d[:, i]) / rho_safe
        return rho - 1.0, jac

    return fun


def geometric_refine(
    points: np.ndarray, centre: np.ndarray, shape: np.ndarray, max_iter: int = 100
) -> tuple[np.ndarray, np.ndarray, bool]:
    """Refine an ellipsoid by least squares on the geometric sphere residual.

    Parameters
    ----------
    points : numpy.ndarray, shape (N, 3)
    centre : numpy.ndarray, shape (3,)
        Starting centre.
    shape : numpy.ndarray, shape (3, 3)
        Starting SPD ``A``.
    max_iter : int
        Most Levenberg–Marquardt steps.

    Returns
    -------
    (centre, W, converged)
        Refined centre (3,), symmetric ``W`` (3, 3) with ``‖W (x − c)‖ ≈ 1``, and whether the
        solver converged.
    """
    _, mu, scale = _normalise(points)
    x = (points - mu) / scale
    w0 = spd_sqrt(shape) * scale  # the shape in normalised units
    theta0 = np.concatenate([(centre - mu) / scale, sym_params(w0)])
    res = levenberg_marquardt(_sphere_residuals(x), theta0, max_iter=max_iter)
    c = mu + scale * res.x[:3]
    w = sym_from_params(res.x[3:]) / scale
    return c, w, res.converged


def _basis() -> list[np.ndarray]:
    out = []
    for i, j in _PAIRS:
        e = np.zeros((3, 3))
        e[i, j] = e[j, i] = 1.0
        out.append(e)
    return out


def direction_refine(
    points: np.ndarray, rotations: np.ndarray, centre: np.ndarray, w: np.ndarray, max_iter: int = 50
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """Refine centre and symmetric shape so that the world-frame field direction is constant.

    Parameters
    ----------
    points : numpy.ndarray, shape (N, 3)
        Raw field samples.
    rotations : numpy.ndarray, shape (N, 3, 3)
        Sensor-to-world rotation of each sample (heading may be arbitrary but must not
        drift much over the recording: a 6D estimate of a few minutes).
    centre : numpy.ndarray, shape (3,)
        Starting centre.
    w : numpy.ndarray, shape (3, 3)
        Starting symmetric ``W``.
    max_iter : int
        Most Levenberg–Marquardt steps.

    Returns
    -------
    (centre, W, h, converged)
        Centre (3,), symmetric ``W`` (3, 3) with ``det W`` as started (the scale is not
        observable from directions), the unit world-frame field direction ``h`` (3,), and
        whether the solver converged.
    """
    _, mu, scale = _normalise(points)
    x = (points - mu) / scale
    w0 = w * scale
    det0 = float(np.linalg.det(w0)) ** (1.0 / 3.0)
    w0 = w0 / det0
    u0 = (x - (centre - mu) / scale) @ w0
    u0 /= np.linalg.norm(u0, axis=1, keepdims=True)
    h0 = np.einsum("nij,nj->i", rotations, u0)
    h0 /= np.linalg.norm(h0)
    theta0 = np.concatenate(
        [(centre - mu) / scale, sym_params(w0), [np.arctan2(h0[1], h0[0]), np.arcsin(h0[2])]]
    )
    basis = _basis()
    n = len(x)
    eye = np.eye(3)
    weight = np.sqrt(n)  # the scale of W is free: hold its trace near 3 with a weighted row

    def fun(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        c, wm, az, el = theta[:3], sym_from_params(theta[3:9]), theta[9], theta[10]
        h = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
        d = x - c
        v = d @ wm
        norm = np.linalg.norm(v, axis=1)
        u = v / norm[:, None]
        r = np.einsum("nij,nj->ni", rotations, u) - h
        proj = (eye - u[:, :, None] * u[:, None, :]) / norm[:, None, None]
        rp = rotations @ proj
        jac = np.zeros((3 * n + 1, 11))
        jac[: 3 * n, :3] = (-(rp @ wm)).reshape(3 * n, 3)
        for k, e in enumerate(basis):
            jac[: 3 * n, 3 + k] = np.einsum("nij,nj->ni", rp, d @ e).ravel()
        dh_daz = np.array([-np.cos(el) * np.sin(az), np.cos(el) * np.cos(az), 0.0])
        dh_del = np.array([-np.sin(el) * np.cos(az), -np.sin(el) * np.sin(az), np.cos(el)])
        jac[: 3 * n, 9] = -np.tile(dh_daz, n)
        jac[: 3 * n, 10] = -np.tile(dh_del, n)
        jac[3 * n, 3:6] = weight / 3.0
        return np.append(r.ravel(), weight * (np.trace(wm) / 3.0 - 1.0)), jac

    res = levenberg_marquardt(fun, theta0, max_iter=max_iter)
    az, el = res.x[9], res.x[10]
    h = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    w_out = sym_from_params(res.x[3:9]) * det0 / scale
    return mu + scale * res.x[:3], w_out, h, res.converged
