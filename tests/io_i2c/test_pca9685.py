"""PCA9685 driver and PCA9685Joints against the fake.

Datasheet numbers checked (NXP PCA9685, rev. 4): prescale = round(25 MHz / (4096 · 50 Hz)) − 1 = 121;
1000/1500/2000 µs → 205/307/410 counts at 50 Hz; PRE_SCALE writable only in SLEEP; wake,
≥ 500 µs, RESTART | AI; LEDn at 0x06 + 4n, full-off bit 4 of OFF_H.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gimbalkit.devices import open_sink
from gimbalkit.devices.i2c.device import RetryPolicy
from gimbalkit.devices.i2c.pca9685 import PCA9685, PCA9685Joints, ServoChannel, prescale_for, pulse_counts
from gimbalkit.devices.sink import JointLimitError, JointLimits
from gimbalsim.smbus import FakeSMBus, PCA9685Model


def make(bus, osc_model=25e6, osc_driver=25e6, **kw):
    model = bus.attach(PCA9685Model(osc_hz=osc_model))
    pca = PCA9685(bus, oscillator_hz=osc_driver, sleep=bus.clock.sleep, **kw)
    return model, pca


def test_prescale_121_at_50_hz_and_its_range():
    assert prescale_for(50, 25e6) == 121
    assert prescale_for(1526, 25e6) == 3 and prescale_for(24, 25e6) == 253
    with pytest.raises(ValueError, match=r"prescale 2, outside 3-255"):
        prescale_for(2000)
    with pytest.raises(ValueError, match="> 0 Hz"):
        prescale_for(0)


@pytest.mark.parametrize("us,counts", [(1000, 205), (1500, 307), (2000, 410)])
def test_pulse_counts_at_50_hz(bus, us, counts):
    assert pulse_counts(us, 50.0) == counts
    model, pca = make(bus)
    pca.begin(50)
    assert pca.set_pulse_us(3, us) == counts
    on, off, full_on, full_off = model.channel_counts(3)
    assert (on, off, full_on, full_off) == (0, counts, False, False)
    assert model.mem[0x06 + 4 * 3 + 2] == counts & 0xFF  # LED3_OFF_L at 0x06 + 4·3 + 2
    assert model.pulse_us(3) == pytest.approx(us, abs=1e6 / model.frequency_hz / 4096)


def test_init_sequence_sleep_prescale_wake_wait_restart(bus):
    model, pca = make(bus)
    pca.begin(50)
    w = model.written()
    assert w[:3] == [(0x00, 0x30), (0xFD, 0x10), (0x01, 0x04)]  # sleep+AI, all off, OUTDRV
    i = w.index((0xFE, 121))
    assert w[i - 1] == (0x00, 0x30)  # PRE_SCALE while asleep
    assert w[i + 1] == (0x00, 0x20) and w[i + 2] == (0x00, 0xA0)  # wake, then RESTART | AI
    t_wake, t_restart = model.writes[i + 1].t, model.writes[i + 2].t
    assert t_restart - t_wake >= 500e-6 - 1e-12
    assert model.prescale == 121 and model.violations == []
    assert all(model.pulse_us(ch) is None for ch in range(16))  # everything off at start


def test_fake_blocks_prescale_while_awake_and_early_restart(bus):
    model = bus.attach(PCA9685Model())
    bus.write_byte_data(0x40, 0x00, 0x20)  # wake
    bus.write_byte_data(0x40, 0xFE, 50)  # blocked
    bus.write_byte_data(0x40, 0x00, 0xA0)  # RESTART without the 500 µs
    assert model.prescale == 0x1E
    assert "PRE_SCALE write 50 while awake" in model.violations[0]
    assert "less than 500 µs" in model.violations[1]


def test_fake_without_auto_increment_writes_one_register(bus):
    model = bus.attach(PCA9685Model())
    bus.write_i2c_block_data(0x40, 0x06, [1, 2, 3, 4])  # MODE1.AI clear at power-on
    assert list(model.mem[0x06:0x0A]) == [4, 0, 0, 0x10]


def test_oscillator_calibration(bus):
    # This chip's oscillator runs at 26.3 MHz: uncalibrated, 1500 µs comes out ~5 % long.
    model, pca = make(bus, osc_model=26.3e6, osc_driver=25e6)
    pca.begin(50)
    pca.set_pulse_us(0, 1500)
    assert model.pulse_us(0) == pytest.approx(1500 * 25 / 26.3, rel=0.01)
    bus2 = FakeSMBus()
    model2, pca2 = make(bus2, osc_model=26.3e6, osc_driver=26.3e6)
    pca2.begin(50)
    assert pca2.prescale == prescale_for(50, 26.3e6) == 127
    pca2.set_pulse_us(0, 1500)
    assert model2.pulse_us(0) == pytest.approx(1500, abs=1e6 / model2.frequency_hz / 4096)
    assert model2.frequency_hz == pytest.approx(50, rel=0.005)


def test_full_off_and_unrepresentable_pulses(bus):
    model, pca = make(bus)
    pca.begin(50)
    pca.set_pulse_us(5, 1500)
    pca.set_off(5)
    assert model.pulse_us(5) is None
    with pytest.raises(ValueError, match="outside 1-4095"):
        pca.set_pulse_us(0, 25000)
    with pytest.raises(ValueError, match="channel 16"):
        pca.set_pulse_us(16, 1500)


def test_bus_errors_are_retried_and_a_power_cycled_chip_gets_its_outputs_back(bus):
    model, pca = make(bus, retry=RetryPolicy(attempts=6, reinit_after=2))
    pca.begin(50)
    pca.set_pulse_us(0, 1500)
    pca.set_pulse_us(1, 1200)
    bus.inject(5, count=1)
    pca.set_pulse_us(0, 1600)
    assert pca.bus_errors == 1 and model.pulse_us(0) == pytest.approx(1600, abs=3)
    model.reset_registers()  # power glitch: asleep, all off, prescale 30
    bus.inject(121, count=2)
    pca.set_pulse_us(0, 1700)
    assert pca.reinits == 1 and model.prescale == 121
    assert model.pulse_us(0) == pytest.approx(1700, abs=3)
    assert model.pulse_us(1) == pytest.approx(1200, abs=3)  # restored after re-init


# ---- joints ------------------------------------------------------------------------------
def joints(bus, **kw):
    model = bus.attach(PCA9685Model())
    pca = PCA9685(bus, sleep=bus.clock.sleep)
    servos = kw.pop(
        "servos",
        [
            ServoChannel(0),
            ServoChannel(1, 500, 2500, math.radians(135), math.radians(-135), park_pulse_us=1500),
        ],
    )
    return model, PCA9685Joints(pca, servos, names=("pan", "tilt"), **kw)


def test_joint_angles_map_to_pulses(bus):
    model, j = joints(bus)
    with j:
        j.write([0.0, 0.0])
        assert model.pulse_us(0) == pytest.approx(1500, abs=3)
        assert model.pulse_us(1) == pytest.approx(1500, abs=3)
        j.write([math.pi / 2, math.radians(135)])  # reversed servo: +135° = 500 µs
        assert model.pulse_us(0) == pytest.approx(2000, abs=3)
        assert model.pulse_us(1) == pytest.approx(500, abs=3)
        assert np.allclose(j.read(), [math.pi / 2, math.radians(135)])
    # close(): safe state = park pulse on tilt, output off on pan
    assert model.pulse_us(0) is None and model.pulse_us(1) == pytest.approx(1500, abs=3)


def test_limits_are_enforced_before_anything_is_sent(bus):
    model, j = joints(bus, limits=[JointLimits(-1.0, 1.0), JointLimits(-0.5, 0.5)])
    with j:
        j.write([0.5, 0.1])
        n = len(bus.log)
        with pytest.raises(JointLimitError, match="joint 'tilt'"):
            j.write([0.0, 0.6])
        with pytest.raises(ValueError, match="not finite"):
            j.write([float("nan"), 0.0])
        with pytest.raises(ValueError, match="shape"):
            j.write([0.0])
        assert len(bus.log) == n  # nothing reached the bus
        assert np.allclose(j.read(), [0.5, 0.1])


def test_limits_outside_the_servo_range_are_refused(bus):
    with pytest.raises(ValueError, match="joint 'pan': its limits need servo travel .* the servo spans only"):
        joints(bus, limits=[JointLimits(-2.0, 1.0), JointLimits(-0.5, 0.5)])
    with pytest.raises(ValueError, match="park pulse"):
        ServoChannel(0, park_pulse_us=2600)
    with pytest.raises(ValueError, match="repeat"):
        PCA9685Joints(None, [ServoChannel(0), ServoChannel(0)])


servo_st = st.builds(
    lambda ch, lo, span, a0, travel, rev: ServoChannel(
        ch, lo, lo + span, a0 + (travel if rev else 0.0), a0 + (0.0 if rev else travel)
    ),
    st.integers(0, 15),
    st.floats(500, 1200),
    st.floats(300, 1800),
    st.floats(-3.0, 0.0),
    st.floats(0.2, 4.0),
    st.booleans(),
)


@settings(max_examples=150, deadline=None)
@given(servo_st, st.lists(st.floats(0, 1), min_size=2, max_size=20))
def test_pulse_mapping_is_monotone_and_never_leaves_the_pulse_range(servo, fractions):
    lo, hi = servo.angle_range
    angles = sorted(lo + f * (hi - lo) for f in fractions)
    pulses = [servo.pulse_for(a) for a in angles]
    assert all(servo.min_pulse_us - 1e-6 <= p <= servo.max_pulse_us + 1e-6 for p in pulses)
    d = np.diff(pulses)
    increasing = servo.angle_at_max_rad > servo.angle_at_min_rad
    assert np.all(d >= -1e-9) if increasing else np.all(d <= 1e-9)
    for a, p in zip(angles, pulses):
        assert servo.angle_for(p) == pytest.approx(a, abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(st.floats(-4, 4), st.floats(-4, 4))
def test_commands_in_limits_land_in_range_and_others_send_nothing(pan, tilt):
    bus = FakeSMBus()
    model, j = joints(bus, limits=[JointLimits(-1.2, 1.2), JointLimits(-2.0, 2.0)])
    with j:
        n = len(bus.log)
        inside = -1.2 <= pan <= 1.2 and -2.0 <= tilt <= 2.0
        if inside:
            j.write([pan, tilt])
            for ch, servo, a in ((0, j.servos[0], pan), (1, j.servos[1], tilt)):
                us = model.pulse_us(ch)
                assert servo.min_pulse_us - 3 <= us <= servo.max_pulse_us + 3
                # decoded angle within one count (4.9 µs) of the command
                assert servo.angle_for(us) == pytest.approx(
                    a,
                    abs=abs(servo.angle_for(servo.min_pulse_us + 4.9) - servo.angle_for(servo.min_pulse_us)),
                )
        else:
            with pytest.raises(JointLimitError):
                j.write([pan, tilt])
            assert len(bus.log) == n


def test_open_sink(bus):
    model = bus.attach(PCA9685Model(address=0x41))
    j = open_sink(
        "pca9685:1@0x41?channels=4,5&names=pan,tilt&min_us=1000,600&max_us=2000,2400"
        "&range_deg=180,270&park_us=1500&freq=60",
        bus=bus,
        sleep=bus.clock.sleep,
    )
    assert j.names == ("pan", "tilt") and [s.channel for s in j.servos] == [4, 5]
    assert j.servos[1].angle_at_max_rad == pytest.approx(math.radians(135))
    with j:
        assert model.prescale == prescale_for(60)
        j.write([0.0, math.radians(135)])
        assert model.pulse_us(5) == pytest.approx(2400, abs=5)
    assert model.pulse_us(4) == pytest.approx(1500, abs=5)  # parked


@pytest.mark.parametrize(
    "uri,message",
    [
        ("pca9685:1@0x40", "channels=... is required"),
        ("pca9685:1@0x40?channels=0,1&names=pan", "names has 1 entries for 2 channels"),
        ("pca9685:1@0x40?channels=0&speed=3", "unknown parameter"),
        ("pca9685:1@zz?channels=0", "address 'zz'"),
        ("pca9685:1?channels=0,1&min_us=1000,900,800", "min_us has 3 values for 2 channels"),
        ("servo:1?channels=0", "unknown servo sink scheme 'servo'; allowed: dynamixel, pca9685"),
    ],
)
def test_open_sink_errors(bus, uri, message):
    with pytest.raises(ValueError, match=message):
        open_sink(uri, bus=bus)
