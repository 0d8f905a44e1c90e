"""scipy's Rotation as the oracle for matrices, Euler angles and slerp.

scipy stores quaternions scalar-last ``[x, y, z, w]``; the helpers below reorder, so the
test does not depend on the ``scalar_first`` keyword (scipy >= 1.14 only).
"""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest

from gimbalkit import quat

#: The 12 axis sequences, lowercase (extrinsic); .upper() gives the intrinsic ones.
SEQUENCES = ["".join(p) for p in itertools.product("xyz", repeat=3) if p[0] != p[1] != p[2]]

Rotation = pytest.importorskip("scipy.spatial.transform").Rotation
Slerp = pytest.importorskip("scipy.spatial.transform").Slerp

from gimbalkit import backend  # noqa: E402


@pytest.fixture(autouse=True, params=["python", "c"])
def quat_backend(request):
    """The oracle checks both the Python reference and, when built, the compiled core."""
    if request.param == "c" and not backend.available():
        pytest.skip("compiled core gimbalkit._ccore not built")
    with backend.using(request.param) as name:
        yield name


def to_scipy(q):
    return Rotation.from_quat(np.asarray(q)[..., [1, 2, 3, 0]])


def from_scipy(r):
    return r.as_quat()[..., [3, 0, 1, 2]]


def rot_err(p, q):
    """Largest rotation angle between two stacks of rotations, rad."""
    return float(np.max(quat.angle_between(p, q)))


def test_to_matrix_matches_scipy(unit_quats):
    np.testing.assert_allclose(quat.to_matrix(unit_quats), to_scipy(unit_quats).as_matrix(), atol=1e-15)


def test_from_matrix_matches_scipy(unit_quats):
    m = to_scipy(unit_quats).as_matrix()
    assert rot_err(quat.from_matrix(m), from_scipy(Rotation.from_matrix(m))) < 1e-14


def test_from_matrix_tolerates_non_orthogonal_input(unit_quats, rng):
    # 1e-6 of noise (far above rounding): the result stays a unit quaternion within the
    # noise level of the true rotation, as scipy's orthogonalising fit does.
    m = quat.to_matrix(unit_quats) + 1e-6 * rng.normal(size=(len(unit_quats), 3, 3))
    q = quat.from_matrix(m)
    np.testing.assert_allclose(quat.norm(q), 1.0, rtol=1e-15)
    assert rot_err(q, unit_quats) < 1e-5
    assert rot_err(q, from_scipy(Rotation.from_matrix(m))) < 1e-5


def test_from_matrix_each_shepperd_branch(unit_quats):
    # Half turns about x, y, z and the identity select each of the four pivots.
    for q in ([1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [0.0, 1, 1, 0]):
        q = quat.normalize(q)
        back = quat.from_matrix(quat.to_matrix(q))
        assert rot_err(back, q) < 1e-15


def test_rotate_matches_scipy(unit_quats, rng):
    v = rng.normal(size=(len(unit_quats), 3))
    np.testing.assert_allclose(quat.rotate(unit_quats, v), to_scipy(unit_quats).apply(v), atol=1e-14)


def test_multiply_matches_scipy_composition(unit_quats):
    p, q = unit_quats[:250], unit_quats[250:]
    assert rot_err(quat.multiply(p, q), from_scipy(to_scipy(p) * to_scipy(q))) < 1e-14


def test_rotvec_matches_scipy(unit_quats):
    np.testing.assert_allclose(
        quat.from_rotvec(to_scipy(unit_quats).as_rotvec()) * np.sign(unit_quats[:, :1]),
        unit_quats,
        atol=1e-14,
    )
    np.testing.assert_allclose(quat.to_rotvec(unit_quats), to_scipy(unit_quats).as_rotvec(), atol=1e-14)


@pytest.mark.parametrize("seq", SEQUENCES + [s.upper() for s in SEQUENCES])
def test_euler_matches_scipy(seq, rng):
    angles = rng.uniform(-np.pi, np.pi, size=(300, 3))
    if seq[0].lower() == seq[2].lower():
        angles[:, 1] = rng.uniform(0.0, np.pi, size=300)
    else:
        angles[:, 1] = rng.uniform(-np.pi / 2, np.pi / 2, size=300)
    ref = Rotation.from_euler(seq, angles)
    q = quat.from_euler(seq, angles)
    assert rot_err(q, from_scipy(ref)) < 1e-14
    # Away from lock the angles are unique: compare them directly.
    np.testing.assert_allclose(quat.to_euler(q, seq), ref.as_euler(seq), atol=1e-12)
    np.testing.assert_allclose(
        quat.to_euler(q, seq, degrees=True), ref.as_euler(seq, degrees=True), atol=1e-10
    )
    np.testing.assert_allclose(quat.from_euler(seq, np.rad2deg(angles), degrees=True), q, atol=1e-15)


@pytest.mark.parametrize("seq", SEQUENCES + [s.upper() for s in SEQUENCES])
@pytest.mark.parametrize("offset", [0.0, 1e-9, -1e-9, 1e-6, -1e-6])
def test_euler_at_and_near_gimbal_lock_matches_scipy_rotation(seq, offset, rng):
    proper = seq[0].lower() == seq[2].lower()
    angles = rng.uniform(-np.pi, np.pi, size=(50, 3))
    # Tait–Bryan singular at ±π/2, proper Euler at 0 and π; offsets step off them.
    locks = np.array([0.0, np.pi]) if proper else np.array([-np.pi / 2, np.pi / 2])
    angles[:, 1] = locks[np.arange(50) % 2] + offset * np.where(np.arange(50) % 2, -1, 1)
    if proper:
        angles[:, 1] = np.abs(angles[:, 1]) if offset >= 0 else angles[:, 1]
    ref = Rotation.from_euler(seq, angles)
    q = from_scipy(ref)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ours = quat.to_euler(q, seq)
    locked = abs(offset) <= quat.GIMBAL_LOCK_TOLERANCE
    lock_warnings = [w for w in caught if issubclass(w.category, quat.GimbalLockWarning)]
    assert bool(lock_warnings) == locked
    if locked:
        np.testing.assert_array_equal(ours[:, 2], 0.0)
    # Compare rotations, not angles: both triples must rebuild the same rotation — to
    # rounding, or, inside the lock band where the third angle is forced to 0 (ours and
    # scipy's alike), within twice the distance from the lock.
    bound = 2.0 * abs(offset) + 1e-12 if locked else 1e-12
    assert rot_err(quat.from_euler(seq, ours), q) < bound
    assert rot_err(from_scipy(Rotation.from_euler(seq, ours)), q) < bound
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy warns about its own gimbal lock
        theirs = ref.as_euler(seq)
    assert rot_err(quat.from_euler(seq, theirs), q) < bound
    # The middle angle is well defined even at lock.
    np.testing.assert_allclose(ours[:, 1], theirs[:, 1], atol=1e-12)


def test_slerp_matches_scipy(unit_quats):
    t = np.linspace(0.0, 1.0, 11)
    for a, b in zip(unit_quats[:40], unit_quats[40:80]):
        ref = Slerp([0.0, 1.0], to_scipy(np.stack([a, b])))(t)
        assert rot_err(quat.slerp(a, b, t), from_scipy(ref)) < 1e-13
