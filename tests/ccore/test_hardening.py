"""The compiled core's entry points refuse what they cannot honour, and every public
function gives the same answer for any byte order or stride (issue 20, item 6)."""

from __future__ import annotations

import numpy as np
import pytest

NAMES = ("madgwick", "mahony", "complementary", "robust")


def readonly(shape):
    return np.frombuffer(bytes(8 * int(np.prod(shape))), dtype=np.float64).reshape(shape)


def test_kernels_refuse_read_only_outputs_and_leave_them_untouched(core):
    q = np.tile([1.0, 0.0, 0.0, 0.0], (4, 1))
    v = np.ones((4, 3))
    cases = [
        ("multiply", (q, q), (4, 4)),
        ("rotate", (q, v), (4, 3)),
        ("to_matrix", (q,), (4, 9)),
        ("from_matrix", (np.tile(np.eye(3).ravel(), (4, 1)),), (4, 4)),
    ]
    for name, ins, shape in cases:
        out = readonly(shape)
        with pytest.raises(ValueError, match="out is read-only"):
            getattr(core, name)(*ins, out)
        assert not out.any()
    out = readonly((4, 4))
    with pytest.raises(ValueError, match="out is read-only"):
        core.slerp(q, q, np.full((4, 1), 0.5), 1e-6, out)
    with pytest.raises(ValueError, match="out is read-only"):
        core.from_euler((2, 1, 0), True, np.zeros((4, 3)), 1.0, out)
    with pytest.raises(ValueError, match="out is read-only"):
        core.to_euler((2, 1, 0), True, q, 1.0, 1e-7, readonly((4, 3)))
    assert not out.any()


def test_filter_run_refuses_a_read_only_output(core, twin_class):
    f = twin_class("madgwick")(100.0)
    out = readonly((3, 4))
    with pytest.raises(ValueError, match="out is read-only"):
        f._run(np.zeros((3, 3)), np.tile([0.0, 0.0, 9.81], (3, 1)), None, out)
    assert not out.any()


def test_kernels_refuse_swapped_byte_order(core):
    q = np.tile([1.0, 0.0, 0.0, 0.0], (2, 1))
    with pytest.raises(TypeError, match="native-byte-order"):
        core.multiply(q.astype(">f8"), q, np.empty((2, 4)))


@pytest.mark.parametrize("order", [">f8", "<f8"])
def test_public_quat_functions_agree_across_byte_orders(order):
    from gimbalkit import quat

    rng = np.random.default_rng(0)
    p = quat.normalize(rng.normal(size=(50, 4)))
    q = quat.normalize(rng.normal(size=(50, 4)))
    v = rng.normal(size=(50, 3))
    pf, qf, vf = p.astype(order), q.astype(order), v.astype(order)
    assert np.array_equal(quat.multiply(pf, qf), quat.multiply(p, q))
    assert np.array_equal(quat.rotate(qf, vf), quat.rotate(q, v))
    assert np.array_equal(quat.slerp(pf, qf, 0.3), quat.slerp(p, q, 0.3))
    assert np.array_equal(quat.to_matrix(qf), quat.to_matrix(q))
    m = quat.to_matrix(q)
    assert np.array_equal(quat.from_matrix(m.astype(order)), quat.from_matrix(m))
    e = quat.to_euler(q, "ZYX")
    assert np.array_equal(quat.to_euler(qf, "ZYX"), e)
    assert np.array_equal(quat.from_euler("ZYX", e.astype(order)), quat.from_euler("ZYX", e))


@pytest.mark.parametrize("name", NAMES)
def test_filters_agree_across_byte_orders_and_strides(name, twin_class, reference_class):
    """A big-endian recording (np.frombuffer of a foreign file) or a strided view gives the
    same orientations, per sample and per batch, on the core and the reference."""
    rng = np.random.default_rng(1)
    n = 300
    gyr = rng.normal(scale=0.3, size=(n, 3))
    acc = np.array([0.0, 0.0, 9.81]) + rng.normal(scale=0.2, size=(n, 3))
    mag = np.array([0.0, 20.0, -40.0]) + rng.normal(scale=0.5, size=(n, 3))
    for cls in (twin_class(name), reference_class(name)):
        ref = cls(100.0).run(gyr, acc, mag)
        be = cls(100.0).run(gyr.astype(">f8"), acc.astype(">f8"), mag.astype(">f8"))
        assert np.array_equal(be, ref)
        wide = np.empty((n, 6))
        wide[:, ::2] = gyr
        assert np.array_equal(cls(100.0).run(wide[:, ::2], acc, mag), ref)
        f = cls(100.0)
        g_be, a_be, m_be = gyr.astype(">f8"), acc.astype(">f8"), mag.astype(">f8")
        per_sample = np.array([f.update(g_be[i], a_be[i], m_be[i]) for i in range(n)])
        assert np.allclose(per_sample, ref, atol=1e-12), f"{cls.__name__} update on '>f8' rows"
