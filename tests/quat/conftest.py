"""Fixtures for the quaternion-core tests (gimbalkit.quat, gimbalkit.euler)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

#: The 12 axis sequences, lowercase; uppercase gives the intrinsic version.
SEQUENCES = [
    "".join(p) for p in itertools.product("xyz", repeat=3) if p[0] != p[1] and p[1] != p[2]
]


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so a failure reproduces."""
    return np.random.default_rng(20261212)


@pytest.fixture
def unit_quats(rng) -> np.ndarray:
    """500 random unit quaternions, uniform on S³ (normalised Gaussians)."""
    q = rng.normal(size=(500, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)
