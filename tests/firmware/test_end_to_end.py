"""The real firmware in simavr, read by the real gimbalkit BridgeSource through pyserial.

Each test starts the simavr harness (firmware ELF + simulated MPU-6050 + pty + PWM pin
observer) through :class:`gimbalsim.bridge_sim.BridgeSimulator`, opens
:class:`gimbalkit.devices.bridge.source.BridgeSource` on its pty, and checks one behaviour of
issue 6 on what the host receives and what appears on the servo pins. A tap on the
serial port decodes the same bytes with a second FrameDecoder so the tests can see the
device's headers (seq, t_us) as sent.

Bounds (stated here, measured figures in the README's firmware section):

* timestamps: device data-ready stamps 5000 ± 6 µs apart at 200 Hz, mean 5000 µs (the
  µs clock has 0.5 µs resolution, and INT0 waits for a running handler: ≤ 82 cycles);
* orientation: Madgwick on the firmware's stream within 1.5° of the script's truth at
  every sample (noise-free readings, so the error is quantisation, the filter's gravity
  correction lag and the 1 kHz truth file's interpolation);
* PWM: each measured high time within 0.25 µs (half the 0.5 µs timer tick) of the
  commanded width, from the period after the command on;
* safe park: the first safe-width pulse starts 0.50 … 0.53 s after the last host frame
  (500 ms timeout, 1 ms clock, up to one 20 ms PWM period to take effect).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import serial

from gimbalkit import filters, quat
from gimbalkit.devices.bridge.protocol import (
    Ack,
    AckResult,
    Info,
    Sample6,
    Status,
    build_request_info,
    build_request_status,
    build_set_rate,
    build_set_servos,
    encode_raw,
)
from gimbalsim.motion import Rest, Turn, scripted_motion

DEG = math.pi / 180.0
G = 9.81


def device_samples(tap) -> list[Sample6]:
    return [f for f in tap.frames if isinstance(f, Sample6)]


def statuses(tap) -> list[Status]:
    return [f for f in tap.frames if isinstance(f, Status)]


# --------------------------------------------------------------------------- stream


def test_stream_decodes_cleanly_at_the_rate_and_orientation_follows_the_truth(
    simulator, tapped_source, read_for
):
    # Still long enough for the host to open the port and get INFO, then three turns
    # about different axes (peak rate 2.4 rad/s), then still again.
    segments = [
        Rest(1.5),
        Turn((0, 0, 1), 1.2, 1.0),
        Turn((1, 0, 0), 0.6, 0.8),
        Turn((0, 1, 0), -0.5, 0.8),
        Rest(0.4),
    ]
    truth = scripted_motion(segments, rate=1000.0)
    sim = simulator(motion=truth, speed=2.0)
    src, tap = tapped_source(sim.port, info_timeout=30.0)
    assert src.info.chip == "MPU-6050" and src.info.rate_hz == 200.0
    samples = read_for(src, 1.0)
    deadline = time.monotonic() + 60.0
    while sim.sim_time < 4.6 and time.monotonic() < deadline:
        samples.extend(src.read(timeout=0.5))
    assert sim.sim_time >= 4.6
    assert sim.errors == []

    # Frames decode with no CRC (or any framing) error and nothing lost.
    assert src.counters.crc_errors == 0 and src.decoder.counters.rejected == 0
    assert src.counters.dropped == 0
    frames = device_samples(tap)
    by_seq = {f.seq: f for f in frames}
    assert all(s.seq in by_seq for s in samples)

    # Data-ready timestamps: 200 Hz on the simulated clock. A stamp is late by the INT0
    # latency, i.e. by whatever handler or cli section was running when the pulse came:
    # at most the longest one (TIMER1_OVF, 82 cycles = 5.1 µs), plus the 0.5 µs tick.
    t_us = np.array([f.t_us for f in frames], dtype=np.int64)
    d = np.diff(t_us)
    assert np.all(np.abs(d - 5000) <= 6), (d.min(), d.max())
    assert abs(d.mean() - 5000.0) < 0.05
    assert np.mean(d == 5000) > 0.9
    # One seq counter over every frame the device sent: no gap at all.
    seqs = np.array([fr.seq for fr in tap.frames])
    assert set(np.diff(seqs).tolist()) == {1}

    # Orientation: the firmware's raw counts, scaled by BridgeSource, through a filter.
    f = filters.create("madgwick", rate=src.info.rate_hz)
    origin = sim.device_clock_origin
    assert 0 < origin < 0.01
    errs, prev = [], None
    for s in samples:
        t_dev = by_seq[s.seq].t_us * 1e-6
        q = f.update(s.gyr, s.acc, dt=None if prev is None else t_dev - prev)
        prev = t_dev
        t_sim = t_dev + origin
        k = int(np.clip(np.searchsorted(truth.t, t_sim) - 1, 0, len(truth.t) - 2))
        a = (t_sim - truth.t[k]) / (truth.t[k + 1] - truth.t[k])
        q_true = quat.slerp(truth.quat[k], truth.quat[k + 1], float(np.clip(a, 0, 1)))
        errs.append(float(quat.angle_between(q, q_true)))
    errs = np.degrees(errs)
    moving = [i for i, s in enumerate(samples) if 1.5 <= by_seq[s.seq].t_us * 1e-6 + origin <= 4.1]
    assert len(moving) > 400  # the turns were streamed, not just the rests
    assert errs.max() < 1.5, f"max orientation error {errs.max():.3f} deg"
    # The turns really happened: the final attitude is far from the start.
    assert float(quat.angle_between(q, quat.identity())) > 60 * DEG


def test_set_rate_changes_the_data_ready_interval_and_clamps_to_the_budget(
    simulator, tapped_source, read_until
):
    # Every figure below is the device's own (data-ready stamps, STATUS counters, seq);
    # the host only has to read, however slowly: the harness stops simulated time while
    # the host lags, and the commands' wall-clock timeouts are far beyond any load.
    sim = simulator()
    src, tap = tapped_source(sim.port, info_timeout=30.0, command_timeout=30.0)
    info = src.set_rate(500)
    assert info.rate_hz == 500 and src.info.rate_hz == 500.0
    tap.frames.clear()
    read_until(src, sim, sim.sim_time + 0.6)
    t_us = np.array([f.t_us for f in device_samples(tap)], dtype=np.int64)
    d = np.diff(t_us)[2:]  # the first interval may straddle the divider change
    assert len(d) > 100 and np.all(np.abs(d - 2000) <= 6), (d.min(), d.max())
    assert abs(d.mean() - 2000.0) < 0.05
    # 2000 Hz is above what the sensor gives with its DLPF on (1 kHz): clamped.
    assert src.set_rate(2000).rate_hz == 1000
    # 1 kHz is inside the 1 Mbaud link budget: streamed without loss, commands included
    # (each answered between two sample reads, never in their way).
    tap.frames.clear()
    status0 = src.request_status()
    read_until(src, sim, sim.sim_time + 0.5)
    status1 = src.request_status()
    t_us = np.array([f.t_us for f in device_samples(tap)], dtype=np.int64)
    d = np.diff(t_us)
    assert len(d) > 400 and np.all(np.abs(d - 1000) <= 6), (d.min(), d.max())
    assert status1.dropped_samples == status0.dropped_samples == 0
    assert status1.tx_overruns == 0
    seqs = np.array([fr.seq for fr in tap.frames])
    assert set(np.diff(seqs).tolist()) == {1}
    assert src.counters.crc_errors == 0 and src.counters.dropped == 0


@pytest.mark.slow
def test_1khz_stream_loses_nothing_with_a_command_every_100_ms(simulator):
    # The harness itself feeds the commands into the UART at fixed simulated times, so
    # what the device does depends on no host scheduling; the host only reads (the pty is
    # flow-controlled: a slow reader stops simulated time, it cannot lose bytes), and the
    # run is unpaced: as fast as the machine goes, however busy it is. Every
    # 100.037 ms: the 37 µs beyond 100 ms walk each command's arrival through the 1 ms
    # sample period, so over the run commands land at every phase of it (~11 times
    # each at 37 µs steps), including together with a data-ready. The mix has every
    # command type, SET_RATE (a TWI write plus ACK and INFO) the heaviest.
    period, start, t_end = 0.100037, 0.5, 31.6
    commands = [
        build_set_rate(1, 1000),
        build_set_servos(2, 1200, 1800),
        build_request_status(3),
        build_request_info(4),
        build_set_rate(5, 1000),
        build_set_servos(6, 1500, 1500),
        build_request_status(7),
    ]
    sim = simulator(speed=0, host_frames=commands, host_frame_period=period, host_frame_start=start)
    frames = sim.collect_frames(t_end)  # from the boot INFO on; the host only reads
    stats = sim.stop()
    assert sim.errors == [] and sim.resets == []

    # Nothing lost on the device or on the line: one seq run, no rejected bytes.
    assert sim.frame_decoder.counters.rejected == 0
    seqs = np.array([f.seq for f in frames])
    assert isinstance(frames[0], Info) and frames[0].seq == 0  # the boot INFO
    assert set(np.diff(seqs).tolist()) == {1}
    # Every command answered and accepted, in order, at the period.
    acks = [f for f in frames if isinstance(f, Ack)]
    assert len(acks) >= 300
    assert all(a.result == AckResult.ACCEPTED for a in acks), [a for a in acks if a.result]
    assert [a.cmd_seq for a in acks] == [(i % len(commands)) + 1 for i in range(len(acks))]
    t_ack = np.array([a.t_us for a in acks], dtype=np.int64)
    # (stamped when handled: after the frame's ~0.3 ms on the line, a sample read, and
    # at most a queued answer)
    assert np.all(np.abs(np.diff(t_ack) - 100037) < 2000), np.diff(t_ack)
    # At 1 kHz from the first SET_RATE on: every data-ready became a frame, 1000 ± 6 µs
    # apart, for more than 30 s of device time.
    first_info = next(i for i, f in enumerate(frames) if isinstance(f, Info) and f.rate_hz == 1000)
    t_us = np.array([f.t_us for f in frames[first_info:] if isinstance(f, Sample6)], dtype=np.int64)
    d = np.diff(t_us)[1:]  # the first interval straddles the divider change
    assert (t_us[-1] - t_us[0]) * 1e-6 > 30.0
    assert np.all(np.abs(d - 1000) <= 6), (d.min(), d.max())
    # The device's own counters agree: no data-ready missed, no frame left out of the ring.
    status = [f for f in frames if isinstance(f, Status)]
    assert len(status) > 60 and status[-1].t_us * 1e-6 > 30.0
    assert all(st.dropped_samples == 0 and st.tx_overruns == 0 and st.rx_errors == 0 for st in status), (
        status[-1]
    )
    # And so does the sensor: each data-ready's read started before the next one.
    assert stats.sensor["unread"] == 0
    assert stats.sensor["read_latency_max_us"] < 1000.0
    # The budget behind it: a sample is read at the start of a pass, and a pass does
    # either that or one other step. Every pass (those that handled a command included)
    # leaves, of the 16 000-cycle period, room for the handlers that run beside it at
    # 1 kHz (UART bytes at the line rate, INT0, Timer1: < 3 100 cycles a millisecond).
    assert stats.passes_cmd["max"] > 0 and stats.passes["max"] < 16000 - 3100
    assert stats.sim["pty_dropped"] == 0 and stats.sim["host_frames"] >= 300


def test_a_host_that_stops_reading_loses_nothing(simulator):
    # Unpaced at 1 kHz, the device outruns the pty's buffers within a second or two of
    # wall time; a host that looks away meanwhile finds the simulation waiting for it
    # (the harness stops simulated time while 4 kB or more are unread) and every frame
    # still there, in one seq run.
    sim = simulator(
        speed=0, host_frames=[build_set_rate(1, 1000)], host_frame_period=1e6, host_frame_start=0.2
    )
    first = sim.collect_frames(0.5)
    time.sleep(2.0)  # the host busy elsewhere; nothing is asserted on time
    rest = sim.collect_frames(sim.sim_time + 1.0)
    stats = sim.stop()
    frames = first + rest
    seqs = np.array([f.seq for f in frames])
    assert frames[0].seq == 0 and set(np.diff(seqs).tolist()) == {1}
    samples = [f for f in frames if isinstance(f, Sample6)]
    assert len(samples) > 1000
    assert sim.frame_decoder.counters.rejected == 0 and stats.sim["pty_dropped"] == 0


def test_corrupt_host_frames_are_counted_and_do_not_disturb_the_device(simulator, tapped_source, read_until):
    sim = simulator()
    src, tap = tapped_source(sim.port, info_timeout=30.0)
    with serial.Serial(sim.port, 1_000_000, timeout=0) as side:
        good = bytearray(encode_raw(0x21, 77, 0))  # a REQUEST_INFO ...
        bad_crc = bytes(good[:-3]) + bytes([good[-3] ^ 0x10]) + bytes(good[-2:])
        side.write(bad_crc + b"\x05\x05\x05\x00" + b"\x01\x00")  # crc, cobs, short
        side.flush()
    read_until(src, sim, sim.sim_time + 0.3)
    st = src.request_status()
    assert st.rx_errors == 3
    assert src.set_servos(1500, 1500).result == AckResult.ACCEPTED


# --------------------------------------------------------------------------- servos


def widths_after(sim, ch: int, t: float, until: float = math.inf) -> list[float]:
    """Widths of the pulses on ``ch`` rising after simulated time t (s)."""
    return [w for rise, w in sim.pulses(ch) if t < rise < until]


def test_servo_commands_appear_on_the_pwm_pins_and_silence_parks_them(simulator, tapped_source, read_for):
    sim = simulator()
    src, tap = tapped_source(sim.port, info_timeout=30.0)
    origin = sim.device_clock_origin
    assert widths_after(sim, 0, 0.0) == [] and widths_after(sim, 1, 0.0) == []  # off at boot

    def command(p0, p1, result=AckResult.ACCEPTED):
        ack = src.set_servos(p0, p1)
        assert ack.result == result
        t = ack.t_us * 1e-6 + origin  # when the device handled it
        read_for(src, 0.12)  # > 5 PWM periods, well < the timeout
        sim.wait_sim_time(t + 0.1)
        # From the period after the command on (the old width may finish its period).
        return widths_after(sim, 0, t + 0.021, t + 0.1), widths_after(sim, 1, t + 0.021, t + 0.1)

    for p0, p1 in ((1200, 1800), (1000, 2000), (1500, 1501)):
        w0, w1 = command(p0, p1)
        assert len(w0) >= 3 and len(w1) >= 3
        assert np.all(np.abs(np.array(w0) - p0) <= 0.25), (p0, w0)
        assert np.all(np.abs(np.array(w1) - p1) <= 0.25), (p1, w1)
    # Outside the configured 1000 ... 2000 µs: clamped, and said so in the ACK.
    w0, w1 = command(400, 2600, AckResult.CLAMPED)
    assert np.all(np.abs(np.array(w0) - 1000) <= 0.25) and np.all(np.abs(np.array(w1) - 2000) <= 0.25)
    # 0 turns an output off.
    w0, w1 = command(0, 1300)
    assert w0 == [] and np.all(np.abs(np.array(w1) - 1300) <= 0.25)

    # Host silence: only reading, nothing sent. Both outputs park at 1500 µs.
    ack = src.set_servos(1250, 1750)
    t_last = ack.t_us * 1e-6 + origin
    read_for(src, 0.8)
    sim.wait_sim_time(t_last + 0.7)
    before = widths_after(sim, 0, t_last + 0.021, t_last + 0.49)
    assert before and np.all(np.abs(np.array(before) - 1250) <= 0.25)
    parked = [(rise, w) for rise, w in sim.pulses(0) if rise > t_last and abs(w - 1500) <= 0.25]
    assert parked, "servo 0 never parked"
    latency = parked[0][0] - t_last
    assert 0.50 <= latency <= 0.53, latency
    w1 = widths_after(sim, 1, parked[0][0] + 0.021)
    assert w1 and np.all(np.abs(np.array(w1) - 1500) <= 0.25), w1
    st = src.request_status()
    assert st.flags & 0x01 and st.servo_us == (1500, 1500)
    # A new SET_SERVOS unparks.
    src.set_servos(1600, 1400)
    assert not (src.request_status().flags & 0x01)


# --------------------------------------------------------------------------- TWI faults


def _fault_run(simulator, tapped_source, read_until, inject):
    sim = simulator()
    src, tap = tapped_source(sim.port, info_timeout=30.0)
    origin = sim.device_clock_origin
    read_until(src, sim, sim.sim_time + 0.4)
    n_before = len(device_samples(tap))
    inject(sim)
    read_until(src, sim, sim.sim_time + 1.6)
    st = src.request_status()
    frames = device_samples(tap)
    return sim, src, tap, st, frames, n_before, origin


def test_twi_nack_fault_is_counted_and_recovered_without_reset(simulator, tapped_source, read_until):
    sim, src, tap, st, frames, n_before, origin = _fault_run(
        simulator, tapped_source, read_until, lambda s: s.inject_nack(0.3)
    )
    assert n_before >= 40  # streaming before the fault
    fault = [t for name, t, _ in sim.events if name == "fault-nack"]
    assert len(fault) == 1
    t_fault = fault[0]
    # Counted: failed transactions, and at least one bus recovery.
    assert st.twi_errors >= 3 and st.twi_recoveries >= 1
    assert st.dropped_samples >= 3 and not (st.flags & 0x04)
    assert any(s.flags & 0x02 for s in statuses(tap) + [st]), "no STATUS reported the recovery"
    # The sensor was re-initialised (a second DEVICE_RESET) after the fault ended ...
    resets = [t for name, t, _ in sim.events if name == "sensor-reset"]
    assert len(resets) >= 2 and resets[-1] >= t_fault + 0.3
    # ... and samples came back at 200 Hz, with no MCU reset (no watchdog, no reboot INFO).
    after = [f.t_us * 1e-6 + origin for f in frames if f.t_us * 1e-6 + origin > resets[-1]]
    assert len(after) > 100
    assert np.all(np.abs(np.diff(np.array(after)) - 0.005) <= 6e-6)
    gap = [f.t_us * 1e-6 + origin for f in frames]
    assert max(np.diff(gap)) >= 0.3  # nothing was faked during the fault
    assert sim.resets == [] and src.device_resets == 0
    assert src.counters.crc_errors == 0
    assert src.counters.dropped >= 3  # the device's dropped samples reach the host


def test_hung_bus_times_out_is_counted_and_recovers_while_the_host_is_served(
    simulator, tapped_source, read_until
):
    sim = simulator()
    src, tap = tapped_source(sim.port, info_timeout=30.0)
    origin = sim.device_clock_origin
    read_until(src, sim, sim.sim_time + 0.3)
    sim.inject_hang(0.6)  # SCL held low: TWINT never comes, the step timeouts fire
    read_until(src, sim, sim.sim_time + 0.2)
    # The main loop is not stuck in the bus: commands are answered during the hang.
    during = src.request_status()
    assert during.twi_errors >= 3 and during.flags & 0x04  # sensor fault reported
    t_hang = next(t for name, t, _ in sim.events if name == "fault-hang")
    t_ack = during.t_us * 1e-6 + origin
    assert t_hang < t_ack < t_hang + 0.6
    read_until(src, sim, t_hang + 1.6)
    st = src.request_status()
    assert st.twi_recoveries >= 1 and not (st.flags & 0x04)
    after = [f for f in device_samples(tap) if f.t_us * 1e-6 + origin > t_hang + 1.0]
    assert len(after) > 50
    assert sim.resets == [] and src.device_resets == 0


def test_without_a_sensor_the_board_reports_the_fault_and_still_drives_servos(
    simulator, tapped_source, read_until
):
    sim = simulator(sensor=False)
    src, tap = tapped_source(sim.port, info_timeout=30.0)
    info = src.device_info
    assert info.chip_id == 0 and info.flags & 0x04 and src.info.extra["sensor_fault"]
    read_until(src, sim, sim.sim_time + 0.8)
    st = src.request_status()
    assert st.flags & 0x04 and st.twi_errors >= 2 and st.twi_recoveries >= 2  # retried
    assert device_samples(tap) == []
    assert src.set_servos(1400, 1600).result == AckResult.ACCEPTED
    assert src.request_status().servo_us == (1400, 1600)


@pytest.mark.slow
def test_stuck_sda_is_cleared_by_clocking_scl_and_the_sensor_comes_back(simulator, tapped_source, read_until):
    sim, src, tap, st, frames, n_before, origin = _fault_run(
        simulator, tapped_source, read_until, lambda s: s.inject_stuck_sda(5)
    )
    assert n_before >= 40
    names = [name for name, _, _ in sim.events]
    assert "fault-stuck" in names and "sda-released" in names, names
    t_released = next(t for name, t, _ in sim.events if name == "sda-released")
    t_stuck = next(t for name, t, _ in sim.events if name == "fault-stuck")
    assert 0 < t_released - t_stuck < 0.1  # three failed reads, then the bus clear
    assert st.twi_errors >= 3 and st.twi_recoveries >= 1
    after = [f for f in frames if f.t_us * 1e-6 + origin > t_released + 0.1]
    assert len(after) > 100
    assert sim.resets == [] and src.device_resets == 0


# --------------------------------------------------------------------------- watchdog


@pytest.mark.slow
def test_watchdog_resets_a_hung_main_loop_and_the_host_carries_on(simulator, tapped_source, read_until):
    # The test build hangs its main loop (interrupts still on) on host frame 0x7E.
    sim = simulator(test_hooks=True)
    src, tap = tapped_source(sim.port, info_timeout=30.0)
    assert src.device_info.reset_cause & 0x01  # power-on at the start
    read_until(src, sim, sim.sim_time + 0.3)
    # Through the host's own port: opening a second one flushes the pty's input queue
    # (pyserial's open does), which could cut a frame the host has half read.
    tap.write(encode_raw(0x7E, 1, 0))
    t_hang = sim.sim_time
    read_until(src, sim, t_hang + 1.2)
    assert len(sim.resets) == 1
    # WDTO_250MS: the nominal period on a 5 V part is 0.25 s (datasheet Table 10-3).
    assert 0.2 < sim.resets[0] - t_hang < 0.45
    assert src.device_resets == 1
    assert src.device_info.reset_cause & 0x08, src.device_info  # WDRF: watchdog reset
    # After the reset: boot INFO, sensor brought up again, samples at 200 Hz again.
    assert sim.device_clock_origin > sim.resets[0]
    boot = next(i for i, f in enumerate(tap.frames) if isinstance(f, Info) and f.reset_cause & 0x08)
    assert tap.frames[boot].seq == 0  # a fresh seq counter
    after = [f.t_us for f in tap.frames[boot:] if isinstance(f, Sample6)]
    assert len(after) > 50
    assert np.all(np.abs(np.diff(after) - 5000) <= 6)
    assert src.counters.crc_errors == 0
