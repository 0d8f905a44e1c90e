"""Orientation estimators behind one interface (:class:`OrientationFilter`).

>>> from gimbalkit import filters
>>> f = filters.create(filters.DEFAULT, rate=200.0)
>>> q = f.update([0, 0, 0], [0, 0, 9.81])   # flat and still: identity, sensor-to-ENU

``create(name, rate, **params)`` builds a filter by name, ``names()`` lists the names,
``DEFAULT`` is the flagship's name. Keyword parameters are the fields of the filter's
parameter dataclass.
"""

from __future__ import annotations

import importlib

from gimbalkit import backend as _backend
from gimbalkit.filters.base import OrientationFilter

#: name -> "module:Class". Modules are imported on first use so import stays cheap.
_REGISTRY: dict[str, str] = {
    "robust": "gimbalkit.filters.robust:RobustFilter",
    "madgwick": "gimbalkit.filters.madgwick:MadgwickFilter",
    "mahony": "gimbalkit.filters.mahony:MahonyFilter",
    "complementary": "gimbalkit.filters.complementary:ComplementaryFilter",
}

#: The flagship filter's name.
DEFAULT = "robust"


def names() -> list[str]:
    """Names of every available filter, sorted."""
    return sorted(_REGISTRY)


def filter_class(name: str) -> type[OrientationFilter]:
    """The class registered under ``name``; ValueError names the known filters."""
    try:
        target = _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown filter {name!r}; known filters: {', '.join(names())}") from None
    module, class_name = target.split(":")
    cls: type[OrientationFilter] = getattr(importlib.import_module(module), class_name)
    if _backend.name() == "c":  # the compiled twin of the reference (gimbalkit.backend)
        from gimbalkit.filters.compiled import twin

        cls = twin(cls)
    return cls


def create(name: str, rate: float, **params) -> OrientationFilter:
    """Build the filter ``name`` for sample rate ``rate`` (Hz) with parameter overrides.

    Parameters
    ----------
    name : str
        One of :func:`names`.
    rate : float
        Nominal sample rate, Hz.
    **params
        Fields of that filter's parameter dataclass (units as documented there).
    """
    return filter_class(name)(rate, **params)


__all__ = ["DEFAULT", "OrientationFilter", "create", "filter_class", "names"]
