"""Which implementation runs the math: the compiled C core or the Python reference.

The compiled core (``gimbalkit._ccore``, C99 sources in ``csrc/``) is built by the
normal ``pip install`` when a C compiler is present. It implements the batch array
functions of :mod:`gimbalkit.quat` and every filter's ``update`` and ``run``, equal to
the Python reference (filters within 1e-9 per component over whole recordings,
kernels within a few ulps; ``tests/ccore``). The Python code stays the readable
reference and the fallback.

Selection, by the environment variable ``GIMBALKIT_BACKEND`` read at import:

``auto`` (default)
    the C core when it can be imported, else the Python reference, with a warning
    logged once on the ``gimbalkit.backend`` logger (the library writes nothing to
    stderr itself; with no logging configured, Python shows warnings on stderr);
``c``
    the C core, or ImportError naming the cause;
``python``
    the Python reference everywhere, exactly as without the core.

:func:`use` switches at run time (tests and benchmarks compare the two in one process);
:func:`name` says which one is active. Filters follow the backend active when
``gimbalkit.filters.create`` builds them.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable
from types import ModuleType

__all__ = ["BACKENDS", "ENV", "available", "core", "name", "on_change", "use", "using"]

_log = logging.getLogger(__name__)

#: The environment variable read at import.
ENV = "GIMBALKIT_BACKEND"
#: Its accepted values.
BACKENDS = ("auto", "c", "python")

_core = None  # the gimbalkit._ccore module once imported
_import_error = None  # why it could not be imported
_active = "python"
_warned = False  # the fallback warning is logged once per process
_listeners: list[Callable[[str], None]] = []


def _load_core():
    global _core, _import_error
    if _core is None and _import_error is None:
        try:
            from gimbalkit import _ccore
        except ImportError as exc:
            _import_error = exc
        else:
            _core = _ccore
    return _core


def available() -> bool:
    """True when the compiled core can be imported."""
    return _load_core() is not None


def core() -> ModuleType:
    """The compiled core module (``gimbalkit._ccore``); ImportError naming the cause when
    it is not built. The one place that loads it: other modules reach it through here."""
    module = _load_core()
    if module is None:
        raise ImportError(
            f"the compiled core gimbalkit._ccore is not built ({_import_error}); "
            "reinstall with a C compiler present (pip install -e .)"
        )
    return module


def on_change(listener: Callable[[str], None]) -> None:
    """Call ``listener(name)`` now and whenever the active backend changes.

    The packages with compiled paths (:mod:`gimbalkit.quat`) register here to pick their
    glue; this module imports none of them, so importing it never starts a cycle.
    """
    _listeners.append(listener)
    listener(_active)


def _set(active: str) -> str:
    global _active
    _active = active
    for listener in _listeners:
        listener(active)
    return active


def name() -> str:
    """The active backend: ``"c"`` or ``"python"``."""
    return _active


def use(backend: str) -> str:
    """Switch the active backend; returns the one now active.

    Parameters
    ----------
    backend : {"auto", "c", "python"}
        As for :data:`ENV`. ``"c"`` raises ImportError when the core is absent;
        ``"auto"`` falls back to Python with a logged warning.
    """
    global _warned
    choice = str(backend).strip().lower()
    if choice not in BACKENDS:
        raise ValueError(f"{ENV} must be one of {', '.join(BACKENDS)}; got {backend!r}")
    if choice == "python":
        return _set("python")
    if _load_core() is None:
        if choice == "c":
            raise ImportError(
                f"{ENV}=c but the compiled core gimbalkit._ccore is not built ({_import_error}); "
                "reinstall with a C compiler present (pip install -e .)"
            )
        if not _warned:
            _warned = True
            _log.warning("compiled core not available, using the Python reference (%s)", _import_error)
        return _set("python")
    return _set("c")


@contextlib.contextmanager
def using(backend: str):
    """Context manager: run a block on ``backend``, then restore the previous one."""
    previous = _active
    use(backend)
    try:
        yield _active
    finally:
        use(previous)


use(os.environ.get(ENV, "auto") or "auto")
