"""Argument checks shared by the calibration fits."""

from __future__ import annotations

import numpy as np

__all__ = ["vectors"]


def vectors(x, name: str, rows: int | None = None, aligned_with: str = "mag") -> np.ndarray:
    """``x`` as a float64 array of shape (N, 3); ValueError naming ``name`` otherwise.

    Parameters
    ----------
    x : array_like
    name : str
        The argument's name, for the message.
    rows : int, optional
        Required N (sample-aligned with another argument).
    aligned_with : str
        That other argument's name, for the message.
    """
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a numeric array of shape (N, 3)") from None
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {a.shape}")
    if len(a) == 0:
        raise ValueError(f"{name} is empty")
    if rows is not None and len(a) != rows:
        raise ValueError(
            f"{name} has {len(a)} rows but {aligned_with} has {rows}; they must be sample-aligned"
        )
    return a
