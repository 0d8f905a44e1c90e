"""Shared pytest configuration. Area fixtures live in each area's own conftest."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

# CI (CI=true) runs every property test on the same derandomised examples, so a run
# passes or fails on the code alone, never on which random inputs a run happened to draw;
# a developer's run keeps exploring new inputs (and the examples it finds failing are
# replayed from hypothesis's local database).
settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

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
