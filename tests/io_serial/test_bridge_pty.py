"""The real pyserial against the simulated bridge board on a pseudo-terminal."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import serial

from gimbalkit.devices import open_source
from gimbalkit.devices.bridge.protocol import (
    Ack,
    AckResult,
    FrameDecoder,
    SetRate,
    encode_frame,
    encode_raw,
)
from gimbalkit.devices.bridge.source import (
    BridgeCommandError,
    BridgeError,
    BridgeSource,
    BridgeTimeoutError,
)
from gimbalsim.serial_imu import Faults


def check_lossless(sim, src, samples, seconds):
    seqs = np.array([s.seq for s in samples])
    t = np.array([s.t for s in samples])
    # Sample seqs only skip where INFO/STATUS frames went (STATUS once per second).
    gaps = np.diff(seqs)
    assert set(gaps.tolist()) <= {1, 2}, f"seq gaps {sorted(set(gaps.tolist()))}"
    assert (gaps == 2).sum() <= seconds + 1, f"{(gaps == 2).sum()} frames between samples"
    # Nothing lost on the link. The simulated board itself loses samples only if its
    # thread is starved for longer than its FIFO (85 ms) on a crowded machine; how many
    # is up to the scheduler, but they are reported by its STATUS and must be exactly
    # what the source counts.
    late = sim.tally.since(sim.boot_tally).late
    assert src.counters.dropped == late
    assert src.counters.crc_errors == 0 and src.decoder.counters.rejected == 0
    # Mapped times never decrease (DeviceClockMapper's contract: a causality clamp may
    # hold one sample's time, which a scheduling stall can trigger).
    assert np.all(np.diff(t) >= 0)
    return len(samples)


def drain(src, sim, quiet_s=0.3):
    """Read until the paused board has nothing queued and nothing came for ``quiet_s``."""
    out = []
    while (batch := src.read(quiet_s)) or sim.pending_bytes:
        out += batch
    return out


def run_lossless(make_sim, read_for, seconds):
    sim = make_sim(rate_hz=1000)
    with BridgeSource(sim.port, command_timeout=30.0) as src:  # generous: a starved twin answers late
        assert src.info.chip == "MPU-6050" and src.info.rate_hz == 1000
        samples = read_for(src, seconds)
        sim.pause()
        samples += drain(src, sim)
        src.request_status()  # the board's own drop count, up to date
        sent = sim.tally.since(sim.boot_tally).samples
        late = sim.tally.since(sim.boot_tally).late
    n = check_lossless(sim, src, samples, seconds + 1)
    # Every sample the board sent arrived, none twice; with those it lost to a starved
    # thread (counted above), it took one per millisecond of the read.
    assert n == sent, (n, sent, src.counters, src.decoder.counters, sim.tally)
    assert n + late >= 0.9 * 1000 * seconds
    return n


def test_1khz_for_2s_without_loss(make_sim, read_for):
    run_lossless(make_sim, read_for, 2.0)


@pytest.mark.slow
def test_1khz_for_10s_without_loss(make_sim, read_for):
    run_lossless(make_sim, read_for, 10.0)


def test_samples_are_scaled_to_si(make_sim, read_for):
    sim = make_sim(rate_hz=500, motion="still", noise=False)
    with BridgeSource(sim.port, command_timeout=30.0) as src:  # generous: a starved twin answers late
        s = read_for(src, 0.3)[-1]
    # +1 g on z = 4096 counts at ±8 g → 9.80665 m/s²; 25 °C = (25 − 36.53)·340 counts.
    np.testing.assert_allclose(s.acc, [0, 0, 9.80665])
    np.testing.assert_allclose(s.gyr, [0, 0, 0])
    assert s.temp == pytest.approx(25.0, abs=1 / 340)
    assert s.mag is None
    assert src.info.ranges["gyr"] == pytest.approx(np.deg2rad(32768 / 16.4))


def test_magnetometer_frames(make_sim, read_for):
    sim = make_sim(rate_hz=200, motion="still", noise=False, with_mag=True)
    with BridgeSource(sim.port, command_timeout=30.0) as src:  # generous: a starved twin answers late
        s = read_for(src, 0.3)[-1]
        assert src.info.extra["has_mag"]
    np.testing.assert_allclose(s.mag, [0.0, 20.0, -44.0], atol=0.15)


def test_faults_are_all_counted_and_resync_is_immediate(make_sim, stop_faults_and_settle):
    sim = make_sim(rate_hz=1000, seed=7, faults=Faults(corrupt_rate=0.02, drop_rate=0.02))
    with BridgeSource(sim.port, command_timeout=30.0) as src:  # generous: a starved twin answers late
        # Until the board has made 2000 frames (2 s at its pace), however long a starved
        # simulator thread takes (it made 588 in 2 s once, under load).
        got = []
        deadline = time.monotonic() + 120.0
        while sim.tally.since(sim.boot_tally).frames < 2000:
            assert time.monotonic() < deadline, sim.tally
            got += src.read(0.1)
        injected, more = stop_faults_and_settle(sim, src)
        sim.pause()  # no sample comes due late between the STATUS and the tally
        src.request_status()
        late = sim.tally.since(sim.boot_tally).late  # board starved on a crowded machine
    assert injected.corrupted > 10 and injected.dropped > 10
    c = src.counters
    assert c.crc_errors == injected.corrupted == src.decoder.counters.crc
    # A corrupted frame is a lost frame too; a frame lost to slow resync would show here.
    assert c.dropped == injected.dropped + injected.corrupted + late
    assert len(got) + len(more) > 1500


def test_bursts_are_smoothed_by_the_clock_mapping(make_sim):
    # 2000 ppm (a ceramic resonator's order): the drift estimate from ~2.5 s of host
    # arrival times is off by a few hundred ppm when the machine is loaded (it read -604
    # for -400 once), small against this drift.
    sim = make_sim(rate_hz=1000, faults=Faults(burst_ms=16), drift_ppm=2000, record_truth=True)
    with BridgeSource(sim.port, command_timeout=30.0) as src:  # generous: a starved twin answers late
        # Until the board has sent 200 bursts (3.2 s at its pace), however long a starved
        # simulator thread takes for them (it sent 35 in 3.5 s once, under load).
        samples = []
        deadline = time.monotonic() + 120.0
        while sim.tally.since(sim.boot_tally).bursts < 200:
            assert time.monotonic() < deadline, sim.tally
            samples += src.read(0.1)
        truth = dict(sim.truth)
        sim.pause()  # no sample comes due late between the STATUS and the tally
        src.request_status()
    since = sim.tally.since(sim.boot_tally)
    assert src.counters.dropped == since.late and since.bursts >= 200
    late = [s for s in samples if s.t > samples[0].t + 2.0]  # the estimate has settled
    t = np.array([s.t for s in late])
    true_t = np.array([truth[s.seq] for s in late])
    # Pairs of samples taken one period apart. Not "seq differs by 1": seq counts frames,
    # so it skips at each STATUS frame and does not skip where the simulator's loop
    # stalled past its FIFO and samples were lost (counted as late, checked above).
    dt = np.diff(t)[np.abs(np.diff(true_t) - 0.001) < 1e-6]
    # The input arrives 16 samples at a time; the mapped times are evenly spaced...
    # (unsmoothed, 15 of 16 steps would be ~0 and one 16 ms: a std of ~4 ms)
    assert dt.std() < 1e-4 and abs(np.median(dt) - 0.001) < 2e-6
    # ...and follow the simulator's true data-ready times to within its transfer delay.
    err = t - true_t
    assert np.all(err >= -1e-4) and err.max() < 0.003
    assert src.clock_map.drift == pytest.approx(-2000e-6, abs=600e-6)


def test_reset_mid_stream(make_sim, read_for_simulated):
    # On simulated time (fast-forward): the times asserted below are the twin's and the
    # source's, both on the twin's clock, whatever the machine's load.
    sim = make_sim(rate_hz=500, faults=Faults(reset_at=[0.7]), record_truth=True, fast_forward=True)
    with BridgeSource(sim.port, clock=sim.clock) as src:
        samples = read_for_simulated(src, sim, 1.5)
        truth = dict(sim.truth)
        src.request_status()
    assert sim.tally.resets == 3  # power-on, the open's DTR reset, the one mid-stream
    assert src.device_resets == 1
    assert src.counters.crc_errors <= 1  # the frame the reset cut short
    assert src.counters.dropped == sim.tally.since(sim.boot_tally).late
    assert src.info.extra["reset_cause"] == 0x02
    t = np.array([s.t for s in samples])
    # Non-decreasing: with no arrival jitter at all (simulated time) a re-fit of the clock
    # mapping may hold one sample's time (strictly increasing times under real-time
    # jitter are checked by the lossless tests).
    assert np.all(np.diff(t) >= 0)
    cut = int(np.argmax(np.diff(t)))
    # Silent for the boot delay (50 ms), then samples again: the lower bound is the
    # check; the upper one allows the twin's steps taken while the client processed a
    # read (fast-forward waits for the client to read, not to process: 184 ms once).
    assert 0.05 <= np.diff(t)[cut] < 0.5
    after = samples[cut + 1 :]
    # About 0.8 s at 500 Hz after the reset: every sample the board made is either here or
    # counted as dropped (a client starved while the twin runs ahead loses FIFO samples,
    # 136 once under two CPU burners), and enough arrive for the clock check below.
    assert len(after) + src.counters.dropped > 300 and len(after) > 120
    err = np.array([s.t - truth[s.seq] for s in after[100:]])
    # The clock mapping restarted: the old one would put these samples about 0.7 s early
    # (the device clock restarts at 0). Late by at most the twin's steps taken while the
    # client was reading (fast-forward does not wait for the client to *process* a read):
    # 34 ms once, under load.
    assert np.all(err > -1e-4) and err.max() < 0.1


def test_reconnect_after_the_port_vanishes(make_sim, read_for):
    sim = make_sim(rate_hz=500, faults=Faults(vanish_at=[0.6], vanish_for=0.5))
    with BridgeSource(sim.port, reconnect_interval=0.05) as src:
        samples = read_for(src, 2.0)
    assert sim.tally.vanishes == 1
    assert src.counters.reconnects == 1
    assert src.counters.bus_errors >= 1
    t = np.array([s.t for s in samples])
    gap = np.diff(t).max()
    assert 0.4 < gap < 1.2  # the half second away, then samples again
    assert (t > t[np.argmax(np.diff(t))] + 0.1).sum() > 100


def test_board_that_does_not_reset_is_asked_for_info(make_sim):
    sim = make_sim(rate_hz=200, reset_on_open=False)
    time.sleep(0.2)  # its boot INFO went out before anybody listened
    t0 = time.monotonic()
    with BridgeSource(sim.port, command_timeout=30.0) as src:  # generous: a starved twin answers late
        assert src.device_info is not None and src.device_info.rate_hz == 200
    assert time.monotonic() - t0 >= BridgeSource.INFO_REQUEST_AFTER_S


def test_silent_port_times_out_with_a_clear_error():
    master, slave = os.openpty()
    try:
        path = os.ttyname(slave)
        with pytest.raises(BridgeTimeoutError, match=rf"{path}: no INFO frame .*0\.6 s"):
            BridgeSource(path, info_timeout=0.6).open()
    finally:
        os.close(slave)
        os.close(master)


def test_missing_port_names_it():
    with pytest.raises(BridgeError, match="cannot open serial port '/dev/nonexistent-imu'"):
        BridgeSource("/dev/nonexistent-imu").open()


def test_commands_and_their_replies(make_sim, read_for_simulated):
    # Fast-forward: the board's 500 ms host-silence limit, the command timeouts and the
    # rates below are all on the twin's clock, so a starved client is never "silent".
    sim = make_sim(rate_hz=1000, fast_forward=True)
    with BridgeSource(sim.port, baud=1000000, clock=sim.clock) as src:
        assert src.set_rate(300).rate_hz == 333  # 1 kHz / (1 + 2): the divider's rate
        assert src.set_rate(150).rate_hz == 142  # divider 6 (nearest), integer part
        info = src.set_rate(5000)  # over the link budget: clamped
        assert info.rate_hz == 1000
        assert src.set_rate(200).rate_hz == 200
        read_for_simulated(src, sim, 0.2)
        t = np.array([s.t for s in read_for_simulated(src, sim, 0.5)])
        assert np.median(np.diff(t)) == pytest.approx(0.005, rel=0.01)
        assert src.set_servos(1500, 1600).result == AckResult.ACCEPTED
        assert src.set_servos(1500, 3000).result == AckResult.CLAMPED
        st = src.request_status()
        assert st.servo_us == (1500, 2000) and not st.flags & 1  # limits 1000…2000 µs
        assert src.request_info().chip_id == 0x68
        read_for_simulated(src, sim, 0.7)  # host silence > 500 ms parks the servos
        st = src.request_status()
        assert st.flags & 1 and st.servo_us == (1500, 1500)


def test_device_refuses_bad_commands(make_sim):
    """The simulated firmware's ACK results for bad commands (what the C firmware must do)."""
    sim = make_sim(rate_hz=100)
    with serial.Serial(sim.port, 1_000_000, timeout=0.05) as port:
        time.sleep(0.1)
        port.write(encode_frame(SetRate(seq=40, rate_hz=0)))
        port.write(encode_raw(0x21, 41, 0, b"\x55"))  # REQUEST_INFO with a payload
        port.write(encode_raw(0x7E, 42, 0, b""))  # unknown type
        dec = FrameDecoder(synced=False)
        acks = {}
        end = time.monotonic() + 1.0
        while len(acks) < 3 and time.monotonic() < end:
            for f in dec.feed(port.read(4096)):
                if isinstance(f, Ack):
                    acks[f.cmd_seq] = (f.cmd_type, f.result)
    assert acks == {
        40: (0x20, AckResult.BAD_VALUE),
        41: (0x21, AckResult.BAD_LENGTH),
        42: (0x7E, AckResult.UNKNOWN_TYPE),
    }


def test_rejected_command_raises(make_sim):
    sim = make_sim(rate_hz=100)
    with BridgeSource(sim.port, command_timeout=30.0) as src:  # generous: a starved twin answers late
        with pytest.raises(BridgeCommandError, match="SET_RATE.*bad value"):
            src._command(lambda seq: SetRate(seq=seq, rate_hz=0), 1.0)


def test_commands_survive_a_lossy_line(make_sim):
    # Fast-forward time: the twin waits for the client to read; still, a command lost on
    # this line leaves the board without host bytes, which it takes for host silence after
    # 500 ms and parks its servos (flag 0x01). That is the board right, not a lost
    # command: the command is sent again then, within a deadline.
    sim = make_sim(rate_hz=500, seed=11, faults=Faults(drop_rate=0.3, corrupt_rate=0.1), fast_forward=True)
    with BridgeSource(sim.port, info_timeout=5.0, command_timeout=3.0, clock=sim.clock) as src:
        for rate in (200, 250, 500):
            assert src.set_rate(rate).rate_hz == rate
            deadline = time.monotonic() + 60.0
            while True:
                assert src.set_servos(1000 + rate, 2000).result == AckResult.ACCEPTED
                st = src.request_status()
                if not st.flags & 0x01:
                    break
                assert time.monotonic() < deadline, "parked for host silence again and again"
            assert st.servo_us == (1000 + rate, 2000)
        assert src.counters.dropped > 0


def test_command_timeout_names_the_command():
    master, slave = os.openpty()
    try:
        src = BridgeSource(os.ttyname(slave))
        src._ser = serial.Serial(os.ttyname(slave), 1_000_000, timeout=0)
        src._opened = True
        with pytest.raises(BridgeTimeoutError, match=r"no ACK to SET_SERVOS \(sent \d+ times"):
            src.set_servos(1500, 1500, timeout=0.3)
        src.close()
    finally:
        os.close(slave)
        os.close(master)


def test_clock_wrap_end_to_end(make_sim, read_for_simulated):
    # Simulated time (fast-forward): a starved twin thread on a loaded machine would lose
    # samples and leave a gap that is not the wrap's.
    sim = make_sim(rate_hz=1000, clock_start_us=2**32 - 300_000, fast_forward=True)  # wraps 0.3 s after boot
    with BridgeSource(sim.port, clock=sim.clock) as src:
        samples = read_for_simulated(src, sim, 0.8)
        assert src.counters.dropped == 0
    t = np.array([s.t for s in samples])
    assert t[-1] - t[0] > 0.5  # across the wrap (0.3 s after boot)
    assert src.device_resets == 0
    # No jump: a wrap taken for a reset or a 4295 s step would show here (a starved twin
    # may leave a gap of some ms, not more).
    assert np.all(np.diff(t) >= 0) and np.diff(t).max() < 0.05


def test_uri_options_are_checked():
    with pytest.raises(ValueError, match="unknown parameter 'bogus'"):
        open_source("serial:/dev/ttyUSB0?bogus=1")
    with pytest.raises(ValueError, match="needs a port"):
        open_source("serial:")
    src = open_source("serial:/dev/ttyUSB0?baud=115200&rate=200&reconnect=0")
    assert (src.port, src.baud, src.rate_hz, src.reconnect) == ("/dev/ttyUSB0", 115200, 200, False)


def test_cli_prints_the_port_first_and_exits_cleanly_on_sigterm():
    proc = subprocess.Popen(
        [sys.executable, "-m", "gimbalsim", "serial-imu", "--rate", "250"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        port = proc.stdout.readline().strip()
        assert port.startswith("/dev/pts/")
        with BridgeSource(port) as src:
            assert src.info.rate_hz == 250
            deadline = time.monotonic() + 30.0  # generous: the twin is another process
            while not src.read(0.5):
                assert time.monotonic() < deadline, "no sample from the twin in 30 s"
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == 0
        assert "frames" in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_board_losing_samples_in_a_stall_reports_them(make_sim):
    """A board loop that falls behind by more than its FIFO loses the oldest samples;
    the next STATUS reports them and the source adds them to `dropped`."""
    from gimbalsim.serial_imu import FIFO_SAMPLES, motion_still

    stalled = []

    def motion(t):
        # 400 samples into the connection (not 0.4 s after the start: on a loaded
        # machine the open may take longer, and a stall before the open's reset is
        # forgotten with the board's counters)
        if not stalled and sim.client_connected and sim.tally.since(sim.boot_tally).samples > 400:
            stalled.append(t)
            time.sleep(0.3)  # 300 samples come due at 1 kHz
        return motion_still(t)

    sim = make_sim(rate_hz=1000, motion=motion)
    with BridgeSource(sim.port, command_timeout=30.0) as src:  # a starved twin answers late
        deadline = time.monotonic() + 120.0
        while not stalled or sim.tally.since(sim.boot_tally).samples < 1800:  # a STATUS follows
            assert time.monotonic() < deadline, sim.tally
            src.read(0.1)
        sim.pause()  # no more samples: none can come due late after the STATUS below
        src.request_status()
        late = sim.tally.since(sim.boot_tally).late
    assert stalled and late > 300 - FIFO_SAMPLES - 50
    assert src.counters.dropped == late
    assert src.device_status.dropped_samples == late


def test_motion_from_the_motion_model_loops_without_a_jump():
    from gimbalsim.motion import Rest, Turn, scripted_motion
    from gimbalsim.serial_imu import TrajectoryMotion

    traj = scripted_motion([Rest(0.2), Turn(axis=(0, 0, 1), angle=1.0, duration=1.0)], rate=100.0)
    m = TrajectoryMotion(traj)
    period = 2 * len(traj) / 100.0
    # Orientation from integrating the played-back rate matches the played-back quaternion
    # across the turn-around and the loop point.
    yaw = np.array([2 * np.arctan2(m(k / 100).q[3], m(k / 100).q[0]) for k in range(500)])
    rate_z = np.array([m(k / 100).gyr[2] for k in range(500)])
    integrated = yaw[0] + np.concatenate([[0], np.cumsum((rate_z[1:] + rate_z[:-1]) / 2) / 100])
    assert np.abs(integrated - yaw).max() < 0.02
    np.testing.assert_allclose(m(0.0).q, m(period).q)


def test_random_mems_motion_streams(make_sim, read_for):
    sim = make_sim(rate_hz=200, motion="random-mems", seed=2)
    with BridgeSource(sim.port, command_timeout=30.0) as src:  # generous: a starved twin answers late
        samples = read_for(src, 0.5)
    acc = np.array([s.acc for s in samples])
    assert len(samples) > 50
    assert np.linalg.norm(acc, axis=1).mean() == pytest.approx(9.81, abs=0.5)


def test_reopening_the_port_resets_the_board_again(make_sim, read_for):
    sim = make_sim(rate_hz=500)
    for _ in range(2):
        with BridgeSource(sim.port, command_timeout=30.0) as src:  # generous: a starved twin answers late
            # A fresh boot by the open's DTR reset: its clock restarted (the INFO is the
            # boot one, seq 0, or, when a slow open flushed that, the answer to the
            # source's REQUEST_INFO half a second later: seq 228 once).
            assert src.device_info.reset_cause == 0x02 and src.device_info.t_us < 2_000_000
            got = []
            deadline = time.monotonic() + 30.0  # generous: the count, not the time, matters
            while len(got) <= 100:
                assert time.monotonic() < deadline
                got += src.read(0.1)
            sim.pause()  # then the board's own drop count is final
            src.request_status()
            late = sim.tally.since(sim.boot_tally).late  # a starved twin thread's loss
            assert src.counters.crc_errors == 0 and src.counters.dropped == late
        # The board must see the port closed before the reopen (a faster one goes unseen).
        deadline = time.monotonic() + 30.0
        while sim.client_connected:
            assert time.monotonic() < deadline
            time.sleep(0.005)
        sim.resume()
    assert sim.tally.resets == 3  # power-on, then one per open (DTR)


def test_vanished_port_without_reconnect_raises(make_sim, read_for):
    # 2 s after the twin's start, so the open is done first however slow the machine
    # (at 0.4 s, the port once vanished during the open); read until it goes, up to 60 s.
    sim = make_sim(rate_hz=200, faults=Faults(vanish_at=[2.0], vanish_for=60.0))
    with BridgeSource(sim.port, reconnect=False) as src:
        with pytest.raises(BridgeError, match="serial port lost"):
            read_for(src, 60.0)
        assert src.counters.bus_errors == 1
