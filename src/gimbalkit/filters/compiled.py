"""Every filter on the compiled core: a twin class per Python reference filter.

The twin of a reference class ``F`` derives from the core's ``Filter`` type (the C state
and the per-sample ``update``, ``reset``, ``quaternion`` and the other state properties)
and from ``F`` itself (parameters, validation, documentation), so it is an ``F`` in every
respect but speed: ``isinstance(twin, F)`` holds and its ``params`` are ``F``'s dataclass.
:func:`gimbalkit.filters.filter_class` hands out the twin whenever the C backend is active
(:mod:`gimbalkit.backend`): the choice is explicit, by the backend, never by inspecting
the reference's source at run time.

The reference stays the definition. That each port computes what its reference computes
is proven by ``tests/ccore``, over whole BROAD recordings, 9D and 6D, per-sample updates
with jittered ``dt``, NaN samples and generated streams: a change to a reference that its
port does not follow fails those tests, and a port is brought back in step in the same
change.

Parameters are read once, when the filter is built; change them by building a new
filter.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np

from gimbalkit import backend
from gimbalkit.filters._mag_online import OnlineMagCalibration, state_from
from gimbalkit.filters.base import OrientationFilter, check_batch_inputs, step_times

#: Settings handed to the C core, in the order of its settings structs (csrc/gk_*.h).
SETTINGS = {
    "madgwick": ("beta",),
    "mahony": ("k_p", "k_i", "bias_clip"),
    "complementary": ("tau_acc", "tau_mag", "gravity", "acc_gate_low", "acc_gate_high"),
    "robust": (
        "tau_acc",
        "tau_mag",
        "tau_lead",
        "bias_sigma_init",
        "bias_forgetting_time",
        "bias_sigma_motion",
        "bias_window",
        "bias_rate_noise",
        "bias_vertical_forgetting",
        "bias_sigma_rest",
        "bias_clip",
        "gyro_scale_sigma",
        "gyro_scale_clip",
        "rest_tau",
        "rest_th_gyr",
        "rest_th_gyr_abs",
        "rest_th_acc",
        "rest_min_time",
        "mag_current_tau",
        "mag_ref_tau",
        "mag_norm_th",
        "mag_dip_th",
        "mag_min_match_time",
        "mag_new_time",
        "mag_new_first_time",
        "mag_new_min_gyr",
        "mag_hard_iron_tau",
        "mag_hard_iron_spread_tau",
        "mag_hard_iron_th",
        "mag_hard_iron_min_time",
        "mag_max_rejection_time",
        "mag_rejection_factor",
        "mag_delay",
    ),
}

_twins: dict[type[OrientationFilter], type[OrientationFilter]] = {}


def twin(cls: type[OrientationFilter]) -> type[OrientationFilter]:
    """The compiled twin of reference filter class ``cls``, or ``cls`` itself when the core
    has no port of it (a filter without an entry in :data:`SETTINGS`)."""
    if getattr(cls, "name", "") not in SETTINGS:
        return cls
    return compiled_class(cls)


def compiled_class(cls: type[OrientationFilter]) -> type[OrientationFilter]:
    """Build (once) the twin of ``cls``, whatever backend is active (tests compare the two)."""
    if cls in _twins:
        return _twins[cls]
    kind = cls.name
    names = SETTINGS[kind]

    def __init__(self, rate, **params):
        cls.__init__(self, rate, **params)
        known = {f.name for f in fields(self.params)}
        if set(names) != known:
            raise RuntimeError(
                f"compiled {kind!r} filter expects parameters {sorted(names)}, "
                f"the reference has {sorted(known)}"
            )
        self._configure(kind, tuple(float(getattr(self.params, n)) for n in names), self.dt, self.max_dt)
        if cls.has_covariance:  # the flagship's error model (csrc/gk_covariance.c)
            self._configure_covariance(
                self.covariance_params.as_tuple(), self.params.tau_acc, self.params.tau_mag
            )
        if kind == "robust":  # the flagship's online magnetometer calibration (its options)
            self._mag_online(self._mag_online_enabled, _seed_tuple(self._mag_seed))

    def run(self, gyr, acc, mag=None, *, t=None, t_prev=None, with_covariance=False):
        if with_covariance and not cls.has_covariance:
            raise self._no_covariance()
        gyr, acc, mag = _arrays(gyr, acc, mag)
        n = gyr.shape[0]
        out = np.empty((n, 4))
        if not with_covariance:
            self._run(gyr, acc, mag, out, None, _steps(self, t, n, t_prev))
            return out
        cov = np.empty((n, 3, 3))
        self._run(gyr, acc, mag, out, None, _steps(self, t, n, t_prev), cov)
        return out, cov

    run.__doc__ = cls.run.__doc__
    namespace = {
        "__init__": __init__,
        "run": run,
        "__module__": __name__,
        "__doc__": f"{cls.__name__} on the compiled core (csrc/).\n\n{cls.__doc__ or ''}",
    }
    if kind == "robust":

        def mag_calibration(self):
            state = self._mag_online_state()
            return None if state is None else state_from(*state)

        mag_calibration.__doc__ = cls.__dict__["mag_calibration"].__doc__
        namespace["mag_calibration"] = property(mag_calibration)
    if hasattr(cls, "run_both"):

        def run_both(self, gyr, acc, mag, *, t=None, t_prev=None):
            if mag is None:
                raise ValueError("run_both needs mag, shape (N, 3), µT")
            gyr, acc, mag = _arrays(gyr, acc, mag)
            o9 = np.empty((gyr.shape[0], 4))
            o6 = np.empty((gyr.shape[0], 4))
            self._run(gyr, acc, mag, o9, o6, _steps(self, t, gyr.shape[0], t_prev))
            return o9, o6

        run_both.__doc__ = cls.run_both.__doc__
        namespace["run_both"] = run_both
    if cls.has_covariance:
        namespace["covariance"] = property(
            lambda self: self._covariance, doc=cls.__dict__["covariance"].__doc__
        )
    metaclass: Any = type(cls)  # the reference's (ABCMeta): the twin is built like a class statement
    twin_cls: type[OrientationFilter] = metaclass(f"{cls.__name__}C", (backend.core().Filter, cls), namespace)
    _twins[cls] = twin_cls
    return twin_cls


def _seed_tuple(seed):
    """The flagship's calibration seed as the core takes it: None or 14 floats."""
    return None if seed is None else OnlineMagCalibration(seed).seed_tuple()


def _steps(f, t, n, t_prev):
    """The per-row steps for the core (None without ``t``): validated as the reference does."""
    return None if t is None else np.ascontiguousarray(step_times(t, n, f.dt, t_prev))


def _arrays(gyr, acc, mag):
    """The run inputs as aligned float64 arrays (views when they already are: the core
    reads any strides, so a transposed or sliced recording is not copied)."""
    gyr, acc, mag = check_batch_inputs(gyr, acc, mag)
    gyr, acc = np.require(gyr, requirements="A"), np.require(acc, requirements="A")
    return gyr, acc, None if mag is None else np.require(mag, requirements="A")


__all__ = ["SETTINGS", "compiled_class", "twin"]
