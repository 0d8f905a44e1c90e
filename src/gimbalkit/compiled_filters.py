"""Every filter on the compiled core: a twin class per Python reference filter.

The twin of a reference class ``F`` derives from ``gimbalkit._ccore.Filter`` (the C
state and the per-sample ``update``, ``reset``, ``quaternion`` and the other state
properties) and from ``F`` itself (parameters, validation, documentation), so it is an
``F`` in every respect but speed: ``isinstance(twin, F)`` holds and its ``params`` are
``F``'s dataclass. :func:`gimbalkit.filters.filter_class` hands out the twin when the C
backend is active (:mod:`gimbalkit.backend`).

The reference stays the definition. Each port records the fingerprint of the
reference's algorithm (the code of its functions and methods, docstrings and the
argument-parsing ``update``/``run``/``__init__`` aside, plus its parameter names) it was
last proven equal to; when the reference has changed since, :func:`twin` returns the
reference class itself with a one-line notice, so a stale port never runs in its place.
``tests/ccore`` proves each port equal over whole recordings and fails when a
fingerprint is out of date.

Parameters are read once, when the filter is built; change them by building a new
filter.
"""

from __future__ import annotations

import ast
import hashlib
import importlib
import inspect
import sys
from dataclasses import fields

import numpy as np

from gimbalkit import _ccore
from gimbalkit.filters.base import check_batch_inputs

#: Settings handed to the C core, in the order of its settings structs (csrc/gk_*.h).
SETTINGS = {
    "madgwick": ("beta",),
    "mahony": ("k_p", "k_i", "bias_clip"),
    "complementary": ("tau_acc", "tau_mag", "gravity", "acc_gate_low", "acc_gate_high"),
    "robust": (
        "tau_acc", "tau_mag", "tau_lead", "bias_sigma_init", "bias_forgetting_time", "bias_sigma_motion",
        "bias_window", "bias_rate_noise", "bias_vertical_forgetting", "bias_sigma_rest",
        "bias_clip", "rest_tau", "rest_th_gyr", "rest_th_gyr_abs", "rest_th_acc",
        "rest_min_time", "mag_current_tau", "mag_ref_tau", "mag_norm_th", "mag_dip_th",
        "mag_min_match_time", "mag_new_time", "mag_new_first_time", "mag_new_min_gyr",
        "mag_hard_iron_tau", "mag_hard_iron_spread_tau", "mag_hard_iron_th", "mag_hard_iron_min_time",
        "mag_max_rejection_time", "mag_rejection_factor",
    ),
}

#: Reference modules whose algorithm each port follows.
SOURCES = {
    "madgwick": ("gimbalkit.filters.madgwick", "gimbalkit.filters._classic"),
    "mahony": ("gimbalkit.filters.mahony", "gimbalkit.filters._classic"),
    "complementary": ("gimbalkit.filters.complementary", "gimbalkit.filters._classic"),
    "robust": ("gimbalkit.filters.robust",),
}

#: Fingerprint (see :func:`fingerprint`) of the reference each port was proven equal to.
PORTED = {
    "madgwick": "9081e062d1a8d445",
    "mahony": "6e3e43ca640db026",
    "complementary": "70b88c911218db75",
    "robust": "b8d5a716d50b7dfc",
}

#: Functions left out of the fingerprint: argument parsing and plumbing that the twin
#: replaces, not the algorithm.
_PLUMBING = frozenset({"update", "run", "run_both", "__init__", "__post_init__", "make_params"})

_twins: dict[type, type] = {}
_fingerprints: dict[str, str] = {}
_noticed: set[str] = set()


def _strip_docstring(node):
    body = getattr(node, "body", None)
    if (body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
            and isinstance(body[0].value.value, str)):
        node.body = body[1:]


def fingerprint(name: str) -> str:
    """SHA-256 over the algorithm of the reference filter ``name`` (see module docstring)."""
    if name in _fingerprints:
        return _fingerprints[name]
    h = hashlib.sha256()
    for modname in SOURCES[name]:
        module = importlib.import_module(modname)
        tree = ast.parse(inspect.getsource(module))
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef) and node.name.endswith("Params"):
                node.body = []  # defaults are read at run time; field names are hashed below
            if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                _strip_docstring(node)
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and node.name not in _PLUMBING:
                h.update(node.name.encode())
                h.update(ast.dump(node, include_attributes=False).encode())
    h.update(",".join(SETTINGS[name]).encode())
    _fingerprints[name] = h.hexdigest()[:16]
    return _fingerprints[name]


def is_current(name: str) -> bool:
    """True when the port of ``name`` was proven equal to the reference as it is now."""
    return name in PORTED and PORTED[name] == fingerprint(name)


def twin(cls: type) -> type:
    """The compiled twin of reference filter class ``cls``, or ``cls`` itself when there
    is no current port (one-line notice on stderr the first time)."""
    name = getattr(cls, "name", "")
    if name not in SETTINGS:
        return cls
    if not is_current(name):
        if name not in _noticed:
            _noticed.add(name)
            sys.stderr.write(f"gimbalkit: the compiled {name!r} filter predates its Python reference; "
                             "using the reference\n")
        return cls
    return compiled_class(cls)


def compiled_class(cls: type) -> type:
    """Build (once) the twin of ``cls`` regardless of the fingerprint (tests use this)."""
    if cls in _twins:
        return _twins[cls]
    kind = cls.name
    names = SETTINGS[kind]

    def __init__(self, rate, **params):
        cls.__init__(self, rate, **params)
        known = {f.name for f in fields(self.params)}
        if set(names) != known:
            raise RuntimeError(f"compiled {kind!r} filter expects parameters {sorted(names)}, "
                               f"the reference has {sorted(known)}")
        self._configure(kind, tuple(float(getattr(self.params, n)) for n in names), self.dt)

    def run(self, gyr, acc, mag=None):
        gyr, acc, mag = _arrays(gyr, acc, mag)
        out = np.empty((gyr.shape[0], 4))
        self._run(gyr, acc, mag, out)
        return out

    run.__doc__ = cls.run.__doc__
    namespace = {"__init__": __init__, "run": run, "__module__": __name__,
                 "__doc__": f"{cls.__name__} on the compiled core (gimbalkit._ccore).\n\n{cls.__doc__ or ''}"}
    if hasattr(cls, "run_both"):
        def run_both(self, gyr, acc, mag):
            if mag is None:
                raise ValueError("run_both needs mag, shape (N, 3), µT")
            gyr, acc, mag = _arrays(gyr, acc, mag)
            o9 = np.empty((gyr.shape[0], 4))
            o6 = np.empty((gyr.shape[0], 4))
            self._run(gyr, acc, mag, o9, o6)
            return o9, o6

        run_both.__doc__ = cls.run_both.__doc__
        namespace["run_both"] = run_both
    twin_cls = type(cls)(f"{cls.__name__}C", (_ccore.Filter, cls), namespace)
    _twins[cls] = twin_cls
    return twin_cls


def _arrays(gyr, acc, mag):
    """The run inputs as aligned float64 arrays (views when they already are: the core
    reads any strides, so a transposed or sliced recording is not copied)."""
    gyr, acc, mag = check_batch_inputs(gyr, acc, mag)
    gyr, acc = np.require(gyr, requirements="A"), np.require(acc, requirements="A")
    return gyr, acc, None if mag is None else np.require(mag, requirements="A")


__all__ = ["PORTED", "SETTINGS", "compiled_class", "fingerprint", "is_current", "twin"]
