"""Slerp trajectory bounds, pointing targets and the control modes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from gimbalkit import quat
from gimbalkit.control.kinematics import JointRange, RigModel, vector_angle
from gimbalkit.control.modes import LookAt, Manual, PointingController, Stabilise
from gimbalkit.control.targets import (
    az_el_from_direction,
    direction_from_az_el,
    forward_of,
    heading_of,
    level_orientation,
    swing_to,
)
from gimbalkit.control.trajectory import SlerpTrajectory, rotation_angle

D = math.radians
quats = (
    st.tuples(*[st.floats(-1, 1)] * 4)
    .filter(lambda q: sum(c * c for c in q) > 0.05)
    .map(lambda q: tuple(np.array(q) / np.linalg.norm(q)))
)
dirs = st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: sum(c * c for c in v) > 0.05)


@settings(max_examples=100, deadline=None)
@given(
    q0=quats,
    q1=quats,
    rate=st.floats(0.2, 6.0),
    acc=st.floats(0.5, 40.0),
    dt=st.sampled_from([0.001, 0.005, 0.02]),
)
def test_slerp_respects_rate_and_acceleration_and_arrives(q0, q1, rate, acc, dt):
    tr = SlerpTrajectory(rate, acc)
    tr.reset(q0)
    prev_q, prev_v = tr.q, 0.0
    for _ in range(int((math.pi / rate + rate / acc + 2.0) / dt)):
        q = tr.step(q1, dt)
        step = rotation_angle(prev_q, q)
        v = step / dt
        assert v <= rate * (1 + 1e-9) + 1e-9
        # Speed changes by at most acc*dt, except the final stop on the target.
        if rotation_angle(q, q1) > 1e-9:
            assert abs(v - prev_v) <= acc * dt * (1 + 1e-6) + 1e-9
        prev_q, prev_v = q, v
        if rotation_angle(q, q1) < 1e-12:
            break
    assert rotation_angle(tr.q, q1) < 1e-9


def test_slerp_cruises_at_constant_speed_along_one_arc():
    tr = SlerpTrajectory(D(90), D(900))
    q0 = (1.0, 0.0, 0.0, 0.0)
    q1 = tuple(quat.from_axis_angle([0, 0, 1], D(170)))
    tr.reset(q0)
    qs = [tr.step(q1, 0.01) for _ in range(150)]
    speeds = [rotation_angle(a, b) / 0.01 for a, b in zip(qs, qs[1:])]
    cruise = [s for s in speeds[20:150] if abs(s - D(90)) < 1e-9]
    assert len(cruise) > 100  # long stretch at exactly the bound
    # Every intermediate lies on the great arc: a rotation about z only.
    for q in qs:
        assert abs(q[1]) < 1e-12 and abs(q[2]) < 1e-12


@settings(max_examples=200, deadline=None)
@given(q=quats, d=dirs)
# Nearly opposite forward axes (1.2e-7 rad from antiparallel): the half-way formula's
# 1 + cos θ cancels there, hypothesis found this one.
@example(q=(0.0, 1.0, 1.192092896e-07, 0.0), d=(-1.0, 0.0, 0.0))
def test_swing_to_points_the_x_axis_by_the_shortest_arc(q, d):
    s = swing_to(q, d)
    u = tuple(np.array(d) / np.linalg.norm(d))
    assert vector_angle(forward_of(s), u) < 1e-7
    # Shortest arc: the rotation angle equals the angle the forward axis moves.
    assert rotation_angle(q, s) == pytest.approx(vector_angle(forward_of(q), u), abs=1e-6)


@settings(max_examples=200, deadline=None)
@given(d=dirs)
def test_level_orientation_is_level(d):
    q = level_orientation(d)
    u = np.array(d) / np.linalg.norm(d)
    assert np.allclose(forward_of(q), u, atol=1e-6)  # 1e-6: the "vertical" threshold
    left = quat.rotate(np.array(q), np.array([0, 1.0, 0]))
    assert abs(left[2]) < 1e-9  # no roll: the left axis stays horizontal


def test_az_el_and_heading():
    d = direction_from_az_el(D(30), D(20))
    assert az_el_from_direction(d) == pytest.approx((D(30), D(20)))
    assert heading_of(tuple(quat.from_euler("ZYX", [D(50), D(10), D(-5)]))) == pytest.approx(D(50))
    with pytest.raises(ValueError):
        heading_of(tuple(quat.from_euler("ZYX", [0, D(-90), 0])))


def test_stabilise_lock_and_follow():
    lock = Stabilise(elevation=D(10))
    q = lambda yaw: tuple(quat.from_axis_angle([0, 0, 1], yaw))  # noqa: E731
    d0 = lock.target(0.0, q(D(40)))
    assert az_el_from_direction(d0) == pytest.approx((D(40), D(10)))
    assert lock.target(5.0, q(D(90))) == pytest.approx(d0)  # heading-locked
    follow = Stabilise(heading="follow", smoothing=1.0)
    follow.target(0.0, q(0.0))
    az = [az_el_from_direction(follow.target(t, q(D(60))))[0] for t in (1.0, 2.0, 10.0)]
    # First-order low pass: 1 - e^-1 of the step after one time constant.
    assert az[0] == pytest.approx(D(60) * (1 - math.exp(-1)), rel=1e-9)
    assert az[2] == pytest.approx(D(60), abs=1e-3)
    # Across ±180° it follows the short way round.
    f2 = Stabilise(heading="follow", smoothing=1.0)
    f2.target(0.0, q(D(170)))
    a = az_el_from_direction(f2.target(10.0, q(D(-170))))[0]
    assert abs(math.remainder(a - D(-170), 2 * math.pi)) < 1e-3
    with pytest.raises(ValueError, match="heading"):
        Stabilise(heading="spin")


def test_look_at_and_manual():
    la = LookAt(point=(10, 10, 0), position=(0, 0, 0))
    assert la.target(0, (1, 0, 0, 0)) == pytest.approx((2**-0.5, 2**-0.5, 0))
    with pytest.raises(ValueError):
        LookAt(point=(1, 1, 1), position=(1, 1, 1))
    m = Manual(frame="world")
    m.target(0.0, (1, 0, 0, 0))
    m.set_rate((0, 0, D(10)))
    d = m.target(3.0, (1, 0, 0, 0))
    assert az_el_from_direction(d) == pytest.approx((D(30), 0.0), abs=1e-9)
    mc = Manual(frame="camera")
    mc.target(0.0, (1, 0, 0, 0))
    mc.set_rate((0, -D(10), 0))  # about the camera's -y (right) axis: nose up
    assert az_el_from_direction(mc.target(2.0, (1, 0, 0, 0)))[1] == pytest.approx(D(20))


@settings(max_examples=50, deadline=None)
@given(yaw=st.floats(-3, 3), pitch=st.floats(-0.3, 0.3), roll=st.floats(-0.3, 0.3))
def test_controller_points_at_the_world_target_for_any_base_pose(yaw, pitch, roll):
    rig = RigModel(pan_range=JointRange(D(-350), D(350)), tilt_range=JointRange(D(-90), D(90)))
    target = direction_from_az_el(D(25), D(5))
    ctl = PointingController(rig, LookAt(direction=target), SlerpTrajectory(10.0, 100.0))
    q_wb = tuple(quat.from_euler("ZYX", [yaw, pitch, roll]))
    out = ctl.step(0.0, 0.005, q_wb)  # the first step jumps to the target
    got = rig.forward_in_world(q_wb, out.pan, out.tilt)
    assert vector_angle(got, target) < 1e-9
