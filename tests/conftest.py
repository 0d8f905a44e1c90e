"""Shared pytest configuration. Area fixtures live in each area's own conftest."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: The project's shared folder (BROAD data, references) sits beside the checkout; a
#: user's clone does not have it, and tests that need it skip.
SHARED = REPO.parent / "shared"
BROAD_DIR = SHARED / "data" / "broad"


@pytest.fixture(scope="session")
def broad_dir() -> Path:
    """The full BROAD data folder, or skip with where to get it."""
    if not (BROAD_DIR / "trials.json").exists():
        pytest.skip(
            "full BROAD data not found at ../shared/data/broad; get it from "
            "the BROAD dataset (Laidig et al., Data 6(7), 2021, doi:10.3390/data6070072)"
        )
    return BROAD_DIR
