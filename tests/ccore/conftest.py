"""Fixtures for the compiled-core tests: the core itself and the reference filters."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parents[1] / "data"
#: The committed BROAD excerpt (tests/data/README.md: citation and licence).
EXCERPT = DATA / "broad_05_undisturbed_slow_rotation_with_breaks_B_excerpt.mat"


def compiler_present() -> bool:
    return any(shutil.which(c) for c in ("cc", "gcc", "clang"))


@pytest.fixture(scope="session")
def core():
    """The compiled core module; skip only where no C compiler could have built it."""
    try:
        from gimbalkit import _ccore
    except ImportError as exc:
        if compiler_present():
            pytest.fail(
                f"a C compiler is present but gimbalkit._ccore is not built ({exc}); "
                "run `pip install -e .` (or `python setup.py build_ext --inplace`)"
            )
        pytest.skip("no C compiler: the compiled core is not built, the Python reference runs")
    return _ccore


@pytest.fixture(scope="session")
def excerpt_rec():
    from gimbalkit.logs.broad import read_broad

    return read_broad(EXCERPT)


def _reference_class(name):
    from gimbalkit import backend, filters

    with backend.using("python"):
        return filters.filter_class(name)


@pytest.fixture(scope="session")
def reference_class():
    """``reference_class(name)``: the Python reference class of a filter (never the twin)."""
    return _reference_class


@pytest.fixture(scope="session")
def twin_class(core):
    """``twin_class(name)``: the compiled twin of a filter, whatever backend is active."""
    from gimbalkit.filters.compiled import compiled_class

    return lambda name: compiled_class(_reference_class(name))
