"""Latency compensation and rate feed-forward on simulated truth (gimbalkit.control.compensation)."""

from __future__ import annotations

import math

import pytest

from gimbalkit import quat
from gimbalkit.config import ConfigProblems, parse_config
from gimbalkit.control.compensation import (
    PART_DEFAULTS,
    PART_GAINS,
    CompensatedController,
    Compensation,
    predict_attitude,
)
from gimbalkit.control.kinematics import vector_angle
from gimbalkit.control.modes import PointingController, Stabilise
from gimbalkit.control.trajectory import SlerpTrajectory
from gimbalsim.rig import HandheldMotion, RigTruth, build_scenario


def _angle(p, q) -> float:
    d = quat.mul_s(tuple(p), quat.conj_s(tuple(q)))
    return 2.0 * math.acos(min(1.0, abs(d[0])))


def test_prediction_over_the_delay_beats_the_stale_attitude():
    truth = RigTruth(build_scenario().rig, HandheldMotion(seed=4), lambda: (0.0, 0.0))
    tau = 0.015
    stale, predicted = [], []
    for k in range(200):
        t = 3.0 + 0.037 * k
        q = truth.sensor_orientation(t)
        gyr, _, _ = truth.imu(t)
        future = truth.sensor_orientation(t + tau)
        stale.append(_angle(q, future))
        predicted.append(_angle(predict_attitude(q, gyr, tau), future))
    assert max(predicted) < 0.15 * max(stale)
    assert sum(predicted) < 0.1 * sum(stale)


def test_zero_horizon_and_constant_rate_are_exact():
    q = quat.from_axis_angle_s((0.0, 0.0, 1.0), 0.3)
    assert predict_attitude(q, (1.0, 2.0, 3.0), 0.0) == pytest.approx(q)
    w = (0.0, 0.0, 0.5)  # body rate about z: the same axis as q, so the angles add
    assert predict_attitude(q, w, 0.2) == pytest.approx(quat.from_axis_angle_s((0.0, 0.0, 1.0), 0.4))


def test_rate_feedforward_is_the_true_joint_rate():
    scen = build_scenario()
    rig = scen.rig
    truth = RigTruth(rig, scen.motion, lambda: (0.0, 0.0))
    ctrl = CompensatedController(
        PointingController(rig, Stabilise(), SlerpTrajectory(math.radians(720), math.radians(1e5))),
        Compensation(latency=0.0, lead=(0.04, 0.04)),
        step=0.002,
    )
    dt = 0.005
    errs, rates = [], []
    for k in range(1200):
        t = k * dt
        gyr, _, _ = truth.imu(t)
        ctrl.set_rate(gyr)
        ctrl.step(t, dt, truth.sensor_orientation(t))
        if t < 4.0:
            continue
        # The joints that hold the same world pointing a small step later, from truth.
        cmd = ctrl.inner.trajectory.q
        d = quat.rotate_s(cmd, rig.camera_forward) if cmd is not None else None
        h = 0.002
        q0, q1 = truth.base(t), truth.base(t + h)
        j0 = rig.point_in_world(q0, d, ctrl.inner.joints)
        j1 = rig.point_in_world(q1, d, (j0.pan, j0.tilt))
        true_rate = ((j1.pan - j0.pan) / h, (j1.tilt - j0.tilt) / h)
        errs.append(max(abs(a - b) for a, b in zip(ctrl.joint_rate, true_rate)))
        rates.append(max(abs(x) for x in true_rate))
    assert max(rates) > math.radians(10.0)  # the base really moves
    assert max(errs) < 0.05 * max(rates)


def test_lead_moves_the_joints_ahead_and_no_compensation_is_the_inner_controller():
    scen = build_scenario()
    rig = scen.rig
    truth = RigTruth(rig, scen.motion, lambda: (0.0, 0.0))

    def make(comp):
        return CompensatedController(
            PointingController(rig, Stabilise(), SlerpTrajectory(math.radians(180), math.radians(720))), comp
        )

    plain, off, lead = (
        make(Compensation()),
        PointingController(rig, Stabilise(), SlerpTrajectory(math.radians(180), math.radians(720))),
        make(Compensation(0.01, (0.03, 0.03))),
    )
    for k in range(1000):
        t = k * 0.005
        gyr, _, _ = truth.imu(t)
        q = truth.sensor_orientation(t)
        for c in (plain, lead):
            c.set_rate(gyr)
        a, b, c_ = plain.step(t, 0.005, q), off.step(t, 0.005, q), lead.step(t, 0.005, q)
        assert (a.pan, a.tilt) == (b.pan, b.tilt)
    # The lead points the camera where the base will have taken it (a non-zero shift).
    assert vector_angle(rig.forward_in_base(c_.pan, c_.tilt), rig.forward_in_base(b.pan, b.tilt)) > 0.0


def test_the_loop_feeds_the_bias_corrected_gyro(sim_rig):
    r = sim_rig(motion=HandheldMotion(seed=3))
    r.loop.controller = CompensatedController(r.controller, PART_DEFAULTS["xl430"])
    r.loop.run(duration=4.0)
    gyr, _, _ = r.truth.imu(r.clock.now() - 1.0 / 200.0)
    assert r.loop.controller.rate == pytest.approx(tuple(gyr), abs=0.02)
    assert r.meter.summary()["pointing_error_rms_deg"] < 1.0


def test_bad_compensation_values_are_refused():
    with pytest.raises(ValueError, match="latency"):
        Compensation(latency=-0.001)
    with pytest.raises(ValueError, match="lead"):
        Compensation(lead=(0.01,))


BASE = {"source": {"uri": "serial:/dev/ttyACM0"}, "servos": {"uri": "dynamixel:/dev/ttyUSB0?ids=1,2"}}


def test_servo_tuning_from_part_defaults_and_overrides():
    cfg = parse_config({**BASE, "servos": {**BASE["servos"], "tuning": {"part": "xl430"}}})
    assert cfg.tuning.latency == pytest.approx(PART_DEFAULTS["xl430"].latency)
    assert cfg.tuning.lead == pytest.approx(PART_DEFAULTS["xl430"].lead)
    assert cfg.sink.kwargs["gains"] == (PART_GAINS["xl430"], PART_GAINS["xl430"])
    cfg = parse_config(
        {
            **BASE,
            "servos": {
                **BASE["servos"],
                "tuning": {"part": "xl430", "latency_ms": 12, "tilt": {"lead_ms": 30, "p_gain": 900}},
            },
        }
    )
    assert cfg.tuning.compensation() == Compensation(0.012, (PART_DEFAULTS["xl430"].lead[0], 0.030))
    assert cfg.tuning.gains[1]["position_p_gain"] == 900
    assert parse_config(BASE).tuning.compensation().active is False


@pytest.mark.parametrize(
    "tuning, key",
    [
        ({"part": "sg9000"}, "servos.tuning.part"),
        ({"latency_ms": -1}, "servos.tuning.latency_ms"),
        ({"pan": {"lead_ms": "fast"}}, "servos.tuning.pan.lead_ms"),
        ({"pan": {"p_gain": 20000}}, "servos.tuning.pan.p_gain"),
        ({"tilt": {"gain": 3}}, "servos.tuning.tilt.gain"),
    ],
)
def test_bad_servo_tuning_names_the_key(tuning, key):
    with pytest.raises(ConfigProblems, match=key.replace(".", r"\.")):
        parse_config({**BASE, "servos": {**BASE["servos"], "tuning": tuning}})


def test_gains_on_a_hobby_sink_are_refused():
    data = {
        **BASE,
        "servos": {"uri": "pca9685:1?channels=0,1", "tuning": {"pan": {"p_gain": 900}}},
    }
    with pytest.raises(ConfigProblems, match="servos.tuning: gains"):
        parse_config(data)


def test_tune_measures_a_hobby_servo_and_proposes_a_tuning():
    from gimbalkit.commands.tune import tune

    lines: list[str] = []
    res = tune("mg996r", 200.0, out=lines.append)
    # MG996R: no gains to set; the lead and latency come out near the documented defaults
    # (the frame wait dominates the latency: 10 ms of it).
    assert res["gains"] == {}
    assert res["lead_s"] == pytest.approx(PART_DEFAULTS["mg996r"].lead[0], abs=0.005)
    assert 0.012 < res["latency_s"] < 0.025
    assert any("ramp lag" in line for line in lines)


def test_tune_refuses_an_unknown_part(capsys):
    from gimbalkit.cli import main

    assert main(["tune", "--part", "sg9000"]) == 2
    assert "known parts" in capsys.readouterr().err


def test_switching_the_mode_switches_the_inner_controller():
    # The manual pilot and the ROS 2 mode topic set ``loop.controller.mode``: through the
    # wrapper it must reach the controller that steps (it once kept a copy, and the demo's
    # arrow keys moved nothing).
    from gimbalkit.control.modes import Park

    scen = build_scenario()
    inner = PointingController(scen.rig, Stabilise(), SlerpTrajectory(math.radians(720), math.radians(1e5)))
    ctrl = CompensatedController(inner, Compensation(latency=0.01, lead=(0.0, 0.0)))
    park = Park(scen.rig)
    ctrl.mode = park
    assert inner.mode is park and ctrl.mode is park
