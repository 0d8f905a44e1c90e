"""Backend selection: the environment variable, the fallback notice, the build itself."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
CSRC = REPO / "csrc"
CC = next((c for c in ("cc", "gcc", "clang") if shutil.which(c)), None)


def run_python(code, backend=None, block_core=False):
    env = dict(os.environ)
    env.pop("GIMBALKIT_BACKEND", None)
    if backend is not None:
        env["GIMBALKIT_BACKEND"] = backend
    prelude = "import sys; sys.modules['gimbalkit._ccore'] = None\n" if block_core else ""
    return subprocess.run(
        [sys.executable, "-c", prelude + code], env=env, capture_output=True, text=True, timeout=120
    )


def test_python_backend_is_the_reference(core):
    r = run_python(
        "from gimbalkit import backend, quat, filters\n"
        "from gimbalkit.quat import _glue\n"
        "print(backend.name(), _glue.compiled, type(filters.create('madgwick', 100.0)).__name__)",
        backend="python",
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["python", "None", "MadgwickFilter"]
    assert r.stderr == ""


def test_c_backend_selected_by_env(core):
    r = run_python(
        "from gimbalkit import backend, filters\n"
        "print(backend.name(), type(filters.create('mahony', 100.0)).__mro__[1].__name__)",
        backend="c",
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["c", "Filter"]


def test_auto_prefers_c(core):
    r = run_python("from gimbalkit import backend; print(backend.name())")
    assert r.returncode == 0 and r.stdout.strip() == "c", r.stderr


def test_auto_without_core_falls_back_with_one_line_notice():
    r = run_python(
        "from gimbalkit import backend, quat, filters\n"
        "import numpy as np\n"
        "print(backend.name(), quat.multiply(np.eye(4), np.eye(4))[0, 0],"
        " type(filters.create('robust', 100.0)).__name__)",
        block_core=True,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["python", "1.0", "RobustFilter"]
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "compiled core not available" in lines[0]


def test_fallback_notice_is_a_logged_warning_once():
    """The library logs (``gimbalkit.backend`` logger) instead of writing to stderr, once."""
    r = run_python(
        "import logging, sys\n"
        "records = []\n"
        "class Keep(logging.Handler):\n"
        "    def emit(self, rec): records.append((rec.name, rec.levelname, rec.getMessage()))\n"
        "logging.getLogger('gimbalkit').addHandler(Keep())\n"
        "from gimbalkit import backend\n"
        "backend.use('auto'); backend.use('auto')\n"
        "print(len(records), records[0][0], records[0][1])",
        block_core=True,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["1", "gimbalkit.backend", "WARNING"]
    assert r.stderr == ""  # a handler is configured, so nothing reaches lastResort


def test_c_without_core_raises():
    r = run_python("import gimbalkit.quat", backend="c", block_core=True)
    assert r.returncode != 0
    assert "GIMBALKIT_BACKEND=c" in r.stderr and "not built" in r.stderr


def test_unknown_backend_is_named():
    r = run_python("import gimbalkit.quat", backend="fortran")
    assert r.returncode != 0
    assert "GIMBALKIT_BACKEND must be one of auto, c, python" in r.stderr


@pytest.mark.parametrize("first", ["gimbalkit.backend", "gimbalkit.quat", "gimbalkit.filters"])
def test_any_import_order_gives_the_compiled_glue(core, first):
    """backend never imports quat: quat follows the backend through backend.on_change."""
    r = run_python(
        f"import {first}\nfrom gimbalkit import backend, quat\nfrom gimbalkit.quat import _glue\n"
        "print(backend.name(), _glue.compiled.__name__,"
        " quat.multiply([[1.0, 0, 0, 0]] * 2, [0, 1.0, 0, 0])[1, 1])",
        backend="c",
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["c", "gimbalkit.quat._compiled", "1.0"]


def test_using_restores_the_previous_backend(core):
    from gimbalkit import backend
    from gimbalkit.quat import _glue

    before = backend.name()
    with backend.using("python"):
        assert backend.name() == "python" and _glue.compiled is None
    assert backend.name() == before


@pytest.mark.skipif(CC is None, reason="no C compiler")
def test_core_is_portable_c99(tmp_path):
    """The core (not the CPython binding) compiles as strict C99 with every warning on."""
    cc = CC
    sources = sorted(str(p) for p in CSRC.glob("*.c"))
    r = subprocess.run(
        [
            cc,
            "-std=c99",
            "-pedantic",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-O2",
            "-ffp-contract=off",
            "-c",
            *sources,
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
