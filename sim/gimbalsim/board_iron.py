"""Hard and soft iron of a real board: the magnetometer distortion nobody calibrated.

A battery, steel screws and the PCB's traces add a field fixed to the board (*hard iron*,
tens of µT) and distort the Earth's field in proportion to it (*soft iron*, 5–20 %;
Ozyagcilar, NXP AN4246). The model is the linear one every calibration method assumes:

    m_raw = soft @ m_true + hard

with ``soft`` symmetric positive definite. :func:`random_board` draws one board: a hard
iron of given magnitude in a random direction and a soft iron with principal gains
``1 + a, 1, 1 − a`` along random axes (``a`` the anisotropy).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BoardIron", "random_board"]


@dataclass(frozen=True)
class BoardIron:
    """One board's magnetometer distortion.

    Attributes
    ----------
    hard : numpy.ndarray, shape (3,)
        Hard iron, µT, sensor frame.
    soft : numpy.ndarray, shape (3, 3)
        Soft iron, symmetric positive definite.
    """

    hard: np.ndarray
    soft: np.ndarray

    def distort(self, mag: np.ndarray) -> np.ndarray:
        """Raw readings, µT, of true field ``mag`` of shape (..., 3) (NaN rows stay NaN)."""
        return np.asarray(mag, dtype=np.float64) @ self.soft.T + self.hard


def random_board(seed: int, hard_uT: float = 25.0, anisotropy: float = 0.12) -> BoardIron:
    """A random board: ``hard_uT`` of hard iron and ``anisotropy`` of soft iron.

    Parameters
    ----------
    seed : int
        Seed of the draw (one seed, one board).
    hard_uT : float
        Magnitude of the hard iron, µT.
    anisotropy : float
        ``a`` in the principal gains ``1 + a, 1, 1 − a`` (0.12 = 12 %).
    """
    rng = np.random.default_rng(seed)
    d = rng.normal(size=3)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    soft = (q * np.array([1.0 + anisotropy, 1.0, 1.0 - anisotropy])) @ q.T
    return BoardIron(hard=hard_uT * d / np.linalg.norm(d), soft=0.5 * (soft + soft.T))
