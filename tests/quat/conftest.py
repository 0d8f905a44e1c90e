"""Fixtures for the quaternion-core tests (gimbalkit.quat, gimbalkit.euler)."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so a failure reproduces."""
    return np.random.default_rng(20261212)


@pytest.fixture
def unit_quats(rng) -> np.ndarray:
    """500 random unit quaternions, uniform on S³ (normalised Gaussians)."""
    q = rng.normal(size=(500, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)
