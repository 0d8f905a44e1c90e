"""A small Levenberg–Marquardt least-squares solver shared by the calibration fits.

Minimises ``sum(r(θ)²)`` for a residual function that also returns its Jacobian, with
Marquardt's scaling of the damping by ``diag(JᵀJ)`` (Marquardt 1963, doi:10.1137/0111030):
the step solves ``(JᵀJ + λ diag(JᵀJ)) δ = −Jᵀr``; λ shrinks ten-fold after a step that
lowers the cost and grows ten-fold after one that does not.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["LeastSquaresResult", "levenberg_marquardt"]

Residuals = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class LeastSquaresResult:
    """Outcome of :func:`levenberg_marquardt`.

    Attributes
    ----------
    x : numpy.ndarray, shape (P,)
        The parameters at the lowest cost found.
    cost : float
        ``sum(r(x)²)``.
    iterations : int
        Steps tried.
    converged : bool
        The relative cost change fell below the tolerance before the iteration limit.
    """

    x: np.ndarray
    cost: float
    iterations: int
    converged: bool


def levenberg_marquardt(
    fun: Residuals, x0: np.ndarray, *, max_iter: int = 100, rtol: float = 1e-12, lam: float = 1e-3
) -> LeastSquaresResult:
    """Minimise ``sum(fun(x)[0]²)`` from ``x0``.

    Parameters
    ----------
    fun : callable
        ``fun(x) -> (r, J)`` with residuals ``r`` shape (K,) and Jacobian ``J`` shape (K, P).
    x0 : array_like, shape (P,)
        Starting parameters.
    max_iter : int
        Most steps tried.
    rtol : float
        Converged when an accepted step changes the cost by less than ``rtol`` of it.
    lam : float
        Initial damping.

    Returns
    -------
    LeastSquaresResult
    """
    x = np.asarray(x0, dtype=np.float64).copy()
    r, jac = fun(x)
    cost = float(r @ r)
    for it in range(1, max_iter + 1):
        jtj = jac.T @ jac
        g = jac.T @ r
        diag = np.maximum(np.diag(jtj), 1e-12 * max(1.0, float(np.max(np.diag(jtj)))))
        while True:
            try:
                step = np.linalg.solve(jtj + lam * np.diag(diag), -g)
            except np.linalg.LinAlgError:
                lam *= 10.0
                if lam > 1e12:
                    return LeastSquaresResult(x, cost, it, False)
                continue
            r_new, jac_new = fun(x + step)
            cost_new = float(r_new @ r_new)
            if np.isfinite(cost_new) and cost_new <= cost:
                break
            lam *= 10.0
            if lam > 1e12:
                return LeastSquaresResult(x, cost, it, False)
        x = x + step
        change = cost - cost_new
        r, jac, cost = r_new, jac_new, cost_new
        lam = max(lam / 10.0, 1e-12)
        if change <= rtol * max(cost, 1e-300):
            return LeastSquaresResult(x, cost, it, True)
    return LeastSquaresResult(x, cost, max_iter, False)
