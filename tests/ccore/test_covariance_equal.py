"""The flagship's compiled error covariance (csrc/gk_covariance.c) equals its Python
reference (gimbalkit/filters/_covariance.py): run(..., with_covariance=True) on the BROAD
excerpt, 9D and 6D, with and without timing faults, and the update loop. The bar is
relative to the covariance's size (1e-9), as the orientations' is (test_filters_equal)."""

from __future__ import annotations

import numpy as np
import pytest

from gimbalkit.filters._covariance import CovarianceParams

from .test_filters_timing_equal import faults

TOL = 1e-9


def assert_cov_close(a, b, what):
    assert a.shape == b.shape, what
    err = float(np.max(np.abs(a - b) / np.max(np.abs(a), axis=(-2, -1), keepdims=True)))
    assert err <= TOL, f"{what}: max relative |C - Python| = {err:.3g} > {TOL}"


@pytest.mark.parametrize("mode", ["9d", "6d"])
@pytest.mark.parametrize("timing", ["nominal", "faults"])
def test_run_with_covariance_equals_reference(mode, timing, excerpt_rec, reference_class, twin_class):
    rec = excerpt_rec
    idx, t = faults(len(rec), rec.rate, seed=4) if timing == "faults" else (np.arange(len(rec)), None)
    mag = rec.mag[idx] if mode == "9d" else None
    ref, c = reference_class("robust")(rec.rate), twin_class("robust")(rec.rate)
    q_ref, p_ref = ref.run(rec.gyr[idx], rec.acc[idx], mag, t=t, with_covariance=True)
    q_c, p_c = c.run(rec.gyr[idx], rec.acc[idx], mag, t=t, with_covariance=True)
    assert float(np.max(np.abs(q_ref - q_c))) <= TOL
    assert_cov_close(p_ref, p_c, f"{mode}, {timing}")
    np.testing.assert_allclose(c.covariance, p_c[-1], rtol=0.0, atol=0.0)
    # The orientations are those of a run without the covariance (the deferred path).
    q_plain = twin_class("robust")(rec.rate).run(rec.gyr[idx], rec.acc[idx], mag, t=t)
    np.testing.assert_array_equal(q_plain, q_c)


def test_update_loop_and_params_equal_reference(excerpt_rec, reference_class, twin_class):
    rec = excerpt_rec
    model = CovarianceParams(bias_scale=0.5, mag_heading_sigma=0.05, tilt_sigma_floor=0.01)
    ref = reference_class("robust")(rec.rate, covariance=model)
    c = twin_class("robust")(rec.rate, covariance=model)
    dts = np.random.default_rng(5).uniform(0.0, 2.5 / rec.rate, 800)
    for i in range(800):
        ref.update(rec.gyr[i], rec.acc[i], rec.mag[i], dt=float(dts[i]))
        c.update(rec.gyr[i], rec.acc[i], rec.mag[i], dt=float(dts[i]))
    assert_cov_close(ref.covariance[None], c.covariance[None], "update loop")
    c.reset()
    ref.reset()
    np.testing.assert_array_equal(ref.covariance, c.covariance)


def test_classic_twins_refuse(twin_class):
    from gimbalkit.errors import ConfigError

    for name in ("madgwick", "mahony", "complementary"):
        with pytest.raises(ConfigError, match="no orientation covariance"):
            twin_class(name)(100.0).run(
                np.zeros((2, 3)), np.tile([0.0, 0.0, 9.8], (2, 1)), with_covariance=True
            )
