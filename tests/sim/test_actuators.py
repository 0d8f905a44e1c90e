"""The servo physics against their own datasheet figures (gimbalsim.actuators).

Figures checked: no-load speed (ROBOTIS e-Manual: XL430-W250 61 rpm, XM430-W350 46 rpm,
AX-12A 59 rpm at 12 V; TowerPro SG90 0.10 s/60° at 4.8 V, MG996R 0.14 s/60° at 6 V),
the hobby servos' dead band (SG90 10 µs, MG996R 5 µs) and their 20 ms pulse frame, the
X-series step response and the encoder's resolution (4096 per revolution).
"""

from __future__ import annotations

import math

import pytest

from gimbalsim.actuators import (
    DYNAMIXEL_PARTS,
    HOBBY_PARTS,
    DynamixelActuator,
    DynamixelGains,
    HobbyServo,
    Payload,
)
from gimbalsim.dynamixel_sim import SimServo


def _run(servo, seconds, dt=0.001, **kw):
    for _ in range(int(round(seconds / dt))):
        servo.step(dt, **kw)


@pytest.mark.parametrize("key, rpm", [("xl430", 61.0), ("xm430", 46.0), ("ax12", 59.0)])
def test_dynamixel_no_load_speed_is_the_datasheets(key, rpm):
    a = DynamixelActuator(key)
    peak = 0.0
    for _ in range(400):  # a 180° move: full drive most of the way
        a.step(0.001, math.pi)
        peak = max(peak, a.speed)
    # Full duty on the torque-speed line approaches, never passes, the no-load speed.
    assert 0.9 * rpm < peak * 60 / (2 * math.pi) <= rpm * 1.001


def test_dynamixel_speed_scales_with_supply_voltage():
    lo, hi = DynamixelActuator("xl430", supply_voltage=6.0), DynamixelActuator("xl430", supply_voltage=12.0)
    for a in (lo, hi):
        _run(a, 0.4, goal=math.pi)
    assert hi.speed / lo.speed == pytest.approx(2.0, rel=0.15)


def test_xl430_step_settles_within_a_tick_and_stiffer_gains_are_faster():
    def t90(gains):
        a = DynamixelActuator("xl430", Payload(0.12, 0.015), gains=gains)
        goal = math.radians(10.0)
        for k in range(1000):
            a.step(0.001, goal)
            if a.horn >= 0.9 * goal:
                return (k + 1) * 0.001, a
        raise AssertionError("no 90 % rise in 1 s")

    t_factory, _ = t90(DynamixelGains(p=640))
    t_stiff, a = t90(DynamixelGains(p=1600, d=1600))
    assert 0.02 < t_stiff < t_factory < 0.3
    _run(a, 0.5, goal=math.radians(10.0))
    # Encoder 4096/rev (0.088°) and the 0.25° backlash bound the steady error.
    assert abs(math.degrees(a.horn) - 10.0) < 0.088 + 0.125 + 1e-9


def test_ax12_compliance_margin_leaves_a_small_error_uncorrected():
    a = DynamixelActuator("ax12")
    one_tick = 300.0 / 1024.0
    goal = math.radians(0.8 * one_tick)  # inside the 1-tick Compliance Margin
    _run(a, 0.3, goal=goal)
    assert a.horn == pytest.approx(0.0, abs=math.radians(DYNAMIXEL_PARTS["ax12"].backlash))


def test_payload_reaction_and_gravity_deflect_a_holding_servo():
    still = DynamixelActuator("xl430", Payload(0.5, 0.05))
    pushed = DynamixelActuator("xl430", Payload(0.5, 0.05))
    _run(still, 0.3, goal=0.0)
    _run(pushed, 0.3, goal=0.0, external_torque=-0.5 * 9.81 * 0.05)
    assert pushed.horn < still.horn - math.radians(0.1)  # sags under the camera's weight


@pytest.mark.parametrize("key", ["sg90", "mg996r", "digital-hs"])
def test_hobby_rated_speed_is_the_datasheets(key):
    part = HOBBY_PARTS[key]
    s = HobbyServo(key, seed=3)
    s.command(1500.0 + part.us_per_rad * math.radians(90.0))
    _run(s, 0.02)  # past the first frame edge
    peak = 0.0
    for _ in range(300):
        s.step(0.001)
        peak = max(peak, s.speed)
    assert 0.85 * part.no_load_speed < peak <= part.no_load_speed * 1.001
    # The datasheet's s/60° from the measured peak speed.
    assert (math.pi / 3) / peak == pytest.approx(part.seconds_per_60deg, rel=0.15)


@pytest.mark.parametrize("key, band_us", [("sg90", 10.0), ("mg996r", 5.0)])
def test_hobby_deadband_ignores_small_changes(key, band_us):
    part = HOBBY_PARTS[key]
    s = HobbyServo(key, seed=1)
    s.place(0.0)
    s.command(1500.0)
    _run(s, 0.1)
    start = s.horn
    s.command(1500.0 + 0.4 * band_us)  # inside half the dead band
    _run(s, 0.2)
    assert s.horn == pytest.approx(start, abs=1e-6)
    s.command(1500.0 + 3.0 * band_us)  # outside: it moves toward the new angle
    _run(s, 0.3)
    assert s.horn > start + 0.5 * (3.0 * band_us) / part.us_per_rad


def test_hobby_new_pulse_waits_for_the_next_frame():
    s = HobbyServo("mg996r", seed=2)
    s.command(1500.0)
    _run(s, 0.05, dt=0.0005)
    # Just after a frame edge, a new pulse takes up to 20 ms to be seen.
    while s._frame_phase > 0.0005:
        s.step(0.0005)
    s.command(1700.0)
    t = 0.0
    while s.pulse_us != 1700.0:
        s.step(0.0005)
        t += 0.0005
    assert 0.015 < t <= 0.0205


def test_sim_servo_realistic_and_ideal_models():
    class Clock:
        t = 0.0

        def __call__(self):
            return self.t

    for model in ("ideal", "realistic"):
        clk = Clock()
        s = SimServo("xl430", 1, clock=clk, servo_model=model)
        s.set("torque_enable", 1)
        s.set("goal_position", 2048 + 512)  # +45°
        clk.t = 0.02
        early = s.position
        clk.t = 1.0
        late = s.position
        if model == "ideal":
            assert late == 2048 + 512
        else:
            assert early < 2048 + 0.5 * 512 and abs(late - (2048 + 512)) < 4
            assert s.get("present_position") == round(s.actuator.horn / s._rad_per_tick)


def test_bad_values_are_refused():
    with pytest.raises(ValueError, match="servo_model"):
        SimServo("xl430", 1, servo_model="exact")
    with pytest.raises(ValueError, match="payload mass"):
        Payload(-1.0, 0.0)
    with pytest.raises(ValueError, match="supply voltage"):
        DynamixelActuator("xl430", supply_voltage=0.0)


def test_pulse_train_servo_follows_the_pulses_it_is_given():
    from gimbalsim.hobby_sim import PulseTrainServo

    # 50 Hz pulses: 1500 µs for 0.2 s, then 1833 µs (+60°).
    pulses = [(0.02 * k, 1500.0 if k < 10 else 1833.3) for k in range(40)]
    real, ideal = PulseTrainServo("mg996r"), PulseTrainServo("mg996r", servo_model="ideal")
    assert real.advance(pulses, 0.19) == pytest.approx(0.0, abs=1e-6)
    assert ideal.advance(pulses, 0.2) == pytest.approx(math.radians(60.0), rel=1e-3)
    # The MG996R needs its rated 0.14 s/60° and then some: not there 0.1 s after the step.
    assert real.advance(pulses, 0.3) < math.radians(55.0)
    assert real.advance(pulses, 0.78) == pytest.approx(math.radians(60.0), abs=math.radians(1.0))


def test_gimbalsim_dynamixel_cli_takes_the_servo_model():
    import subprocess
    import sys

    r = subprocess.run(
        [sys.executable, "-m", "gimbalsim", "dynamixel", "--servo-model", "ideal", "--payload", "heavy"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "--payload" in r.stderr
