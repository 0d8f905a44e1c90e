"""Synthetic sensor data with known calibration truth."""

from __future__ import annotations

import numpy as np


def random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """``n`` uniformly random rotation matrices (from uniform unit quaternions), shape (n, 3, 3)."""
    from gimbalkit import quat

    q = rng.normal(size=(n, 4))
    return quat.to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))


def distortion(rng: np.random.Generator, soft: float = 0.12, hard: float = 25.0):
    """A random board: symmetric soft iron ``S`` (I + up to ``soft`` per entry) and hard iron (µT)."""
    e = rng.uniform(-soft, soft, size=(3, 3))
    s = np.eye(3) + 0.5 * (e + e.T)
    b = rng.uniform(-hard, hard, size=3)
    return s, b


def tumble_field(rng: np.random.Generator, n: int, field_uT: float = 50.0, dip_deg: float = 60.0):
    """Body-frame field and specific force of a sensor tumbling through random orientations."""
    dip = np.radians(dip_deg)
    h = field_uT * np.array([0.0, np.cos(dip), -np.sin(dip)])  # ENU: north and down
    r = random_rotations(rng, n)  # sensor-to-world
    m = np.einsum("nji,j->ni", r, h)
    a = np.einsum("nji,j->ni", r, np.array([0.0, 0.0, 9.80665]))
    return m, a
