"""Pan-tilt kinematics: round trips, singularity, unwrapping, clamping, limits (hypothesis)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from gimbalkit import quat
from gimbalkit.control.kinematics import IKResult, JointRange, RigModel, ServoMap, vector_angle

D = math.radians
angles = st.floats(-math.pi, math.pi, allow_nan=False)
unit = st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(
    lambda v: 0.1 < math.sqrt(sum(c * c for c in v))
)

WIDE = RigModel(pan_range=JointRange(D(-270), D(270)), tilt_range=JointRange(D(-100), D(190)))


def test_forward_matches_quaternion_chain():
    rig = RigModel(camera_forward=(math.cos(D(15)), 0.0, math.sin(D(15))))
    q_bc = rig.camera_in_base(D(30), D(20))
    f = quat.rotate(np.array(q_bc), np.array(rig.camera_forward))
    assert np.allclose(f, rig.forward_in_base(D(30), D(20)))
    # Zero joints: the link's x axis; positive tilt raises, positive pan turns left.
    assert np.allclose(RigModel().forward_in_base(0, 0), (1, 0, 0))
    assert RigModel().forward_in_base(0, D(10))[2] > 0
    assert RigModel().forward_in_base(D(10), 0)[1] > 0


@settings(max_examples=300, deadline=None)
@given(
    pan=st.floats(D(-170), D(170)),
    tilt=st.floats(D(-85), D(85)),
    dp=st.floats(-0.05, 0.05),
    dt=st.floats(-0.05, 0.05),
)
def test_round_trip_joints(pan, tilt, dp, dt):
    rig = RigModel(pan_range=JointRange(D(-175), D(175)), tilt_range=JointRange(D(-89), D(89)))
    assume(abs(abs(tilt) - math.pi / 2) > rig.singular + 0.01)
    ik = rig.inverse(rig.forward_in_base(pan, tilt), current=(pan + dp, tilt + dt))
    assert not ik.clamped and not ik.singular
    assert ik.pan == pytest.approx(pan, abs=1e-9)
    assert ik.tilt == pytest.approx(tilt, abs=1e-9)


@settings(max_examples=300, deadline=None)
@given(d=unit, cur_p=st.floats(D(-270), D(270)), cur_t=st.floats(D(-100), D(190)))
def test_every_direction_reached_exactly_with_wide_limits(d, cur_p, cur_t):
    ik = WIDE.inverse(d, current=(cur_p, cur_t))
    n = math.sqrt(sum(c * c for c in d))
    u = tuple(c / n for c in d)
    got = WIDE.forward_in_base(ik.pan, ik.tilt)
    if ik.singular:
        # Pan held: the error is bounded by the hold cone.
        assert vector_angle(u, got) <= WIDE.singular + 1e-9
    else:
        assert vector_angle(u, got) < 1e-9
        assert not ik.clamped


rig_limits = st.tuples(st.floats(-4.5, 4.0), st.floats(0.2, 5.0), st.floats(-3.0, 2.5), st.floats(0.2, 3.0))


@settings(max_examples=400, deadline=None)
@given(
    lims=rig_limits,
    d=unit,
    cur=st.tuples(st.floats(-6, 6), st.floats(-4, 4)),
    off=st.floats(-1, 1),
    sign=st.sampled_from([1, -1]),
)
def test_limits_never_exceeded(lims, d, cur, off, sign):
    plo, pspan, tlo, tspan = lims
    rig = RigModel(
        pan_range=JointRange(plo, plo + pspan),
        tilt_range=JointRange(tlo, tlo + tspan),
        pan_servo=ServoMap(sign, off),
        tilt_servo=ServoMap(-sign, -off),
    )
    ik = rig.inverse(d, current=cur)
    assert rig.pan_range.lower - 1e-12 <= ik.pan <= rig.pan_range.upper + 1e-12
    assert rig.tilt_range.lower - 1e-12 <= ik.tilt <= rig.tilt_range.upper + 1e-12
    sp, stl = rig.to_servo(ik.pan, ik.tilt)
    lo, hi = rig.pan_servo.servo_range(rig.pan_range)
    assert lo - 1e-9 <= sp <= hi + 1e-9
    # The reported error is the true angle between target and achieved pointing.
    n = math.sqrt(sum(c * c for c in d))
    u = tuple(c / n for c in d)
    assert ik.error == pytest.approx(vector_angle(u, rig.forward_in_base(ik.pan, ik.tilt)), abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(lims=rig_limits, d=unit)
def test_clamp_is_the_nearest_reachable_pointing(lims, d):
    plo, pspan, tlo, tspan = lims
    rig = RigModel(pan_range=JointRange(plo, plo + pspan), tilt_range=JointRange(tlo, tlo + tspan))
    ik = rig.inverse(d, current=(rig.pan_range.clamp(0.0), rig.tilt_range.clamp(0.0)))
    assume(not ik.singular)
    n = math.sqrt(sum(c * c for c in d))
    u = np.array(d) / n
    # Brute force over the joint rectangle.
    P, T = np.meshgrid(
        np.linspace(rig.pan_range.lower, rig.pan_range.upper, 241),
        np.linspace(rig.tilt_range.lower, rig.tilt_range.upper, 241),
    )
    f = np.stack([np.cos(T) * np.cos(P), np.cos(T) * np.sin(P), np.sin(T)], axis=-1)
    best = np.arccos(np.clip(f @ u, -1, 1)).min()
    assert ik.error <= best + 1e-9
    assert ik.clamped == (ik.error > 1e-9)


def test_singularity_holds_pan_and_follows_the_meridian():
    rig = RigModel(tilt_range=JointRange(D(-30), D(150)))
    near = (math.sin(D(1)) * math.cos(D(70)), math.sin(D(1)) * math.sin(D(70)), math.cos(D(1)))
    ik = rig.inverse(near, current=(D(-40), D(85)))
    assert ik.singular and ik.pan == pytest.approx(D(-40))
    assert ik.error <= D(1) + 1e-9
    # Straight up: tilt 90°, pan unchanged.
    ik = rig.inverse((0, 0, 1), current=(D(12), D(80)))
    assert ik.singular and ik.pan == pytest.approx(D(12)) and ik.tilt == pytest.approx(D(90))
    # Going over the top keeps pan: past the zenith the tilt exceeds 90°.
    over = (-math.sin(D(10)) * math.cos(D(12)), -math.sin(D(10)) * math.sin(D(12)), math.cos(D(10)))
    ik = rig.inverse(over, current=(D(12), D(92)))
    assert ik.pan == pytest.approx(D(12), abs=1e-9) and ik.tilt == pytest.approx(D(100), abs=1e-9)


def test_pan_unwraps_across_the_wrap_around():
    rig = RigModel(pan_range=JointRange(D(-270), D(270)))
    d = RigModel().forward_in_base(D(-179), 0.0)  # azimuth -179° = +181°
    ik = rig.inverse(d, current=(D(179), 0.0))
    assert ik.pan == pytest.approx(D(181))
    # With a one-turn pan whose wrap-around is mid-travel (servo centre pointing back).
    back = RigModel(pan_range=JointRange(D(5), D(355)), pan_servo=ServoMap(1, -math.pi))
    ik = back.inverse(d, current=(D(179), 0.0))
    assert ik.pan == pytest.approx(D(181))
    assert back.to_servo(ik.pan, 0.0)[0] == pytest.approx(D(1))
    # Limits ±180 and the nearest equivalent outside: the far side is the only choice.
    ik = RigModel(pan_range=JointRange(D(-180), D(180))).inverse(d, current=(D(179), 0.0))
    assert ik.pan == pytest.approx(D(-179))


def test_unreachable_target_is_clamped_and_reported():
    rig = RigModel(tilt_range=JointRange(D(-20), D(60)))
    ik = rig.inverse((1, 0, -1), current=(0, 0))  # 45° down
    assert ik.clamped and ik.tilt == pytest.approx(D(-20))
    assert ik.error == pytest.approx(D(25))


def test_servo_map_and_mount():
    m = ServoMap(-1, 0.3)
    assert m.to_joint(m.to_servo(0.7)) == pytest.approx(0.7)
    assert m.servo_range(JointRange(-1, 1)) == pytest.approx((-0.7, 1.3))
    with pytest.raises(ValueError):
        ServoMap(2, 0.0)
    mount = quat.from_axis_angle([0, 0, 1], D(90))
    rig = RigModel(mount=mount)
    q_ws = quat.multiply(quat.from_axis_angle([0, 0, 1], D(30)), mount)
    q_wb = rig.base_in_world(tuple(q_ws))
    assert quat.angle_between(np.array(q_wb), quat.from_axis_angle([0, 0, 1], D(30))) < 1e-12
    with pytest.raises(ValueError, match="perpendicular"):
        RigModel(camera_forward=(1, 1, 0))


def test_world_pointing_and_orientation_inverse():
    rig = WIDE
    q_wb = tuple(quat.from_euler("ZYX", [D(40), D(-10), D(8)]))
    target = (0.3, 0.9, 0.2)
    ik = rig.point_in_world(q_wb, target, (0, 0))
    got = rig.forward_in_world(q_wb, ik.pan, ik.tilt)
    assert vector_angle(got, tuple(np.array(target) / np.linalg.norm(target))) < 1e-9
    ik2 = rig.inverse_orientation(rig.camera_in_base(ik.pan, ik.tilt), (ik.pan, ik.tilt))
    assert (ik2.pan, ik2.tilt) == pytest.approx((ik.pan, ik.tilt))
    assert isinstance(ik2, IKResult)
