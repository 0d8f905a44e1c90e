"""Accuracy and throughput of every gimbalkit filter and the open peers on BROAD.

Scoring is :func:`gimbalkit.accuracy.score`, i.e. exactly the procedure of the dataset's
README (Laidig et al., "BROAD — A Benchmark for Robust Inertial Orientation Estimation",
Data 6(7), 2021, doi:10.3390/data6070072, CC BY 4.0): earth-frame error quaternion,
RMSE over ``movement == 1`` with NaN reference rows dropped, per-trial RMSEs averaged per
group; for 6D the constant heading offset minimising the heading RMSE is removed first.

Every filter runs twice per trial: 9D (gyr + acc + mag) and 6D (gyr + acc). "incl 6D"
is the inclination RMSE of the 6D run, the README's "inclination" column (this harness
reproduces that column for every peer; "incl 9D" is the 9D run's, shown beside it).

Usage (from the repository root)::

    .venv/bin/python benchmarks/broad.py                        # everything available
    .venv/bin/python benchmarks/broad.py --filters robust,vqf --jobs 2
    .venv/bin/python benchmarks/broad.py --trials 01,24 --plots out/plots
    .venv/bin/python benchmarks/broad.py --from-json benchmarks/results/broad.json --markdown
    .venv/bin/python benchmarks/broad.py --distort-mag 1                    # a fresh raw board per trial
    .venv/bin/python benchmarks/broad.py --distort-mag 1 --calibrate-from 02   # one board, one dance

``--timing`` reruns the table on perturbed sample timing, every trial five ways
(:func:`perturb_timing`, seeded per trial): 30 % of the samples dropped at random, 10 %
of the rows duplicated with the same time (``dt = 0``), a 10 s forward clock jump in
the middle of the trial, a real 1 s gap (samples cut out, true times kept) where the
sensor turns fastest in the middle half, and every filter told a rate 15 % above the true
one (a board sampling at 86.7 Hz labelled 100 Hz; the times stay true). Our filters get
the samples' times (``run(..., t=)``); the peers get the same rows at the nominal
``1/rate`` (VQF takes no per-sample time). The report
gives, per perturbation, the 9D/6D/inclination means and the ratio of each 9D mean to
the same filter's clean 9D mean (JSON: ``broad-timing.json``)::

    .venv/bin/python benchmarks/broad.py --filters robust,vqf --jobs 2 --timing --throughput-samples 0

``--covariance`` also checks the orientation error covariance of every filter that has
one (``run(..., with_covariance=True)``, :mod:`gimbalkit.filters._covariance`): per trial,
the fraction of scored samples whose normalized error ``δθᵀ P⁻¹ δθ`` lies within the 95 %
χ²(3) bound (7.81), and the tilt alone (``δθ_x, δθ_y`` with ``P``'s horizontal block)
within χ²(2) (5.99). ``δθ`` is the scored error itself, the earth-frame rotation vector
with ``q_ref = exp(δθ/2) ⊗ q_est``, on exactly the samples the accuracy table scores.
9D is scored without alignment, so ``δθ`` is the filter's error as it ran. 6D is scored
after removing the trial's best constant heading offset (a non-causal fit over the
whole trial): ``δθ`` is then the error of the aligned estimate, and ``P`` is turned by
the same rotation about the vertical; its heading variance is the filter's "unknown"
(π²/3), so the 6D χ²(3) figure says little beyond the tilt's. A consistent covariance
gives 0.95. The speed table gains a ``run+cov`` column (the compiled run with the
covariance tracked) and the ratio of each run to vqf's ``updateBatch``
(JSON: ``broad-covariance.json``)::

    .venv/bin/python benchmarks/broad.py --filters robust,vqf --jobs 2 --covariance

The covariance's noise model was fitted on these trials; its leave-trials-out figure
(parameters chosen on half the trials, scored on the other half) is
``benchmarks/covariance_split.py``.

``--distort-mag SEED`` applies the hard and soft iron of an uncalibrated board
(:func:`gimbalsim.board_iron.random_board`: 25 µT hard iron, 12 % anisotropic soft iron) to
every trial's magnetometer: a fresh board per trial (seed ``SEED + trial number``), or,
with ``--calibrate-from TRIAL``, one board (seed ``SEED``) for all trials, calibrated once
by :func:`gimbalkit.calibration.fit_magnetometer` on that trial's distorted magnetometer
alone and the fit applied to every trial before any filter sees it (the real workflow: one
calibration dance, then every run).

``--online-calibration`` reports the flagship's online magnetometer calibration
(:mod:`gimbalkit.filters._mag_online`, ``mag_online=True``; off by default):
``robust-online`` (the flagship with it on) runs beside ``robust``, the tables gain the mean over the
eight rotation-rich trials (01 02 04 05 06 08 24 26), and a per-trial table gives when the
calibration converged (hard iron alone, then with the soft iron), its stage at the end,
its coverage and hard-iron standard error (JSON: ``broad-online.json``). With
``--distort-mag`` (a fresh board per trial) it also gives two references that are not
filters (:func:`calibration_bound`): the flagship with the true calibration from the
first second an offline fit on the data so far is accurate ("bound"), or from the second
the online calibration converged ("oracle@conv"), the raw first heading held before::

    .venv/bin/python benchmarks/broad.py --filters robust,vqf --jobs 2 --throughput-samples 0 \
        --distort-mag 1 --online-calibration

Our filters run on the active backend (``--backend`` or ``$GIMBALKIT_BACKEND``; the
compiled twins equal the Python reference), and are timed on both when the compiled
core is built.

Filter names: every ``gimbalkit.filters.names()`` entry, plus the peers
``vqf`` (VQF online), ``vqf-offline`` (offlineVQF), ``vqf-basic`` (BasicVQF),
``fusion`` (imufusion Ahrs + Bias), ``ahrs-madgwick`` (β 0.1), ``ahrs-mahony``
(Kp 0.74, Ki 0.0012), each when its package is installed (the ``bench`` extra).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import multiprocessing
import os
import sys
import time
from pathlib import Path

# One thread for any BLAS that a peer, the scoring or scipy's loadmat pulls in (as in
# core.py): idle BLAS threads spin for a while after their work and take the other of two
# cores (on a shared VM, often the hyper-thread sibling) from whichever loop is timed next.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = REPO.parent / "shared" / "data" / "broad"
DEFAULT_JSON = REPO / "benchmarks" / "results" / "broad.json"

from gimbalkit import accuracy, backend, filters, quat  # noqa: E402
from gimbalkit.logs.broad import read_broad, trial_group  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import machine  # noqa: E402

#: Figures from the BROAD README's peer table (9D total, 6D total, inclination), degrees.
#: Our classics are listed against the peer implementation with the same gains.
PUBLISHED = {
    "vqf": (2.33, 2.54, 0.72),
    "vqf-offline": (1.95, 2.48, 0.52),
    "vqf-basic": (3.32, 7.19, 0.96),
    "ahrs-madgwick": (4.64, 7.79, 2.72),
    "ahrs-mahony": (8.38, 8.70, 3.48),
    "fusion": (10.26, 5.54, 4.07),
    "madgwick": (4.64, 7.79, 2.72),
    "mahony": (8.38, 8.70, 3.48),
}


# --------------------------------------------------------------------------- peers
class Peer:
    """A peer implementation: ``estimate`` for accuracy, ``batch``/``loop`` for speed."""

    name = ""
    package = ""

    def available(self) -> bool:
        try:
            __import__(self.package)
        except ImportError:
            return False
        return True

    def estimate(self, gyr, acc, mag, rate, t=None):  # -> (N, 4) sensor-to-ENU
        """The orientation after each row; ``t`` (sample times) is ignored: peers assume
        ``1/rate`` between rows (VQF, for one, takes no per-sample time)."""
        return self.batch(gyr, acc, mag, rate)

    def batch(self, gyr, acc, mag, rate):
        raise NotImplementedError

    def loop(self, gyr, acc, mag, rate):
        """Per-sample update loop; None when the peer has no per-sample API."""
        return None


class VQFPeer(Peer):
    name, package = "vqf", "vqf"

    def _make(self, rate):
        import vqf

        return vqf.VQF(1.0 / rate)

    def batch(self, gyr, acc, mag, rate):
        out = self._make(rate).updateBatch(
            np.ascontiguousarray(gyr),
            np.ascontiguousarray(acc),
            None if mag is None else np.ascontiguousarray(mag),
        )
        return out["quat6D"] if mag is None else out["quat9D"]

    def loop(self, gyr, acc, mag, rate):
        v = self._make(rate)
        q = np.empty((gyr.shape[0], 4))
        g, a = np.ascontiguousarray(gyr), np.ascontiguousarray(acc)
        if mag is None:
            for i in range(g.shape[0]):
                v.update(g[i], a[i])
                q[i] = v.getQuat6D()
        else:
            m = np.ascontiguousarray(mag)
            for i in range(g.shape[0]):
                v.update(g[i], a[i], m[i])
                q[i] = v.getQuat9D()
        return q


class BasicVQFPeer(VQFPeer):
    name = "vqf-basic"

    def _make(self, rate):
        import vqf

        return vqf.BasicVQF(1.0 / rate)


class OfflineVQFPeer(Peer):
    name, package = "vqf-offline", "vqf"

    def batch(self, gyr, acc, mag, rate):
        import vqf

        m = np.zeros_like(gyr) if mag is None else mag
        out = vqf.offlineVQF(
            np.ascontiguousarray(gyr), np.ascontiguousarray(acc), np.ascontiguousarray(m), 1.0 / rate
        )
        return out["quat6D"] if mag is None else out["quat9D"]


class FusionPeer(Peer):
    """x-io Fusion (imufusion): gain 0.5 with its gyroscope bias module, otherwise defaults."""

    name, package = "fusion", "imufusion"

    def batch(self, gyr, acc, mag, rate):
        import imufusion

        settings = imufusion.AhrsSettings()
        settings.sample_rate = rate
        settings.gain = 0.5
        # Known trap: the constructor's convention= argument is ignored; set it here.
        settings.convention = imufusion.CONVENTION_ENU
        ahrs = imufusion.Ahrs()
        ahrs.set_settings(settings)
        bias_settings = imufusion.BiasSettings()
        bias_settings.sample_rate = rate
        bias = imufusion.Bias()
        bias.set_settings(bias_settings)
        # imufusion takes deg/s and g (its magnetometer unit is arbitrary).
        g = np.ascontiguousarray(np.degrees(gyr))
        a = np.ascontiguousarray(acc / 9.81)
        q = np.empty((g.shape[0], 4))
        if mag is None:
            for i in range(g.shape[0]):
                ahrs.update_no_magnetometer(bias.update(g[i]), a[i])
                q[i] = ahrs.get_quaternion()
        else:
            m = np.ascontiguousarray(mag)
            for i in range(g.shape[0]):
                ahrs.update(bias.update(g[i]), a[i], m[i])
                q[i] = ahrs.get_quaternion()
        return q

    def loop(self, gyr, acc, mag, rate):
        return self.batch(gyr, acc, mag, rate)


_NWU_TO_ENU = np.array([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)])


def _premultiply(p, q):
    # On component arrays: a peer's output may hold NaN rows, which multiply rejects.
    return np.stack(quat.mul_unpacked_s(*p, *q.T), axis=1)


class AhrsMadgwickPeer(Peer):
    name, package = "ahrs-madgwick", "ahrs"
    gain = 0.1

    def batch(self, gyr, acc, mag, rate):
        from ahrs.filters import Madgwick

        q = Madgwick(gyr=gyr, acc=acc, mag=mag, frequency=rate, gain=self.gain).Q
        # Known trap: its MARG update uses the reference field [bx, 0, bz] (x north): NWU.
        return q if mag is None else _premultiply(_NWU_TO_ENU, q)

    def loop(self, gyr, acc, mag, rate):
        from ahrs.common.orientation import acc2q
        from ahrs.filters import Madgwick

        f = Madgwick(frequency=rate, gain=self.gain)
        q = np.empty((gyr.shape[0], 4))
        q[0] = acc2q(acc[0])
        for i in range(1, gyr.shape[0]):
            q[i] = (
                f.updateIMU(q[i - 1], gyr[i], acc[i])
                if mag is None
                else f.updateMARG(q[i - 1], gyr[i], acc[i], mag[i])
            )
        return q


class AhrsMahonyPeer(Peer):
    name, package = "ahrs-mahony", "ahrs"
    k_p, k_i = 0.74, 0.0012  # the BROAD paper's best Mahony gains

    def batch(self, gyr, acc, mag, rate):
        from ahrs.filters import Mahony

        return Mahony(gyr=gyr, acc=acc, mag=mag, frequency=rate, k_P=self.k_p, k_I=self.k_i).Q

    def loop(self, gyr, acc, mag, rate):
        from ahrs.common.orientation import acc2q
        from ahrs.filters import Mahony

        f = Mahony(frequency=rate, k_P=self.k_p, k_I=self.k_i)
        q = np.empty((gyr.shape[0], 4))
        q[0] = acc2q(acc[0])
        for i in range(1, gyr.shape[0]):
            q[i] = (
                f.updateIMU(q[i - 1], gyr[i], acc[i])
                if mag is None
                else f.updateMARG(q[i - 1], gyr[i], acc[i], mag[i])
            )
        return q


PEERS: dict[str, Peer] = {
    p.name: p
    for p in (VQFPeer(), OfflineVQFPeer(), BasicVQFPeer(), FusionPeer(), AhrsMadgwickPeer(), AhrsMahonyPeer())
}


class OursRunner:
    """A gimbalkit filter by registry name, with its default parameters (or ``params``)."""

    def __init__(self, name, **params):
        self.name = name
        self.params = params

    def estimate(self, gyr, acc, mag, rate, t=None):
        return filters.create(self.name, rate, **self.params).run(gyr, acc, mag, t=t)

    def batch(self, gyr, acc, mag, rate):
        return filters.create(self.name, rate, **self.params).run(gyr, acc, mag)

    def batch_t(self, gyr, acc, mag, rate):
        """``run`` given each sample's time (uniform here: the cost of per-sample ``dt``)."""
        t = np.arange(gyr.shape[0]) / rate
        return filters.create(self.name, rate, **self.params).run(gyr, acc, mag, t=t)

    def batch_covariance(self, gyr, acc, mag, rate):
        """``run`` with the error covariance tracked; None for a filter without one."""
        f = filters.create(self.name, rate)
        return f.run(gyr, acc, mag, with_covariance=True)[0] if f.has_covariance else None

    def loop(self, gyr, acc, mag, rate):
        f = filters.create(self.name, rate, **self.params)
        q = np.empty((gyr.shape[0], 4))
        if mag is None:
            for i in range(gyr.shape[0]):
                q[i] = f.update(gyr[i], acc[i])
        else:
            for i in range(gyr.shape[0]):
                q[i] = f.update(gyr[i], acc[i], mag[i])
        return q


#: Variants of our filters by benchmark name: the flagship with its online magnetometer
#: calibration on (off by default: the field used as given), with ``--online-calibration``.
VARIANTS = {"robust-online": ("robust", {"mag_online": True})}
#: The rotation-rich trials: the motion covers the sphere of field directions (issue 14).
ROTATION_RICH = ("01", "02", "04", "05", "06", "08", "24", "26")


def runner(name):
    """The runner for a filter name: ours first, then their variants, then the peers."""
    if name in filters.names():
        return OursRunner(name)
    if name in VARIANTS:
        base, params = VARIANTS[name]
        return OursRunner(base, **params)
    if name in PEERS:
        return PEERS[name]
    raise SystemExit(
        f"unknown filter {name!r}; ours: {', '.join(filters.names()) or '(none)'}; peers: {', '.join(PEERS)}"
    )


def available_filters() -> list[str]:
    return list(filters.names()) + [n for n, p in PEERS.items() if p.available()]


# --------------------------------------------------------------------------- one trial
def board_for(trial_name: str, seed: int, one_board: bool):
    """The simulated board iron of a trial (see the module docstring)."""
    from gimbalsim.board_iron import random_board

    return random_board(seed if one_board else seed + int(trial_name[:2]))


#: The timing perturbations of ``--timing`` (see :func:`perturb_timing`).
TIMING_PERTURBATIONS = ("drops", "duplicates", "jump", "gap", "mislabelled")
#: Their parameters: fraction dropped, fraction duplicated, clock jump in s, gap in s.
DROP_FRACTION, DUPLICATE_FRACTION, JUMP_S, GAP_S = 0.30, 0.10, 10.0, 1.0
#: ``"mislabelled"``: the rate every filter is told, over the true one: boards that sample
#: at 86.7 Hz labelled 100 Hz (issue 15, from the consumer IMUs on a robot arm).
RATE_LABEL_FACTOR = 100.0 / 86.7


def perturb_timing(kind: str, n: int, rate: float, seed: int, gyr=None):
    """Rows and times of a perturbed copy of an ``n``-sample recording at ``rate`` Hz.

    Parameters
    ----------
    kind : str
        ``"drops"``: each sample dropped with probability 0.3, the rest keep their true
        times. ``"duplicates"``: 10 % of the rows (drawn without replacement) appear
        twice, the copy with the same time (``dt = 0``). ``"jump"``: every row kept, the
        clock 10 s ahead from the middle row on. ``"gap"``: 1 s of samples cut out
        (true times kept) where the sensor turns fastest, by the mean gyro norm over the
        cut, in the middle half of the recording (a USB hiccup while the robot moves).
        ``"mislabelled"``: every row at its true time; the filters are told the rate
        times :data:`RATE_LABEL_FACTOR` (``rate_for``).
    n, rate : int, float
        Length and rate of the clean recording (times ``i / rate``).
    seed : int
        Seed of the draw.
    gyr : array_like of shape (n, 3), optional
        The recording's gyro, rad/s (``"gap"`` only).

    Returns
    -------
    idx : numpy.ndarray of int, shape (M,)
        Row of the clean recording for each perturbed row (data and reference).
    t : numpy.ndarray, shape (M,)
        Time of each perturbed row, s, non-decreasing.
    """
    rng = np.random.default_rng(seed)
    t0 = np.arange(n) / rate
    if kind == "drops":
        idx = np.flatnonzero(rng.random(n) >= DROP_FRACTION)
        return idx, t0[idx]
    if kind == "duplicates":
        extra = rng.choice(n, int(round(DUPLICATE_FRACTION * n)), replace=False)
        idx = np.sort(np.concatenate([np.arange(n), extra]), kind="stable")
        return idx, t0[idx]
    if kind == "jump":
        t = t0.copy()
        t[n // 2 :] += JUMP_S
        return np.arange(n), t
    if kind == "mislabelled":
        return np.arange(n), t0
    if kind == "gap":
        length = int(round(GAP_S * rate))
        w = np.convolve(np.linalg.norm(np.asarray(gyr, float), axis=1), np.ones(length), "valid")
        start = n // 4 + int(np.argmax(w[n // 4 : 3 * n // 4 - length]))
        idx = np.concatenate([np.arange(start), np.arange(start + length, n)])
        return idx, t0[idx]
    raise ValueError(f"unknown timing perturbation {kind!r}; known: {', '.join(TIMING_PERTURBATIONS)}")


def rate_for(kind: str, rate: float) -> float:
    """The nominal rate, Hz, the filters are told under a timing perturbation."""
    return rate * RATE_LABEL_FACTOR if kind == "mislabelled" else rate


def score_filters(names, rec, idx=None, t=None, rate=None):
    """``{name: {"9d": score, "6d": score}}`` of every filter on ``rec`` (rows ``idx`` at
    times ``t``, told ``rate`` Hz: the recording's own by default)."""
    rate = rec.rate if rate is None else rate
    gyr, acc, mag, ref, mov = rec.gyr, rec.acc, rec.mag, rec.ref_quat, rec.movement
    if idx is not None:
        gyr, acc, mag, ref, mov = gyr[idx], acc[idx], mag[idx], ref[idx], mov[idx]
    out = {}
    for name in names:
        r = runner(name)
        entry = {}
        for mode, m in (("9d", mag), ("6d", None)):
            try:
                q = np.asarray(r.estimate(gyr, acc, m, rate, t=t), dtype=np.float64)
                entry[mode] = accuracy.score(q, ref, mov, remove_heading=(mode == "6d")).as_dict()
            except Exception as exc:  # one broken filter must not sink the whole run
                entry[mode] = {"error": f"{type(exc).__name__}: {exc}"}
        out[name] = entry
    return out


def covariance_consistency(names, rec):
    """``{name: {"9d": {...}, "6d": {...}}}``: the χ² consistency of each filter's
    covariance on ``rec`` (filters without one are left out; module docstring)."""
    from gimbalkit.filters._covariance import CHI2_95_2, CHI2_95_3, error_vectors, normalized_errors

    mask = (np.asarray(rec.movement).reshape(-1) != 0) & np.all(np.isfinite(rec.ref_quat), axis=1)
    out = {}
    for name in names:
        if name not in filters.names() or not filters.filter_class(name).has_covariance:
            continue
        entry = {}
        for mode, mag in (("9d", rec.mag), ("6d", None)):
            q, P = filters.create(name, rec.rate).run(rec.gyr, rec.acc, mag, with_covariance=True)
            offset = accuracy.heading_offset(q, rec.ref_quat, mask) if mode == "6d" else 0.0
            n3, n2 = normalized_errors(q, P, rec.ref_quat, offset)
            d = error_vectors(accuracy.remove_heading_offset(q, offset), rec.ref_quat)[mask]
            Pm = P[mask]
            entry[mode] = {
                "chi2_3": float(np.mean(n3[mask] <= CHI2_95_3)),
                "chi2_2": float(np.mean(n2[mask] <= CHI2_95_2)),
                "mean_nees_3": float(np.mean(n3[mask])),
                "tilt_rms_deg": float(np.degrees(np.sqrt(np.mean(np.sum(d[:, :2] ** 2, axis=1))))),
                "tilt_sigma_deg": float(np.degrees(np.sqrt(np.mean(Pm[:, 0, 0] + Pm[:, 1, 1])))),
                "heading_rms_deg": float(np.degrees(np.sqrt(np.mean(d[:, 2] ** 2)))),
                "heading_sigma_deg": float(np.degrees(np.sqrt(np.mean(Pm[:, 2, 2])))),
            }
        out[name] = entry
    return out


def online_report(rec, mag):
    """How the flagship's online magnetometer calibration went on one trial: when it
    converged (s from the start, to the second; None: never), on hard iron alone (stage 1)
    and with the soft iron (stage 2), when the scored movement starts, and its state at
    the end."""
    f = filters.create("robust", rec.rate, mag_online=True)
    chunk = max(1, int(round(rec.rate)))
    converged_at = full_at = None
    for i in range(0, len(rec), chunk):
        f.run(rec.gyr[i : i + chunk], rec.acc[i : i + chunk], mag[i : i + chunk])
        s = f.mag_calibration
        if converged_at is None and s.converged:
            converged_at = min(i + chunk, len(rec)) / rec.rate
        if full_at is None and s.stage == 2:
            full_at = min(i + chunk, len(rec)) / rec.rate
    s = f.mag_calibration
    moving = np.flatnonzero(rec.movement == 1)
    return {
        "converged_at_s": converged_at,
        "full_at_s": full_at,
        "stage": s.stage,
        "movement_from_s": float(moving[0] / rec.rate) if moving.size else None,
        "converged": s.converged,
        "coverage": s.coverage,
        "sigma_hard_uT": s.sigma_hard_uT if math.isfinite(s.sigma_hard_uT) else None,
        "field_uT": s.calibration.field_uT,
        "hard_iron_uT": s.hard_iron.tolist(),
    }


#: The reference row of ``--online-calibration`` with ``--distort-mag`` (see
#: :func:`calibration_bound`): the offline fit is tried on the data up to each whole
#: second, thinned to about this rate, Hz (the fit needs directions, not density) ...
BOUND_FIT_RATE = 25.0
#: ... and counts as accurate when the field it calibrates points within this RMS angle,
#: degrees, of the lab-calibrated field over the whole trial (the flagship's own error
#: model of an undisturbed field's heading, CovarianceParams.mag_heading_sigma, 1.5°), or
#: within the angle of the fit on the whole trial when that is larger (the best the data
#: ever allow).
BOUND_ACCURATE_DEG = 1.5


def calibration_bound(rec, raw, clean, converged_at_s=None):
    """A reference for the online calibration, not a filter: the flagship's error if the
    true calibration were known from the first second ``t*`` at which the data up to it
    allow an accurate causal fit (:func:`gimbalkit.calibration.fit_magnetometer` on the
    distorted field up to ``t*``, accurate by :data:`BOUND_ACCURATE_DEG` against the
    lab-calibrated field; an oracle, it uses the truth and the whole trial to judge), and
    re-acquired at once; before ``t*`` the heading is the first
    raw sample's held on the gyro (what a filter that has no calibration yet must do
    unless it guesses from partial data, as the online stage 1 does, so the online filter
    can beat this row before ``t*``; after ``t*`` nothing causal can do better than the
    flagship on the calibrated field).

    Parameters
    ----------
    rec : BroadRecording
        The trial (gyro, accelerometer, reference, movement).
    raw, clean : numpy.ndarray, shape (N, 3)
        Its distorted and its lab-calibrated field, µT.
    converged_at_s : float, optional
        When the online calibration first converged, s: also score the same construction
        with the true calibration from then on (``score_9d_at_online``: what a perfect
        calibration accepted as early as the online one would give; the rest of the
        online error is its calibration's).

    Returns
    -------
    dict
        ``fit_at_s`` (``t*``, s; None when no prefix allows an accurate fit: the row is
        then the held heading throughout), ``score_9d`` (the BROAD score dict), and
        ``score_9d_at_online`` (None without ``converged_at_s``).
    """
    from gimbalkit.calibration import fit_magnetometer

    n = len(rec)
    per = max(1, int(round(rec.rate)))
    thin = max(1, int(round(rec.rate / BOUND_FIT_RATE)))
    ok = np.all(np.isfinite(raw), axis=1) & np.all(np.isfinite(clean), axis=1)

    def error_deg(j):
        """RMS direction error, degrees, of the fit on the first j samples (inf: no fit)."""
        try:
            fit = fit_magnetometer(raw[:j:thin])
        except ValueError:  # InsufficientCoverage, too few samples
            return math.inf
        u, v = fit.apply(raw[ok]), clean[ok]
        c = np.sum(u * v, axis=1) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
        return float(np.degrees(np.sqrt(np.mean(np.arccos(np.clip(c, -1.0, 1.0)) ** 2))))

    best = error_deg(n)
    fit_at = None
    if math.isfinite(best):
        for j in range(per, n + per, per):
            j = min(j, n)
            if error_deg(j) <= max(BOUND_ACCURATE_DEG, best):
                fit_at = j
                break
    held = np.full_like(raw, np.nan)
    held[0] = raw[0]
    q_held = filters.create("robust", rec.rate).run(rec.gyr, rec.acc, held)
    q_cal = filters.create("robust", rec.rate).run(rec.gyr, rec.acc, clean)

    def score_from(j):
        q = q_held.copy()
        if j is not None:
            q[j:] = q_cal[j:]
        return accuracy.score(q, rec.ref_quat, rec.movement).as_dict()

    return {
        "fit_at_s": None if fit_at is None else fit_at / rec.rate,
        "score_9d": score_from(fit_at),
        "score_9d_at_online": None
        if converged_at_s is None
        else score_from(min(n, int(round(converged_at_s * rec.rate)))),
    }


def run_trial(task):
    """Score every filter on one trial (runs in a worker process)."""
    path, names, plot_dir, distort, timing, covariance, online = task
    rec = read_broad(path)
    clean = rec.mag
    if distort is not None:
        seed, cal = distort
        rec.mag = board_for(rec.name, seed, cal is not None).distort(rec.mag)
        if cal is not None:
            hard, soft = cal
            rec.mag = (rec.mag - np.asarray(hard)) @ np.asarray(soft).T
    result = {
        "trial": rec.name,
        "group": trial_group(rec.name),
        "samples": len(rec),
        "scores": {},
        "seconds": {},
    }
    curves = {}
    for name in names:
        r = runner(name)
        entry = {}
        t0 = time.perf_counter()
        for mode, mag in (("9d", rec.mag), ("6d", None)):
            try:
                q = np.asarray(r.estimate(rec.gyr, rec.acc, mag, rec.rate), dtype=np.float64)
                s = accuracy.score(q, rec.ref_quat, rec.movement, remove_heading=(mode == "6d"))
                entry[mode] = s.as_dict()
                if plot_dir and mode == "9d":
                    curves[name] = np.degrees(
                        accuracy.error_angles(accuracy.error_quaternion(q, rec.ref_quat))[0]
                    )
            except Exception as exc:  # one broken filter must not sink the whole run
                entry[mode] = {"error": f"{type(exc).__name__}: {exc}"}
        result["seconds"][name] = time.perf_counter() - t0
        result["scores"][name] = entry
    if plot_dir and curves:
        result["plot"] = plot_trial(rec, curves, Path(plot_dir))
    if covariance:
        result["covariance"] = covariance_consistency(names, rec)
    if online:
        result["online"] = online_report(rec, rec.mag)
        if distort is not None and distort[1] is None:
            result["bound"] = calibration_bound(rec, rec.mag, clean, result["online"]["converged_at_s"])
    if timing:
        seed = 1000 + int(rec.name[:2]) if rec.name[:2].isdigit() else 1000
        result["timing"] = {}
        for kind in TIMING_PERTURBATIONS:
            idx, t = perturb_timing(kind, len(rec), rec.rate, seed, rec.gyr)
            result["timing"][kind] = score_filters(names, rec, idx, t, rate_for(kind, rec.rate))
    return result


def timing_table(results, names):
    """``{perturbation: {name: {total_9d, total_6d, incl_6d, ratio_9d}}}`` over all trials;
    ``ratio_9d`` is the 9D mean over the same filter's clean 9D mean."""
    clean = group_means(results, names)["all"]
    table = {}
    for kind in TIMING_PERTURBATIONS:
        rs = [{"group": r["group"], "scores": r["timing"][kind]} for r in results]
        g = group_means(rs, names)["all"]
        table[kind] = {
            n: {
                "total_9d": g[n]["total_9d"],
                "total_6d": g[n]["total_6d"],
                "incl_6d": g[n]["incl_6d"],
                "ratio_9d": g[n]["total_9d"] / clean[n]["total_9d"],
            }
            for n in names
        }
    table["clean"] = {
        n: {
            "total_9d": clean[n]["total_9d"],
            "total_6d": clean[n]["total_6d"],
            "incl_6d": clean[n]["incl_6d"],
            "ratio_9d": 1.0,
        }
        for n in names
    }
    return table


def print_timing_report(table, names, out=None):
    """The ``--timing`` table: one block per perturbation, clean first."""
    out = sys.stdout if out is None else out
    w = max([len(n) for n in names] + [6])
    what = {
        "clean": "clean (1/rate)",
        "drops": f"{DROP_FRACTION:.0%} of samples dropped, true t",
        "duplicates": f"{DUPLICATE_FRACTION:.0%} of rows duplicated, dt = 0",
        "jump": f"{JUMP_S:g} s clock jump mid-trial",
        "gap": f"{GAP_S:g} s gap while turning fastest",
        "mislabelled": f"rate labelled {RATE_LABEL_FACTOR - 1:.0%} high, true t",
    }
    print("\nTiming faults, all trials (our filters get t, peers 1/rate); mean RMSE in degrees", file=out)
    print(f"{'perturbation':<34} {'filter':<{w}} {'9D':>7} {'6D':>7} {'incl':>7} {'9D/clean':>9}", file=out)
    for kind in ("clean", *TIMING_PERTURBATIONS):
        for n in names:
            v = table[kind][n]
            print(
                f"{what[kind]:<34} {n:<{w}} {_f(v['total_9d'])} {_f(v['total_6d'])} {_f(v['incl_6d'])} "
                f"{_f(v['ratio_9d'], 9, 3)}",
                file=out,
            )


def plot_trial(rec, curves, plot_dir: Path):
    """Total 9D error over time per filter, movement phase shaded; returns the file or None."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    plot_dir.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(11, 4))
    if rec.movement is not None:
        m = rec.movement.astype(np.int8)
        edges = np.flatnonzero(np.diff(np.concatenate(([0], m, [0]))))
        for k, (a, b) in enumerate(zip(edges[::2], edges[1::2])):
            ax.axvspan(rec.t[a], rec.t[b - 1], color="0.9", label="movement" if k == 0 else None)
    for name, e in curves.items():
        ax.plot(rec.t, e, lw=0.7, label=name)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("total error, 9D (°)")
    ax.set_title(f"BROAD {rec.name}")
    ax.set_ylim(bottom=0)
    ax.legend(loc="upper left", fontsize=8, ncol=4)
    fig.tight_layout()
    out = plot_dir / f"{rec.name}.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return str(out)


# --------------------------------------------------------------------------- throughput
def throughput(names, rec, samples, covariance=False, repeats=5):
    """samples/s of ``run`` (batch) and of a per-sample ``update`` loop, 9D, per filter;
    with ``covariance`` also of ``run(..., with_covariance=True)`` (``batch_covariance``).

    Our filters are timed on every available backend (``name [c]``, ``name [python]``;
    see :mod:`gimbalkit.backend`), the peers once. Each figure is the best of ``repeats``
    runs (as ``timeit`` advises: on a shared machine the slower runs measure the other
    processes, the fastest the code), and the runs are interleaved: each round times
    every filter and kind once, so a ratio (ours over vqf) compares runs from the same
    stretch of the machine's load, not ours from one minute with the peer's from the next.
    """
    n = min(samples, len(rec))
    gyr, acc, mag = rec.gyr[:n], rec.acc[:n], rec.mag[:n]
    tasks = []  # (row label, kind, backend or None, runner)
    backends = ("c", "python") if backend.available() else ("python",)
    for name in names:
        r = runner(name)
        if isinstance(r, OursRunner):
            with backend.using("python"):
                reference = filters.filter_class(name)
            kinds = ("batch", "batch_t", "loop") + (("batch_covariance",) if covariance else ())
            for b in backends:
                with backend.using(b):
                    if b == "c" and filters.filter_class(name) is reference:
                        continue  # no current compiled port: it would time the reference again
                tasks += [(f"{name} [{b}]", kind, b, r) for kind in kinds]
        else:
            tasks += [(name, kind, None, r) for kind in ("batch", "loop")]
    best = {(label, kind): math.inf for label, kind, _, _ in tasks}
    unsupported = set()
    for _ in range(repeats):
        for label, kind, b, r in tasks:
            if (label, kind) in unsupported:
                continue
            with backend.using(b) if b else contextlib.nullcontext():
                t0 = time.perf_counter()
                q = getattr(r, kind)(gyr, acc, mag, rec.rate)
                elapsed = time.perf_counter() - t0
            if q is None:  # e.g. no covariance: nothing was timed
                unsupported.add((label, kind))
            else:
                best[label, kind] = min(best[label, kind], elapsed)
    out = {}
    for label, kind, _, _ in tasks:
        out.setdefault(label, {})[kind] = None if (label, kind) in unsupported else n / best[label, kind]
    return out


# --------------------------------------------------------------------------- report
def group_means(results, names, rotation_rich=False):
    groups = {"undisturbed": [], "disturbed": [], "all": []}
    if rotation_rich:
        groups["rotation-rich"] = []
    for r in results:
        groups[r["group"]].append(r)
        groups["all"].append(r)
        if rotation_rich and r["trial"][:2] in ROTATION_RICH:
            groups["rotation-rich"].append(r)
    table = {}
    for g, rs in groups.items():
        if not rs:
            continue
        table[g] = {}
        for name in names:
            vals = {}
            for key, mode, field in (
                ("total_9d", "9d", "total_rmse_deg"),
                ("total_6d", "6d", "total_rmse_deg"),
                ("incl_9d", "9d", "inclination_rmse_deg"),
                ("incl_6d", "6d", "inclination_rmse_deg"),
                ("heading_9d", "9d", "heading_rmse_deg"),
            ):
                xs = [r["scores"][name][mode].get(field, float("nan")) for r in rs]
                vals[key] = float(np.mean(xs)) if xs else float("nan")
            vals["trials"] = len(rs)
            table[g][name] = vals
    return table


def print_online_report(results, names, out=None):
    """The ``--online-calibration`` per-trial table: the flagship's calibration and its
    9D error with it (robust-online) beside the other filters' 9D errors."""
    out = sys.stdout if out is None else out
    others = [n for n in names if n != "robust-online"]
    print("\n== online magnetometer calibration (flagship, mag_online=True), per trial ==", file=out)
    bounded = all("bound" in r for r in results)
    head = "trial  rot  moves s  conv s  full s  stage end  coverage  σ hard µT  online 9D"
    if bounded:
        head += "  fit s*  bound 9D  oracle@conv"
    print(head + "".join(f"  {n + ' 9D':>{max(9, len(n) + 3)}}" for n in others), file=out)
    for r in results:
        o = r["online"]
        conv = "never" if o["converged_at_s"] is None else f"{o['converged_at_s']:.0f}"
        full = "never" if o.get("full_at_s") is None else f"{o['full_at_s']:.0f}"
        sig = "n/a" if o["sigma_hard_uT"] is None else f"{o['sigma_hard_uT']:.2f}"
        moves = "n/a" if o["movement_from_s"] is None else f"{o['movement_from_s']:.0f}"
        line = (
            f"{r['trial'][:2]:<5}  {'yes' if r['trial'][:2] in ROTATION_RICH else 'no':<3}  {moves:>7}  "
            f"{conv:>6}  {full:>6}  {o.get('stage', 0):>9}  {o['coverage']:8.2f}  {sig:>9}  "
            f"{_f(r['scores']['robust-online']['9d'].get('total_rmse_deg'), 9)}"
        )
        if bounded:
            b = r["bound"]
            fit = "never" if b["fit_at_s"] is None else f"{b['fit_at_s']:.0f}"
            at = b.get("score_9d_at_online") or {}
            line += f"  {fit:>6}  {_f(b['score_9d'].get('total_rmse_deg'), 8)}"
            line += f"  {_f(at.get('total_rmse_deg'), 11)}"
        line += "".join(
            f"  {_f(r['scores'][n]['9d'].get('total_rmse_deg'), max(9, len(n) + 3))}" for n in others
        )
        print(line, file=out)
    if bounded:
        print(
            "\nreferences, not filters (calibration_bound): the flagship with the true calibration, "
            "the raw first heading\nheld on the gyro before. bound: from s*, the first second the "
            "offline fit on the data up to it is\naccurate (RMS direction error ≤ "
            f"max({BOUND_ACCURATE_DEG}°, the whole trial's fit's)); oracle@conv: from the second "
            "the online\ncalibration first converged. 9D mean:",
            file=out,
        )
        for label, rs in (
            ("rotation-rich", [r for r in results if r["trial"][:2] in ROTATION_RICH]),
            ("all", results),
        ):
            if rs:
                xs = [r["bound"]["score_9d"].get("total_rmse_deg", float("nan")) for r in rs]
                zs = [
                    (r["bound"].get("score_9d_at_online") or {}).get("total_rmse_deg", float("nan"))
                    for r in rs
                ]
                ys = [r["scores"]["robust-online"]["9d"].get("total_rmse_deg", float("nan")) for r in rs]
                print(
                    f"  {label} ({len(rs)} trials): bound {np.mean(xs):.2f}, oracle@conv {np.mean(zs):.2f}, "
                    f"robust-online {np.mean(ys):.2f}",
                    file=out,
                )


def _f(x, w=7, p=2):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return " " * (w - 3) + "n/a"
    return f"{x:{w}.{p}f}"


def _rate(x):
    if x is None:
        return "      n/a"
    return f"{x / 1e3:8.1f}k" if x < 1e6 else f"{x / 1e6:8.2f}M"


def print_report(table, results, names, speed, out=None, cpu=None):
    out = sys.stdout if out is None else out
    w = max([len(n) for n in names] + [6])
    for g, rows in table.items():
        n_trials = next(iter(rows.values()))["trials"]
        print(f"\n== {g} ({n_trials} trials): mean of per-trial RMSE, degrees ==", file=out)
        print(f"{'filter':<{w}}  9D tot  6D tot incl 6D incl 9D  9D head   | README 9D/6D/incl", file=out)
        for name in names:
            v = rows[name]
            pub = PUBLISHED.get(name) if g == "all" else None
            ref = "" if pub is None else f"   | {pub[0]:.2f} / {pub[1]:.2f} / {pub[2]:.2f}"
            print(
                f"{name:<{w}} {_f(v['total_9d'])} {_f(v['total_6d'])} {_f(v['incl_6d'])} "
                f"{_f(v['incl_9d'])} {_f(v['heading_9d'])}{ref}",
                file=out,
            )
    print("\n== per trial: 9D total / 6D total / inclination (6D), degrees ==", file=out)
    tw = max(len(r["trial"]) for r in results)
    print(f"{'trial':<{tw}}  " + "  ".join(f"{n:>{max(len(n), 17)}}" for n in names), file=out)
    for r in results:
        cells = []
        for n in names:
            s = r["scores"][n]
            c = (
                f"{s['9d'].get('total_rmse_deg', float('nan')):5.2f}/"
                f"{s['6d'].get('total_rmse_deg', float('nan')):5.2f}/"
                f"{s['6d'].get('inclination_rmse_deg', float('nan')):5.2f}"
            )
            cells.append(f"{c:>{max(len(n), 17)}}")
        print(f"{r['trial']:<{tw}}  " + "  ".join(cells), file=out)
    errors = [
        (r["trial"], n, m, r["scores"][n][m]["error"])
        for r in results
        for n in names
        for m in ("9d", "6d")
        if "error" in r["scores"][n][m]
    ]
    for trial, n, m, e in errors:
        print(f"ERROR {n} {m} on {trial}: {e}", file=out)
    if speed:
        where = f"; {cpu}" if cpu else ""
        print(f"\n== throughput, 9D, samples/s (one process; machine shared{where}) ==", file=out)
        ws = max([len(k) for k in speed] + [w])
        cov = any("batch_covariance" in s for s in speed.values())
        vqf = (speed.get("vqf") or {}).get("batch")
        head = f"{'filter':<{ws}}       run    run(t)  update loop" + ("   run+cov" if cov else "")
        if vqf:
            head += "  run/vqf  run(t)/vqf" + ("  run+cov/vqf" if cov else "")
        print(head, file=out)
        for n, s in speed.items():
            line = f"{n:<{ws}} {_rate(s.get('batch'))} {_rate(s.get('batch_t'))} {_rate(s.get('loop'))}"
            bc = s.get("batch_covariance")
            if cov:
                line += f" {_rate(bc)}"
            if vqf:
                for key, w in (("batch", 8), ("batch_t", 11)) + ((("batch_covariance", 12),) if cov else ()):
                    x = s.get(key)
                    line += f" {_f(x / vqf, w, 2)}" if x else " " * (w + 1)
            print(line, file=out)


def print_covariance_report(results, out=None):
    """The ``--covariance`` table: per trial, the fractions within the 95 % χ² bounds."""
    out = sys.stdout if out is None else out
    names = sorted({n for r in results for n in r.get("covariance", {})})
    for name in names:
        rows = [(r["trial"], r["covariance"][name]) for r in results if name in r.get("covariance", {})]
        print(
            f"\n== {name}: covariance consistency, fraction of scored samples within the 95 % bound ==",
            file=out,
        )
        print("   (target 0.85-0.99; 6D: heading offset aligned, heading variance 'unknown')", file=out)
        tw = max(len(t) for t, _ in rows)
        print(
            f"{'trial':<{tw}}  9D χ²(3) 9D tilt χ²(2)  6D χ²(3) 6D tilt χ²(2)   9D tilt rms/σ  9D head rms/σ",
            file=out,
        )
        for trial, c in rows:
            a, b = c["9d"], c["6d"]
            print(
                f"{trial:<{tw}}  {a['chi2_3']:8.3f} {a['chi2_2']:13.3f}"
                f"  {b['chi2_3']:8.3f} {b['chi2_2']:13.3f}"
                f"   {a['tilt_rms_deg']:5.2f}/{a['tilt_sigma_deg']:5.2f}   {a['heading_rms_deg']:5.2f}/"
                f"{a['heading_sigma_deg']:5.2f}",
                file=out,
            )
        cols = [(m, k) for m in ("9d", "6d") for k in ("chi2_3", "chi2_2")]
        means = [np.mean([c[m][k] for _, c in rows]) for m, k in cols]
        inside = [sum(0.85 <= c[m][k] <= 0.99 for _, c in rows) for m, k in cols]
        print(f"{'mean':<{tw}}  {means[0]:8.3f} {means[1]:13.3f}  {means[2]:8.3f} {means[3]:13.3f}", file=out)
        print(
            f"{'in 0.85-0.99':<{tw}}  {inside[0]:5d}/{len(rows)} {inside[1]:10d}/{len(rows)}  "
            f"{inside[2]:5d}/{len(rows)} {inside[3]:10d}/{len(rows)}",
            file=out,
        )


#: Short descriptions of the peers for the markdown table.
PEER_LABELS = {
    "vqf": "VQF online (`vqf`)",
    "vqf-offline": "VQF offline smoother (`vqf`, `offlineVQF`)",
    "vqf-basic": "BasicVQF (`vqf`)",
    "fusion": "Fusion (`imufusion`, gain 0.5, bias module)",
    "ahrs-madgwick": "Madgwick (`ahrs`, β 0.1)",
    "ahrs-mahony": "Mahony (`ahrs`, Kp 0.74, Ki 0.0012)",
}


def markdown(table, speed, names) -> str:
    """The all-trials table (and throughput) as markdown, for the README."""
    rows = table["all"]
    lines = [
        "| filter | 9D total | 6D total | inclination | undisturbed 9D / 6D | disturbed 9D / 6D "
        "| published 9D / 6D / incl (same package or gains) |",
        "|---|---|---|---|---|---|---|",
    ]
    for n in names:
        v = rows[n]
        label = PEER_LABELS.get(n, f"gimbalkit `{n}`" + (" (flagship)" if n == filters.DEFAULT else ""))
        if n == filters.DEFAULT:
            label = f"**{label}**"
        u, d = table.get("undisturbed", {}).get(n), table.get("disturbed", {}).get(n)
        ud = "–" if u is None else f"{u['total_9d']:.2f} / {u['total_6d']:.2f}"
        dd = "–" if d is None else f"{d['total_9d']:.2f} / {d['total_6d']:.2f}"
        pub = PUBLISHED.get(n)
        ps = "–" if pub is None else f"{pub[0]:.2f} / {pub[1]:.2f} / {pub[2]:.2f}"
        lines.append(
            f"| {label} | {v['total_9d']:.2f} | {v['total_6d']:.2f} | {v['incl_6d']:.2f} "
            f"| {ud} | {dd} | {ps} |"
        )
    if speed:
        lines += ["", "| filter | `run` samples/s | `update` loop samples/s |", "|---|---|---|"]
        for n, sp in speed.items():
            lines.append(f"| {n} | {_rate(sp.get('batch')).strip()} | {_rate(sp.get('loop')).strip()} |")
    return "\n".join(lines)


def select_trials(data: Path, spec: str | None):
    files = sorted(data.glob("*.mat"))
    if not files:
        raise SystemExit(
            f"no BROAD .mat files in {data}; get the data set from doi:10.3390/data6070072 or pass --data DIR"
        )
    if not spec:
        return files
    wanted = [s.strip() for s in spec.split(",") if s.strip()]
    chosen = [f for f in files if any(f.stem == w or f.stem.split("_")[0] == w for w in wanted)]
    missing = [w for w in wanted if not any(f.stem == w or f.stem.split("_")[0] == w for f in files)]
    if missing:
        raise SystemExit(f"no trial matching {', '.join(missing)} in {data}")
    return chosen


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--data",
        type=Path,
        default=DEFAULT_DATA,
        help=f"folder with the BROAD .mat files (default {DEFAULT_DATA})",
    )
    ap.add_argument(
        "--filters",
        help="comma-separated names (default: all available); "
        "ours: " + ", ".join(filters.names()) + "; peers: " + ", ".join(PEERS),
    )
    ap.add_argument("--trials", help="comma-separated trial numbers or names, e.g. 01,24 (default: all)")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes over trials (default 1)")
    ap.add_argument(
        "--json",
        type=Path,
        help=f"output JSON (default {DEFAULT_JSON}, or broad-distorted.json "
        "/ broad-calibrated.json beside it with --distort-mag / --calibrate-from)",
    )
    ap.add_argument("--plots", type=Path, help="write one error-over-time plot per trial here")
    ap.add_argument(
        "--backend",
        choices=backend.BACKENDS,
        help="run our filters on this backend (default: $GIMBALKIT_BACKEND or auto)",
    )
    ap.add_argument(
        "--markdown", action="store_true", help="also print the all-trials and throughput tables as markdown"
    )
    ap.add_argument(
        "--from-json",
        type=Path,
        metavar="JSON",
        help="print the report of an earlier run from its JSON instead of running",
    )
    ap.add_argument(
        "--distort-mag",
        type=int,
        metavar="SEED",
        help="distort every magnetometer with a simulated board's hard/soft iron",
    )
    ap.add_argument(
        "--calibrate-from",
        metavar="TRIAL",
        help="with --distort-mag: one board for all trials, calibrated on this trial alone",
    )
    ap.add_argument(
        "--online-calibration",
        action="store_true",
        help="report the flagship's online magnetometer calibration: robust-online (the "
        "flagship with mag_online=True) beside robust, the rotation-rich trials' means, and "
        "per trial when it converged (with --distort-mag SEED: an uncalibrated board)",
    )
    ap.add_argument(
        "--timing",
        action="store_true",
        help="also score every trial with 30 %% of samples dropped, 10 %% of rows duplicated "
        "(dt = 0) and a 10 s clock jump (our filters given t, peers 1/rate)",
    )
    ap.add_argument(
        "--covariance",
        action="store_true",
        help="also check each covariance's consistency (χ² fractions per trial) and time run with it",
    )
    ap.add_argument(
        "--throughput-samples",
        type=int,
        default=20000,
        help="samples of the first trial used for the speed columns; 0 skips (default 20000)",
    )
    ap.add_argument(
        "--throughput-repeats",
        type=int,
        default=5,
        help="each speed figure is the best of this many runs (default 5)",
    )
    args = ap.parse_args(argv)
    if args.json is None:
        stem = (
            "broad-online"
            if args.online_calibration
            else "broad-calibrated"
            if args.calibrate_from
            else "broad-distorted"
            if args.distort_mag is not None
            else "broad-timing"
            if args.timing
            else "broad-covariance"
            if args.covariance
            else "broad"
        )
        args.json = DEFAULT_JSON.with_name(stem + ".json")

    if args.from_json:
        doc = json.loads(args.from_json.read_text())
        print_report(
            doc["groups"],
            doc["trials"],
            doc["filters"],
            doc["throughput_samples_per_s"],
            cpu=doc.get("machine", {}).get("cpu"),
        )
        if args.markdown:
            print("\n" + markdown(doc["groups"], doc["throughput_samples_per_s"], doc["filters"]))
        return 0
    if args.backend:
        backend.use(args.backend)
        os.environ[backend.ENV] = args.backend  # the spawned workers read it at import
    names = [s.strip() for s in args.filters.split(",") if s.strip()] if args.filters else available_filters()
    if args.online_calibration:
        if "robust" not in names:
            names.insert(0, "robust")
        if "robust-online" not in names:
            names.insert(names.index("robust") + 1, "robust-online")
    for n in names:
        r = runner(n)
        if isinstance(r, Peer) and not r.available():
            raise SystemExit(f"peer {n!r} needs the {r.package!r} package (pip install '.[bench]')")
    files = select_trials(args.data, args.trials)
    distort = None
    calibration_report = None
    if args.calibrate_from and args.distort_mag is None:
        raise SystemExit("--calibrate-from needs --distort-mag SEED")
    if args.distort_mag is not None:
        cal = None
        if args.calibrate_from:
            from gimbalkit.calibration import fit_magnetometer

            (src,) = select_trials(args.data, args.calibrate_from)
            rec = read_broad(src)
            raw = board_for(rec.name, args.distort_mag, True).distort(rec.mag)
            fit = fit_magnetometer(raw, gyr=rec.gyr, acc=rec.acc, rate=rec.rate)
            cal = (fit.hard_iron.tolist(), fit.soft_iron.tolist())
            calibration_report = {
                "trial": rec.name,
                "coverage": fit.coverage,
                "residual_pct": fit.residual_pct,
                "outliers": fit.outliers,
                "field_uT": fit.field_uT,
                "hard_iron_uT": fit.hard_iron.tolist(),
                "soft_iron": fit.soft_iron.tolist(),
            }
            print(
                f"calibrated once on {rec.name}: coverage {fit.coverage:.2f}, residual "
                f"{fit.residual_pct:.2f} %, {fit.outliers} outliers",
                file=sys.stderr,
            )
        distort = (args.distort_mag, cal)
    tasks = [
        (
            str(f),
            names,
            str(args.plots) if args.plots else None,
            distort,
            args.timing,
            args.covariance,
            args.online_calibration,
        )
        for f in files
    ]
    print(
        f"BROAD: {len(files)} trials from {args.data}; filters: {', '.join(names)}; "
        f"jobs {args.jobs}; our filters on the {backend.name()} backend",
        file=sys.stderr,
    )
    t0 = time.perf_counter()
    results = []
    if args.jobs > 1:
        with multiprocessing.get_context("spawn").Pool(min(args.jobs, len(tasks))) as pool:
            for r in pool.imap(run_trial, tasks):
                print(f"  {r['trial']}  ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
                results.append(r)
    else:
        for task in tasks:
            r = run_trial(task)
            print(f"  {r['trial']}  ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
            results.append(r)
    table = group_means(results, names, rotation_rich=args.online_calibration)
    speed = {}
    if args.throughput_samples > 0:
        speed = throughput(
            names, read_broad(files[0]), args.throughput_samples, args.covariance, args.throughput_repeats
        )
    print_report(table, results, names, speed, cpu=machine.cpu())
    if args.covariance:
        print_covariance_report(results)
    if args.online_calibration:
        print_online_report(results, names)
    timing = None
    if args.timing:
        timing = timing_table(results, names)
        print_timing_report(timing, names)
    if args.markdown:
        print("\n" + markdown(table, speed, names))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    doc = {
        "dataset": "BROAD (Laidig et al., Data 6(7), 2021, doi:10.3390/data6070072), CC BY 4.0",
        "data": str(args.data),
        "filters": names,
        "groups": table,
        "trials": results,
        "throughput_samples_per_s": speed,
        "throughput_samples": args.throughput_samples,
        "backend": backend.name(),
        "machine": machine.describe(),
        "published": {
            k: dict(zip(("total_9d", "total_6d", "inclination"), v))
            for k, v in PUBLISHED.items()
            if k in names
        },
        "seconds": time.perf_counter() - t0,
        "cpu_count": os.cpu_count(),
        "distort_mag": args.distort_mag,
        "calibrate_from": calibration_report,
        "online_calibration": args.online_calibration,
        "timing": timing,
    }
    args.json.write_text(json.dumps(doc, indent=1))
    print(f"\nwrote {args.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
