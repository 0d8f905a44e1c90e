"""Fixtures for the quaternion-core tests (gimbalkit.quat)."""

from __future__ import annotations

import numpy as np
import pytest

from gimbalkit import backend


@pytest.fixture(autouse=True)
def quat_backend():
    """Run on the Python reference: these tests define it, and ``tests/ccore`` holds the
    compiled core (when built) equal to it. Modules that also check the core override
    this fixture with a parametrised one."""
    with backend.using("python") as name:
        yield name


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator, so a failure reproduces."""
    return np.random.default_rng(20261212)


@pytest.fixture
def unit_quats(rng) -> np.ndarray:
    """500 random unit quaternions, uniform on S³ (normalised Gaussians)."""
    q = rng.normal(size=(500, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)
