"""BridgeSimulator's motion inputs: a rigid-body motion sampled into what the mounted IMU
reads, and the demo's way in (HandheldMotion + mount + rate) through the firmware."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gimbalkit import quat
from gimbalsim.bridge_sim import sample_rigid_motion, write_motion_file
from gimbalsim.rig import HandheldMotion, RigTruth


class _Rig:
    def __init__(self, mount):
        self.mount = mount


def test_rigid_motion_sampling_matches_the_rig_truth_of_a_mounted_imu():
    motion = HandheldMotion(seed=3, rest=0.2, ramp=0.3)
    mount = quat.from_axis_angle([0.0, 0.0, 1.0], math.radians(90.0))
    t, gyr, acc = sample_rigid_motion(motion, mount, rate=100.0, duration=3.0)
    truth = RigTruth(_Rig(tuple(mount)), motion, lambda: (0.0, 0.0))
    for k in range(0, len(t), 7):
        g, a, _ = truth.imu(float(t[k]))
        np.testing.assert_allclose(gyr[k], g, atol=1e-12)
        np.testing.assert_allclose(acc[k], a, atol=1e-12)
    # At rest: gravity alone, on the sensor's up axis (the mount turns about up only).
    assert np.allclose(acc[0], [0.0, 0.0, 9.81]) and np.allclose(gyr[0], 0.0)


def test_motion_file_rejects_what_the_harness_could_not_use(tmp_path):
    t = np.array([0.0, 0.1, 0.1])
    with pytest.raises(ValueError, match="increasing"):
        write_motion_file(tmp_path / "m.txt", t, np.zeros((3, 3)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="shape|need"):
        write_motion_file(tmp_path / "m.txt", t[:2], np.zeros((3, 3)), np.zeros((2, 3)))


def test_demo_style_start_sets_the_rate_and_streams_the_mounted_motion(simulator, tapped_source, read_until):
    motion = HandheldMotion(seed=1, rest=0.3, ramp=0.5)
    mount = quat.from_axis_angle([0.0, 0.0, 1.0], math.radians(90.0))
    sim = simulator(motion=motion, mount=mount, rate_hz=500, motion_duration=10.0)
    assert sim.rate_hz == 500 and math.isfinite(sim.t_start)
    src, tap = tapped_source(sim.port, info_timeout=30.0)
    assert src.info.rate_hz == 500.0
    samples = read_until(src, sim, sim.sim_time + 1.0)
    assert len(samples) > 300
    # Each sample is the truth at its data-ready time, to the sensor's resolution
    # (±500 °/s over 16 bits: 2.7e-4 rad/s; ±4 g: 1.2e-3 m/s²).
    truth = RigTruth(_Rig(tuple(mount)), motion, lambda: (0.0, 0.0))
    origin = sim.device_clock_origin
    by_seq = {f.seq: f for f in tap.frames}
    worst_g = worst_a = 0.0
    for s in samples[::5]:
        t_sim = by_seq[s.seq].t_us * 1e-6 + origin
        g, a, _ = truth.imu(t_sim)
        worst_g = max(worst_g, float(np.max(np.abs(s.gyr - g))))
        worst_a = max(worst_a, float(np.max(np.abs(s.acc - a))))
    # The motion file is sampled at 500 Hz and interpolated linearly: a few counts.
    assert worst_g < 5e-3 and worst_a < 2e-2, (worst_g, worst_a)
