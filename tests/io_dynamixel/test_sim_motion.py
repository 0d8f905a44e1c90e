"""The simulator's motion model on an injected clock: trapezoid profile, Moving flag."""

from __future__ import annotations

import pytest

from gimbalsim.dynamixel_sim import SimServo


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def run_until_stopped(servo, clock, dt=0.002, limit=10.0, velocity="present_velocity"):
    peak, t_stop = 0, None
    while clock.t < limit:
        clock.t += dt
        servo.advance()
        peak = max(peak, abs(servo.get(velocity)))
        if not servo.get("moving"):
            t_stop = clock.t
            break
    return peak, t_stop


def test_trapezoid_matches_profile_velocity_and_acceleration():
    clock = Clock()
    s = SimServo("xl430", 1, clock=clock, servo_model="ideal")
    s.write_bytes(112, (100).to_bytes(4, "little"))  # 100 x 0.229 rpm
    s.write_bytes(108, (20).to_bytes(4, "little"))  # 20 x 214.577 rev/min^2
    s.write_bytes(64, b"\x01")
    assert s.write_bytes(116, (2048 + 2000).to_bytes(4, "little")) is None
    peak, t_stop = run_until_stopped(s, clock)
    vmax = 100 * 0.229 / 60 * 4096  # ticks/s
    amax = 20 * 214.577 / 3600 * 4096  # ticks/s^2
    expected = 2000 / vmax + vmax / amax  # cruise + one ramp (two half ramps)
    assert t_stop == pytest.approx(expected, rel=0.02)
    assert peak == 100  # Present Velocity peaks at the Profile Velocity, in its units
    assert s.get("present_position") == 4048 and s.get("present_velocity") == 0


def test_unlimited_profile_runs_at_the_velocity_limit():
    clock = Clock()
    s = SimServo("xl430", 1, clock=clock, servo_model="ideal")
    s.write_bytes(64, b"\x01")
    s.write_bytes(116, (2048 - 1000).to_bytes(4, "little"))
    peak, t_stop = run_until_stopped(s, clock, dt=0.001)
    vmax = min(265 * 0.229, 57.0) / 60 * 4096
    assert t_stop == pytest.approx(1000 / vmax, rel=0.03)
    assert s.get("present_position") == 1048


def test_torque_off_does_not_move_and_torque_on_holds():
    clock = Clock()
    s = SimServo("xm430", 3, clock=clock, servo_model="ideal")
    s.set("goal_position", 3000)  # back door: goal written while torque off
    clock.t += 1.0
    s.advance()
    assert s.get("present_position") == 2048 and not s.get("moving")
    s.write_bytes(64, b"\x01")  # torque on: the servo holds where it is
    assert s.get("goal_position") == 2048
    clock.t += 1.0
    assert s.position == 2048


def test_ax12_moves_at_moving_speed():
    clock = Clock()
    s = SimServo("ax12", 1, clock=clock, servo_model="ideal")
    s.write_bytes(32, (300).to_bytes(2, "little"))  # 300 x 0.111 rpm = 33.3 rpm
    s.write_bytes(24, b"\x01")
    s.write_bytes(30, (812).to_bytes(2, "little"))
    clock.t += 0.1
    s.advance()
    speed = s.get("present_speed")
    assert speed == 300  # counter-clockwise: bit 10 clear
    _, t_stop = run_until_stopped(s, clock, velocity="present_speed")
    ticks_per_s = 300 * 0.111 / 60 * 1024 * 360 / 300  # 0.111 rpm/unit, 1024 per 300 deg
    assert t_stop == pytest.approx(300 / ticks_per_s, rel=0.03)  # no acceleration profile
    assert s.get("present_position") == 812
    s.write_bytes(30, (700).to_bytes(2, "little"))
    clock.t += 0.05
    s.advance()
    assert s.get("present_speed") == 300 | 1024  # clockwise sets bit 10


def test_velocity_mode_spins():
    clock = Clock()
    s = SimServo("xl430", 1, clock=clock, servo_model="ideal")
    s.write_bytes(11, b"\x01")  # velocity mode
    s.write_bytes(64, b"\x01")
    s.write_bytes(104, (50).to_bytes(4, "little", signed=True))
    clock.t += 1.0
    s.advance()
    assert s.position - 2048 == pytest.approx(50 * 0.229 / 60 * 4096, rel=1e-6)


def test_reboot_resets_ram_keeps_eeprom_and_position():
    clock = Clock()
    s = SimServo("xl430", 1, clock=clock, servo_model="ideal")
    s.write_bytes(11, b"\x04")
    s.write_bytes(65, b"\x01")
    s.position = 5000.0
    s.faults.hardware_error = 0x10
    s.reboot()
    assert s.get("operating_mode") == 4 and s.get("led") == 0 and not s.torque
    assert s.get("hardware_error_status") == 0 and s.get("present_position") == 5000


def test_time_based_profile_arrives_on_time():
    # Drive Mode bit 2: Profile Velocity = move time (ms), Profile Acceleration = ramp (ms).
    clock = Clock()
    s = SimServo("xl430", 1, clock=clock, servo_model="ideal")
    assert s.write_bytes(10, b"\x04") is None
    s.write_bytes(112, (800).to_bytes(4, "little"))
    s.write_bytes(108, (200).to_bytes(4, "little"))
    s.write_bytes(64, b"\x01")
    s.write_bytes(116, (2048 + 1500).to_bytes(4, "little"))
    _, t_stop = run_until_stopped(s, clock, dt=0.001)
    # The 1 ms integrator starts braking a fraction of a step late and snaps the last
    # tick, cutting ~15 ms of crawl from the ideal 0.8 s.
    assert t_stop == pytest.approx(0.8, abs=0.025)
    assert s.get("present_position") == 3548


def test_shutdown_keeps_torque_off_until_reboot():
    clock = Clock()
    s = SimServo("xl430", 1, clock=clock, servo_model="ideal")
    s.faults.hardware_error = 0x04  # overheating: in the default Shutdown mask (52)
    assert s.write_bytes(64, b"\x01") is None
    assert not s.torque and s.status_error() == 0x80
    s.reboot()
    s.write_bytes(64, b"\x01")
    assert s.torque and s.status_error() == 0
