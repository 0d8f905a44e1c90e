"""Which batch kernels :mod:`gimbalkit.quat` runs: the compiled glue or none (the reference).

:data:`compiled` is the :mod:`gimbalkit.quat._compiled` module while the C backend is
active, else None; the batch functions test it at entry. :mod:`gimbalkit.backend` calls
:func:`follow` on every switch (``backend.on_change``), so the backend never imports quat.
"""

from __future__ import annotations

from types import ModuleType

from gimbalkit import backend

__all__ = ["compiled", "follow"]

compiled: ModuleType | None = None


def follow(active: str) -> None:
    """Point :data:`compiled` at the glue for backend ``active`` (``"c"`` or ``"python"``)."""
    global compiled
    if active == "c":
        from gimbalkit.quat import _compiled

        compiled = _compiled
    else:
        compiled = None


backend.on_change(follow)
