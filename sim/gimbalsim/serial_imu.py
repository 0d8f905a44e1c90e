"""A simulated serial IMU on a pseudo-terminal: the firmware bridge board, or a WitMotion.

The real ``pyserial`` opens :attr:`SerialIMUSimulator.port` like any serial device and
cannot tell it from hardware:

* **bridge** (default): behaves as ``firmware_bridge`` does (``PROTOCOL.md``): boots with a
  0x00 then INFO (``seq`` 0), streams SAMPLE6 (or SAMPLE9 with ``with_mag``) at the rate
  with data-ready timestamps from its own microsecond clock, STATUS once per second,
  answers SET_RATE / REQUEST_INFO / SET_SERVOS / REQUEST_STATUS with ACK (+ INFO / STATUS),
  parks the servos after 500 ms of host silence, and resets when the port is opened (the
  DTR line of an Uno-class board), which is detected as the pty's slave side going from
  closed to open (a close and reopen within one simulator loop, about a millisecond, is
  not seen: the board then behaves as one with its DTR reset disabled).
* **wit**: WitMotion 11-byte 0x55 packets (0x51 acceleration, 0x52 angular rate,
  0x53 angle, 0x54 magnetometer, 0x59 quaternion) at the rate; no commands, no reset.

Faults (:class:`Faults`): corrupted bytes, dropped frames, bursty delivery, resets and a
vanishing port (the pty closes and a new one appears behind the same symlink, as a USB
serial adapter that is unplugged and plugged in again reappears under
``/dev/serial/by-id/``). :attr:`SerialIMUSimulator.tally` counts every injected fault so
tests can check that the receiver counted each one.

In-process use::

    with SerialIMUSimulator(rate_hz=1000) as sim:
        src = BridgeSource(sim.port)
        ...

Command line: ``python -m gimbalsim serial-imu --rate 1000`` prints the port path as its
first line and streams until SIGTERM / SIGINT.
"""

from __future__ import annotations

import argparse
import dataclasses
import errno
import fcntl
import math
import os
import select
import signal
import struct
import sys
import tempfile
import termios
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from gimbalkit.devices.bridge.protocol import (
    INFO_HAS_MAG,
    INFO_HAS_SERVOS,
    STATUS_SERVOS_PARKED,
    Ack,
    AckResult,
    FrameDecoder,
    FrameError,
    FrameType,
    Info,
    RequestInfo,
    RequestStatus,
    Sample6,
    Sample9,
    SetRate,
    SetServos,
    Status,
    UnknownFrame,
    encode_frame,
)
from gimbalkit.devices.witmotion import encode_packet
from gimbalkit.quat import from_axis_angle_s
from gimbalsim.imu_model import SensorErrors

G0 = 9.80665
DEG = math.pi / 180.0

# MPU-6050 configuration the simulated firmware reports (PROTOCOL.md INFO table):
# ±8 g = 4096 LSB/g (ACCEL_CONFIG AFS_SEL 2), ±2000 °/s = 16.4 LSB/(°/s) (GYRO_CONFIG 3).
ACC_LSB_PER_G = 4096
GYR_LSB_PER_DPS_X10 = 164
#: Simulated magnetometer (SAMPLE9): AK8963-like 0.15 µT/LSB → 6.67 LSB/µT.
MAG_LSB_PER_UT_X100 = 667
FW_VERSION = (1, 0, 0)
#: MCUSR bits (ATmega328P datasheet §15.9.1): PORF 0, EXTRF 1.
RESET_POWER_ON, RESET_EXTERNAL = 0x01, 0x02
SENSOR_BASE_HZ = 1000  # MPU-6050 output rate with the DLPF on (register map §4.2)
HOST_TIMEOUT_S = 0.5  # PROTOCOL.md: host-silence timeout default 500 ms
# Servo limits and safe pulse: firmware_bridge/avr/board.h defaults.
SERVO_LIMITS_US = (1000, 2000)
SERVO_SAFE_US = 1500
TX_BUFFER_LIMIT = 64 * 1024  # bytes the simulated link may hold before frames overrun
#: Samples the board can fall behind before it loses the oldest (the MPU-6050's 1024-byte
#: FIFO holds 85 accelerometer + gyroscope samples of 12 bytes; register map §4.17).
FIFO_SAMPLES = 85

# MPU-6000/6050 product specification rev. 3.4, Tables 6.1/6.2: gyro rate noise spectral
# density 0.005 °/s/√Hz, accelerometer 400 µg/√Hz.
GYRO_NOISE_DPS_RTHZ = 0.005
ACC_NOISE_G_RTHZ = 400e-6

# WitMotion scales (WitMotion WT901 manual): acc /32768·16 g,
# gyro /32768·2000 °/s, angle /32768·180°, quaternion /32768.
WIT_HEADER = 0x55
WIT_ACC, WIT_GYR, WIT_ANGLE, WIT_MAG, WIT_QUAT = 0x51, 0x52, 0x53, 0x54, 0x59
#: Magnetometer scale this simulator uses for 0x54 packets (the real scale depends on the
#: WitMotion model and is not in our reference): µT per count.
WIT_SIM_MAG_UT_PER_LSB = 0.1


# --------------------------------------------------------------------------- motion

#: World magnetic field used by the built-in motions, ENU, µT (about mid-Europe).
MAG_WORLD_ENU = np.array([0.0, 20.0, -44.0])


@dataclass(frozen=True)
class TrueState:
    """What an ideal IMU would measure at one instant (sensor frame, SI).

    Attributes
    ----------
    gyr : ndarray (3,)
        Angular rate, rad/s.
    acc : ndarray (3,)
        Specific force, m/s² (+g on the up axis at rest).
    mag : ndarray (3,)
        Magnetic field, µT.
    q : ndarray (4,)
        Orientation sensor-to-world [w, x, y, z] (ENU).
    """

    gyr: np.ndarray
    acc: np.ndarray
    mag: np.ndarray
    q: np.ndarray


def _yaw_state(yaw: float, yaw_rate: float) -> TrueState:
    # Rotation about world up only: gravity stays on the sensor z axis; the field turns.
    c, s = math.cos(yaw), math.sin(yaw)
    m = MAG_WORLD_ENU
    mag = np.array([c * m[0] + s * m[1], -s * m[0] + c * m[1], m[2]])
    q = np.array(from_axis_angle_s((0.0, 0.0, 1.0), yaw))
    return TrueState(np.array([0.0, 0.0, yaw_rate]), np.array([0.0, 0.0, G0]), mag, q)


def motion_still(t: float) -> TrueState:
    """Flat and still: the identity orientation."""
    return _yaw_state(0.0, 0.0)


def motion_yaw_sine(t: float) -> TrueState:
    """Yaw oscillating ±57° at 0.25 Hz about the vertical (peak rate 90 °/s)."""
    w = 2 * math.pi * 0.25
    amp = 90 * DEG / w
    return _yaw_state(amp * math.sin(w * t), amp * w * math.cos(w * t))


def motion_spin(t: float) -> TrueState:
    """Constant 30 °/s yaw rotation about the vertical."""
    rate = 30 * DEG
    return _yaw_state(rate * t, rate)


class TrajectoryMotion:
    """Endless motion from a finite :class:`gimbalsim.motion.Trajectory`, as ``f(t)``.

    The trajectory is played forwards then backwards (time reversal keeps it a valid
    motion: the orientation retraces its path, the body rate changes sign, the specific
    force and the field are unchanged), so it loops with no jump. With an ``imu`` model
    (:class:`gimbalsim.imu_model.ImuModel`) the readings carry its errors (noise, bias and
    its random walk, scale, quantisation, saturation) and :attr:`measured` is True.

    Parameters
    ----------
    traj : gimbalsim.motion.Trajectory
    imu : gimbalsim.imu_model.ImuModel or None
    """

    def __init__(self, traj, imu=None) -> None:
        from gimbalsim.motion import Trajectory

        def both(x, sign=1.0):
            return np.concatenate([x, sign * x[::-1]])

        n = len(traj)
        looped = Trajectory(
            t=np.arange(2 * n) / traj.rate,
            quat=both(traj.quat),
            gyr=both(traj.gyr, -1.0),
            acc=both(traj.acc),
            mag=both(traj.mag),
            pos=both(traj.pos),
            at_rest=both(traj.at_rest),
            mag_disturbed=both(traj.mag_disturbed),
            rate=traj.rate,
            earth_field=traj.earth_field,
            gravity=traj.gravity,
        )
        self.rate = traj.rate
        self.quat = looped.quat
        self.measured = imu is not None
        if imu is not None:
            m = imu.measure(looped)
            self.gyr, self.acc, self.mag = m.gyr, m.acc, m.mag
        else:
            self.gyr, self.acc, self.mag = looped.gyr, looped.acc, looped.mag

    def __call__(self, t: float) -> TrueState:
        k = int(round(t * self.rate)) % len(self.quat)
        return TrueState(self.gyr[k], self.acc[k], self.mag[k], self.quat[k])


def _random(rate: float, seed: int, errors: bool):
    from gimbalsim.imu_model import ImuModel
    from gimbalsim.motion import random_motion

    traj = random_motion(60.0, min(max(rate, 100.0), 1000.0), seed=seed)
    return TrajectoryMotion(traj, ImuModel.typical_mems(seed) if errors else None)


#: Built-in motions (``--motion NAME``): ``f(t) -> TrueState``. ``random`` and
#: ``random-mems`` come from :mod:`gimbalsim.motion` (60 s of smooth random rotation with
#: rests, looped), the latter with :meth:`gimbalsim.imu_model.ImuModel.typical_mems`
#: sensor errors instead of plain white noise; ``tumble`` is
#: :func:`gimbalsim.motion.calibration_dance` (15 still poses joined by turns, 49.9 s, looped).
MOTIONS: dict[str, Callable[[float], TrueState]] = {
    "still": motion_still,
    "yaw-sine": motion_yaw_sine,
    "spin": motion_spin,
}


def _tumble(rate: float):
    from gimbalsim.motion import calibration_dance

    return TrajectoryMotion(calibration_dance(min(max(rate, 100.0), 1000.0)))


GENERATED_MOTIONS = {
    "tumble": lambda rate, seed: _tumble(rate),
    "random": lambda rate, seed: _random(rate, seed, errors=False),
    "random-mems": lambda rate, seed: _random(rate, seed, errors=True),
}


def resolve_motion(name: str, rate: float = 1000.0, seed: int = 0) -> Callable[[float], TrueState]:
    """Motion function by name; ValueError lists the known names."""
    if name in MOTIONS:
        return MOTIONS[name]
    if name in GENERATED_MOTIONS:
        return GENERATED_MOTIONS[name](rate, seed)
    raise ValueError(f"unknown motion {name!r}; known: {', '.join([*MOTIONS, *GENERATED_MOTIONS])}")


# --------------------------------------------------------------------------- board errors


@dataclass
class BoardErrors:
    """Deterministic sensor errors of one board, applied to every sample the motion gives.

    Each sensor's reading is :meth:`gimbalsim.imu_model.SensorErrors.distort` of the true
    value at the board's temperature: ``M · x + b + c·(T − T_ref)`` (a magnetometer's soft
    and hard iron, an accelerometer's scale/misalignment and offset, a gyro's bias and its
    temperature coefficient). The temperature starts at ``temp_c`` and rises by
    ``temp_rise_c_per_s`` up to ``temp_max_c`` (a warm-up); it goes out in the stream's
    temperature field (bridge SAMPLE6/9, WitMotion 0x51).

    Attributes
    ----------
    gyr, acc, mag : SensorErrors or None
        None: that sensor is ideal.
    temp_c : float
        Temperature at start, °C.
    temp_rise_c_per_s : float
        Warm-up rate, °C/s.
    temp_max_c : float
        Where the warm-up stops, °C.
    """

    gyr: SensorErrors | None = None
    acc: SensorErrors | None = None
    mag: SensorErrors | None = None
    temp_c: float = 25.0
    temp_rise_c_per_s: float = 0.0
    temp_max_c: float = 85.0

    def temperature(self, t: float) -> float:
        """Board temperature, °C, ``t`` seconds after the start."""
        return min(self.temp_max_c, self.temp_c + self.temp_rise_c_per_s * max(0.0, t))

    def apply(self, st: TrueState, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """Readings ``(gyr, acc, mag, temp)`` of the true state ``st`` at ``t`` s."""
        temp = self.temperature(t)
        out = []
        for errors, x in ((self.gyr, st.gyr), (self.acc, st.acc), (self.mag, st.mag)):
            out.append(np.asarray(x, dtype=np.float64) if errors is None else errors.distort(x, temp))
        return out[0], out[1], out[2], temp


# --------------------------------------------------------------------------- faults


@dataclass
class Faults:
    """Fault injection settings.

    Attributes
    ----------
    corrupt_rate : float
        Probability that a frame has one byte changed (never a COBS code byte or the
        delimiter, so each corruption costs exactly one frame, rejected by its CRC).
    drop_rate : float
        Probability that a frame is not sent at all (its ``seq`` is still used).
    burst_ms : float
        Hold output and deliver it every ``burst_ms`` milliseconds (USB latency timer).
    reset_at : list of float
        Seconds after start at which the board resets mid-stream.
    vanish_at : list of float
        Seconds after start at which the port vanishes for ``vanish_for`` seconds.
    vanish_for : float
        Seconds the port stays away.
    """

    corrupt_rate: float = 0.0
    drop_rate: float = 0.0
    burst_ms: float = 0.0
    reset_at: list[float] = field(default_factory=list)
    vanish_at: list[float] = field(default_factory=list)
    vanish_for: float = 1.0


@dataclass
class Tally:
    """What the simulator did, for checking a receiver's counters against.

    Attributes
    ----------
    frames : int
        Frames generated (sent, corrupted or dropped), any type.
    samples : int
        Sample frames generated.
    corrupted, dropped : int
        Frames corrupted / dropped by fault injection.
    overruns : int
        Frames lost because nobody read the port and the link buffer was full.
    late : int
        Samples the board lost because its loop fell more than :data:`FIFO_SAMPLES`
        behind (reported in STATUS ``dropped_samples``, like the firmware's late reads).
    bursts : int
        Burst deliveries.
    resets : int
        Board resets (boots), including the power-on one and resets on port open.
    vanishes : int
        Times the port vanished.
    commands : int
        Valid host frames received.
    rx_errors : int
        Host frames rejected.
    """

    frames: int = 0
    samples: int = 0
    corrupted: int = 0
    dropped: int = 0
    overruns: int = 0
    late: int = 0
    bursts: int = 0
    resets: int = 0
    vanishes: int = 0
    commands: int = 0
    rx_errors: int = 0

    def since(self, earlier: Tally) -> Tally:
        """Counts accumulated after the snapshot ``earlier``."""
        return Tally(
            **{f.name: getattr(self, f.name) - getattr(earlier, f.name) for f in dataclasses.fields(self)}
        )


def corrupt_wire(wire: bytes, rng: np.random.Generator) -> bytes:
    """Change one data byte of a COBS frame (not a code byte, not the delimiter).

    Parameters
    ----------
    wire : bytes
        One wire frame ending in 0x00.
    rng : numpy.random.Generator

    Returns
    -------
    bytes
        Same length, one byte replaced by a different non-zero value.
    """
    codes = set()
    i = 0
    while i < len(wire) - 1:
        codes.add(i)
        i += wire[i]
    data_pos = [j for j in range(len(wire) - 1) if j not in codes]
    out = bytearray(wire)
    j = data_pos[int(rng.integers(len(data_pos)))]
    new = out[j] ^ int(rng.integers(1, 256))
    out[j] = new if new else out[j] ^ 0xFF
    return bytes(out)


# --------------------------------------------------------------------------- device


def sensor_rate_for(requested_hz: int, budget_hz: int) -> tuple[int, int]:
    """Rate the MPU-6050 divider gives for a request, and the ACK result.

    ``rate = 1 kHz / (1 + SMPLRT_DIV)`` (register map §4.2), divider 0…255, chosen as
    the firmware does (``firmware_bridge/core/mpu6050.c``): the nearest divider in integer
    arithmetic, stepped down until under the link budget; the reported rate is the
    integer part. A request above the budget or under the slowest rate (3.9 Hz) is
    clamped (PROTOCOL.md, Link budget).

    Returns
    -------
    (rate_hz, result) : tuple of int
        Rate reported in INFO; :class:`AckResult` code.
    """
    base = SENSOR_BASE_HZ
    want = min(requested_hz, max(1, budget_hz))
    if want < 4:
        div = 255
    else:
        div = (base + want // 2) // want - 1
        while div < 255 and base // (1 + div) > budget_hz:
            div += 1
    clamped = requested_hz > budget_hz or requested_hz < base // 256
    return base // (1 + div), int(AckResult.CLAMPED if clamped else AckResult.ACCEPTED)


def link_budget_hz(baud: int, sample_wire_bytes: int) -> int:
    """Highest sample rate the link carries (PROTOCOL.md: 80 % of the UART, ≤ 1 kHz)."""
    return min(SENSOR_BASE_HZ, int(0.8 * baud / (10 * sample_wire_bytes)))


def _xyz(values: list[int]) -> tuple[int, int, int]:
    """Three counts as the (x, y, z) triple a frame carries."""
    x, y, z = values
    return (x, y, z)


def _counts(value: float, lsb: float) -> int:
    # Saturate like the sensor's 16-bit output registers.
    return max(-32768, min(32767, int(round(value * lsb))))


class SerialIMUSimulator:
    """A simulated serial IMU board on a pseudo-terminal.

    Parameters
    ----------
    rate_hz : float or None
        Sample rate (bridge: rounded to the MPU-6050 divider; default 1000 Hz; wit:
        default 100 Hz).
    protocol : {"bridge", "wit"}
        Wire protocol.
    motion : str or callable
        Motion name (:data:`MOTIONS`, :data:`GENERATED_MOTIONS`) or ``f(t) -> TrueState``
        with ``t`` in seconds since :meth:`start` (see :attr:`t_start`).
    faults : Faults or None
        Fault injection.
    with_mag : bool
        Bridge: send SAMPLE9 with a magnetometer instead of SAMPLE6.
    noise : bool
        Add sensor white noise at the MPU-6050's datasheet densities.
    seed : int
        Seed of the noise and fault generator.
    baud : int
        Baud rate reported in INFO and used for the link budget.
    reset_on_open : bool or None
        Reset when a client opens the port (default: True for bridge, False for wit).
    boot_delay_s : float
        Silence between a reset and the boot INFO (a real Uno's bootloader takes ~0.5 s).
    drift_ppm : float
        Device clock rate error, parts per million (positive: device clock runs fast).
    clock_start_us : int
        Device clock reading at boot (set near 2³² to exercise the wrap).
    link : str or None
        Path of a symlink kept pointing at the current pty (created if the port is to
        vanish and none is given); :attr:`port` is then the link.
    record_truth : bool
        Keep :attr:`truth`, the host-clock data-ready time of every sample sent since the
        last boot, by ``seq`` (for checking a receiver's clock mapping).
    clock : callable
        Host clock, seconds.
    errors : BoardErrors or None
        Deterministic sensor errors (hard/soft iron, accelerometer offset and matrix, gyro
        bias against a warming temperature) applied before noise and quantisation.
    fast_forward : bool
        Run on simulated time, as fast as the client reads: time moves on to the next
        sample only once the client has read all but :attr:`FAST_FORWARD_LEAD_BYTES` of
        what was sent (so the client's reading paces the stream, and a reply to its
        command comes within a few frames), and stands still while no client has the
        port open. :attr:`clock` is that time; give it to the client
        (``BridgeSource(port, clock=sim.clock)``) so both share one time line. Ten
        seconds of motion then take as long as the client needs to read them.
    """

    def __init__(
        self,
        rate_hz: float | None = None,
        protocol: str = "bridge",
        motion: str | Callable[[float], TrueState] = "yaw-sine",
        faults: Faults | None = None,
        *,
        with_mag: bool = False,
        noise: bool = True,
        seed: int = 0,
        baud: int = 1_000_000,
        reset_on_open: bool | None = None,
        boot_delay_s: float = 0.05,
        drift_ppm: float = 0.0,
        clock_start_us: int = 0,
        link: str | None = None,
        record_truth: bool = False,
        clock: Callable[[], float] | None = None,
        errors: BoardErrors | None = None,
        fast_forward: bool = False,
    ) -> None:
        self.fast_forward = bool(fast_forward)
        if clock is None:
            clock = FastForwardClock() if fast_forward else time.monotonic
        elif fast_forward and not isinstance(clock, FastForwardClock):
            raise ValueError("fast_forward runs on its own FastForwardClock; do not pass clock=")
        #: The simulator's time source (a :class:`FastForwardClock` when fast-forwarding).
        self.clock = clock
        if protocol not in ("bridge", "wit"):
            raise ValueError(f"protocol {protocol!r}: expected 'bridge' or 'wit'")
        self.protocol = protocol
        self.motion = resolve_motion(motion, rate_hz or 1000.0, seed) if isinstance(motion, str) else motion
        self.faults = faults or Faults()
        if protocol == "wit" and self.faults.reset_at:
            raise ValueError(
                "reset_at applies to the bridge protocol only (a WitMotion module has no reset line)"
            )
        self.with_mag = with_mag
        self.noise = noise
        self.errors = errors
        self.baud = baud
        self.reset_on_open = (protocol == "bridge") if reset_on_open is None else reset_on_open
        self.boot_delay_s = boot_delay_s
        self.drift = drift_ppm * 1e-6
        self.clock_start_us = int(clock_start_us)
        self._clock = clock
        self._rng = np.random.default_rng(seed)
        self.tally = Tally()
        self.error: BaseException | None = None
        sample_bytes = 32 if with_mag else 26
        self.budget_hz = link_budget_hz(baud, sample_bytes)
        if protocol == "bridge":
            self.rate_hz, _ = sensor_rate_for(int(rate_hz or 1000), self.budget_hz)
        else:
            self.rate_hz = int(rate_hz or 100)
        self._link = link
        self._own_link_dir: str | None = None
        if self._link is None and self.faults.vanish_at:
            self._own_link_dir = tempfile.mkdtemp(prefix="gimbalsim-serial-")
            self._link = os.path.join(self._own_link_dir, "serial-imu")
        self._master: int | None = None
        self._streaming_at = 0.0  # set at every boot
        self._slave_path: str | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._paused = threading.Event()
        #: servo pulse widths now on the outputs, µs
        self.servo_us = [0, 0]
        self.parked = False
        self._armed = False  # a SET_SERVOS has come since boot
        self._replies: list = []
        self.record_truth = record_truth
        #: seq → host time (s) at which that sample was taken, since the last boot.
        self.truth: dict[int, float] = {}

    # ------------------------------------------------------------------ lifecycle

    @property
    def port(self) -> str:
        """Path a client opens: the symlink when there is one, else the pty slave."""
        if self._link is not None:
            return self._link
        if self._slave_path is None:
            raise RuntimeError("simulator not started")
        return self._slave_path

    @property
    def t_start(self) -> float:
        """Host time (the ``clock``, s) of :meth:`start`: ``motion(t)`` is evaluated at
        ``t = host time − t_start``, so a caller can share the motion's time line."""
        return self._t_start

    @property
    def client_connected(self) -> bool:
        """True while the board sees a client holding the port open (as of its last
        loop pass): a test waits for False after closing before it reopens, so that the
        reopen is a new DTR reset and not lost in the same pass."""
        return self._client

    @property
    def running(self) -> bool:
        """True while the simulation thread runs."""
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> SerialIMUSimulator:
        """Create the pty and start streaming in a background thread; returns self."""
        if self.running:
            return self
        self._open_pty()
        self._stop.clear()
        self._t_start = self._clock()
        self._boot(self._t_start, RESET_POWER_ON)
        self._thread = threading.Thread(target=self._run_guarded, name="gimbalsim-serial-imu", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop streaming, close the pty and remove the symlink. Safe to call twice."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self._close_pty()
        if self._link is not None and os.path.islink(self._link):
            os.unlink(self._link)
        if self._own_link_dir is not None:
            try:
                os.rmdir(self._own_link_dir)
            except OSError:
                pass

    @property
    def pending_bytes(self) -> int:
        """Bytes queued in the simulated board's link not yet written into the pty."""
        return len(self._out)

    def pause(self) -> None:
        """Stop taking samples (the board keeps answering commands and sending what it
        has queued), so a receiver can drain the link and compare against :attr:`tally`."""
        self._paused.set()

    def resume(self) -> None:
        """Take samples again after :meth:`pause` (the sample schedule restarts now)."""
        now = self._clock()
        self._k = 0
        self._streaming_at = self._next_sample = max(now, self._streaming_at)
        self._paused.clear()

    def __enter__(self) -> SerialIMUSimulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _open_pty(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        self._slave_path = os.ttyname(slave)
        # The slave is not held open: the master then reports POLLHUP while no client has
        # the port open, which is how a client's open (a DTR reset) is seen.
        os.close(slave)
        os.set_blocking(master, False)
        self._master = master
        self._client = False
        if self._link is not None:
            tmp = self._link + ".new"
            if os.path.lexists(tmp):
                os.unlink(tmp)
            os.symlink(self._slave_path, tmp)
            os.replace(tmp, self._link)

    def _fd(self) -> int:
        """The pty master of a started simulator."""
        if self._master is None:
            raise RuntimeError("serial IMU simulator is not running")
        return self._master

    def _close_pty(self) -> None:
        if self._master is not None:
            os.close(self._master)
            self._master = None

    # ------------------------------------------------------------------ device state

    def _boot(self, now: float, cause: int) -> None:
        self.tally.resets += 1
        #: Tally snapshot at the last boot: ``tally.since(boot_tally)`` is what the
        #: current connection has been sent.
        self.boot_tally = dataclasses.replace(self.tally)
        self.truth = {}
        self._t_boot = now
        self._seq = 0
        self._out = bytearray(b"\x00")  # ends any partial frame at the receiver
        self._k = 0  # samples since boot
        self._streaming_at = now + self.boot_delay_s
        self._next_sample = self._streaming_at
        self._next_status = self._streaming_at + 1.0
        self._reset_cause = cause
        self._need_info = self.protocol == "bridge"
        self._next_burst = now + self.faults.burst_ms * 1e-3
        self._last_host_rx: float | None = None
        self.servo_us = [0, 0]
        self.parked = False
        self._armed = False
        self._twi_errors = self._tx_overruns = self._dropped_samples = 0
        self._rx = FrameDecoder(synced=True, on_error=self._on_rx_error)
        self._rx_errors_acked = 0

    def device_us(self, now: float) -> int:
        """Device clock at host time ``now``, µs, 32-bit (wrapping)."""
        return (self.clock_start_us + int((now - self._t_boot) * (1.0 + self.drift) * 1e6)) & 0xFFFFFFFF

    def _info(self, now: float) -> Info:
        flags = INFO_HAS_SERVOS | (INFO_HAS_MAG if self.with_mag else 0)
        return Info(
            seq=0,
            t_us=self.device_us(now),
            chip_id=0x68,
            flags=flags,
            rate_hz=self.rate_hz,
            acc_lsb_per_g=ACC_LSB_PER_G,
            gyr_lsb_per_dps_x10=GYR_LSB_PER_DPS_X10,
            mag_lsb_per_ut_x100=MAG_LSB_PER_UT_X100 if self.with_mag else 0,
            fw_major=FW_VERSION[0],
            fw_minor=FW_VERSION[1],
            fw_patch=FW_VERSION[2],
            reset_cause=self._reset_cause,
            baud_div100=self.baud // 100,
        )

    def _status(self, now: float) -> Status:
        return Status(
            t_us=self.device_us(now),
            twi_errors=self._twi_errors,
            tx_overruns=self._tx_overruns,
            dropped_samples=self._dropped_samples,
            rx_errors=self._rx.counters.rejected,
            servo_us=(self.servo_us[0], self.servo_us[1]),
            flags=STATUS_SERVOS_PARKED if self.parked else 0,
            twi_recoveries=0,
        )

    def _emit(self, frame) -> None:
        """Queue one frame with the next seq, applying drop/corrupt faults."""
        frame = _with_seq(frame, self._seq)
        self._seq = (self._seq + 1) & 0xFFFF
        self.tally.frames += 1
        f = self.faults
        if f.drop_rate and self._rng.random() < f.drop_rate:
            self.tally.dropped += 1
            return
        wire = encode_frame(frame)
        if f.corrupt_rate and self._rng.random() < f.corrupt_rate:
            wire = corrupt_wire(wire, self._rng)
            self.tally.corrupted += 1
        self._queue(wire)

    def _queue(self, wire: bytes) -> None:
        if len(self._out) + len(wire) > TX_BUFFER_LIMIT:
            self.tally.overruns += 1
            self._tx_overruns += 1
            return
        self._out += wire

    def _readings(self, t_s: float) -> tuple[TrueState, np.ndarray, np.ndarray, np.ndarray, float]:
        """The motion's state at host time ``t_s`` and the board's readings of it
        (gyr rad/s, acc m/s², mag µT, temperature °C) before noise."""
        st = self.motion(t_s - self._t_start)
        if self.errors is None:
            return st, np.asarray(st.gyr), np.asarray(st.acc), np.asarray(st.mag), 25.0
        gyr, acc, mag, temp = self.errors.apply(st, t_s - self._t_start)
        return st, gyr, acc, mag, temp

    def _sample_frame(self, t_sample: float, t_us: int):
        _st, gyr_true, acc_true, mag_true, temp_c = self._readings(t_sample)
        gyr_dps = gyr_true / DEG
        acc_g = acc_true / G0
        if self.noise and not getattr(self.motion, "measured", False):
            bw = 0.5 * self.rate_hz
            gyr_dps = gyr_dps + self._rng.normal(0.0, GYRO_NOISE_DPS_RTHZ * math.sqrt(bw), 3)
            acc_g = acc_g + self._rng.normal(0.0, ACC_NOISE_G_RTHZ * math.sqrt(bw), 3)
        lsb_dps = GYR_LSB_PER_DPS_X10 / 10.0
        acc = _xyz([_counts(v, ACC_LSB_PER_G) for v in acc_g])
        gyr = _xyz([_counts(v, lsb_dps) for v in gyr_dps])
        temp = _counts(temp_c - 36.53, 340.0)  # T = counts/340 + 36.53 °C (register map §4.18)
        if self.with_mag:
            mag = _xyz([_counts(v, MAG_LSB_PER_UT_X100 / 100.0) for v in mag_true])
            return Sample9(t_us=t_us, acc=acc, temp=temp, gyr=gyr, mag=mag)
        return Sample6(t_us=t_us, acc=acc, temp=temp, gyr=gyr)

    # ------------------------------------------------------------------ host commands

    def _on_rx_error(self, exc: FrameError) -> None:
        self.tally.rx_errors += 1
        if exc.kind == "length" and exc.frame_type is not None:
            # As firmware_bridge/core/command.c: a type that is not a command is
            # "unknown type" whatever its length.
            known = exc.frame_type in (
                FrameType.SET_RATE,
                FrameType.REQUEST_INFO,
                FrameType.SET_SERVOS,
                FrameType.REQUEST_STATUS,
            )
            self._reply(
                Ack(
                    cmd_type=exc.frame_type,
                    cmd_seq=exc.seq if exc.seq is not None else 0,
                    result=AckResult.BAD_LENGTH if known else AckResult.UNKNOWN_TYPE,
                )
            )

    def _reply(self, frame) -> None:
        self._replies.append(frame)

    def _handle_host_bytes(self, data: bytes, now: float) -> None:
        self._replies = []
        for frame in self._rx.feed(data):
            self.tally.commands += 1
            self._last_host_rx = now
            if self.protocol != "bridge":
                continue
            if isinstance(frame, SetRate):
                if frame.rate_hz == 0:
                    self._reply(Ack(cmd_type=frame.TYPE, result=AckResult.BAD_VALUE, cmd_seq=frame.seq))
                    continue
                rate, result = sensor_rate_for(frame.rate_hz, self.budget_hz)
                self._reply(Ack(cmd_type=frame.TYPE, result=result, cmd_seq=frame.seq))
                if rate != self.rate_hz:
                    self.rate_hz = rate
                    self._k = 0
                    self._streaming_at = self._next_sample = now + 1.0 / rate
                self._reply("INFO")
            elif isinstance(frame, RequestInfo):
                self._reply(Ack(cmd_type=frame.TYPE, result=0, cmd_seq=frame.seq))
                self._reply("INFO")
            elif isinstance(frame, RequestStatus):
                self._reply(Ack(cmd_type=frame.TYPE, result=0, cmd_seq=frame.seq))
                self._reply("STATUS")
            elif isinstance(frame, SetServos):
                lo, hi = SERVO_LIMITS_US
                result = 0
                pulses = []
                for p in frame.pulse_us:
                    q = 0 if p == 0 else min(hi, max(lo, p))
                    result |= int(q != p)
                    pulses.append(q)
                self.servo_us = pulses
                self.parked = False
                self._armed = True
                self._reply(Ack(cmd_type=frame.TYPE, result=result, cmd_seq=frame.seq))
            elif isinstance(frame, UnknownFrame) or frame.TYPE not in (
                FrameType.SET_RATE,
                FrameType.REQUEST_INFO,
                FrameType.SET_SERVOS,
                FrameType.REQUEST_STATUS,
            ):
                self._reply(Ack(cmd_type=frame.type, result=AckResult.UNKNOWN_TYPE, cmd_seq=frame.seq))
        for r in self._replies:
            if r == "INFO":
                self._emit(self._info(now))
            elif r == "STATUS":
                self._emit(self._status(now))
            else:
                self._emit(_with_t(r, self.device_us(now)))

    # ------------------------------------------------------------------ loop

    def _run_guarded(self) -> None:
        try:
            self._run()
        except BaseException as exc:  # reported by the owner through .error
            self.error = exc

    def _client_connected(self) -> bool:
        ev = select.poll()
        ev.register(self._fd(), select.POLLIN | select.POLLHUP)
        res = ev.poll(0)
        return not (res and res[0][1] & select.POLLHUP)

    def _run(self) -> None:
        vanish = sorted(self.faults.vanish_at)
        resets = sorted(self.faults.reset_at)
        back_at: float | None = None
        while not self._stop.is_set():
            now = self._clock()
            elapsed = now - self._t_start
            if back_at is not None:
                if now >= back_at:
                    self._open_pty()
                    self._boot(now, RESET_POWER_ON)
                    back_at = None
                else:
                    self._stop.wait(min(0.01, back_at - now))
                continue
            if vanish and elapsed >= vanish[0]:
                vanish.pop(0)
                self.tally.vanishes += 1
                if self._link is not None and os.path.islink(self._link):
                    os.unlink(self._link)
                self._close_pty()
                back_at = now + self.faults.vanish_for
                continue
            if resets and elapsed >= resets[0]:
                resets.pop(0)
                self._reset_mid_stream(now)
            connected = self._client_connected()
            if connected and not self._client:
                self._client = True
                if self.reset_on_open:
                    self._boot(now, RESET_EXTERNAL)
                else:
                    self._out.clear()  # the pty discards what was written while closed
            elif not connected and self._client:
                self._client = False
            if connected:
                self._read_host(now)
            self._generate(now)
            if connected:
                self._flush(now)
            else:
                self._out.clear()  # nobody listening: the bytes go nowhere
            self._sleep(now, connected)

    def _reset_mid_stream(self, now: float) -> None:
        # The reset cuts the frame being transmitted: the receiver gets part of it.
        partial = encode_frame(self._sample_frame(now, self.device_us(now)))[:9]
        self._boot(now, RESET_EXTERNAL)
        self._out = bytearray(partial) + self._out

    def _read_host(self, now: float) -> None:
        try:
            data = os.read(self._fd(), 4096)
        except BlockingIOError:
            return
        except OSError as exc:
            if exc.errno == errno.EIO:  # client closed between poll and read
                return
            raise
        if data:
            self._handle_host_bytes(data, now)

    def _generate(self, now: float) -> None:
        if now < self._streaming_at or self._paused.is_set():
            return
        if self._need_info:
            self._need_info = False
            self._emit(self._info(self._streaming_at))
        period = 1.0 / self.rate_hz
        due = int((now - self._next_sample) / period) + 1 if self._next_sample <= now else 0
        if due > FIFO_SAMPLES:
            # The loop stalled: the oldest samples are gone before they could be sent.
            lost = due - FIFO_SAMPLES
            self._dropped_samples += lost
            self.tally.late += lost
            self._k += lost
            self._next_sample = self._streaming_at + self._k * period
        while self._next_sample <= now:
            t_s = self._next_sample
            self._emit_sample(t_s)
            self._k += 1
            self._next_sample = self._streaming_at + self._k * period
        if self.protocol == "bridge":
            if now >= self._next_status:
                self._emit(self._status(now))
                self._next_status += 1.0
            last_rx = self._last_host_rx
            if self._armed and not self.parked and last_rx is not None and now - last_rx > HOST_TIMEOUT_S:
                self.servo_us = [SERVO_SAFE_US, SERVO_SAFE_US]
                self.parked = True

    def _emit_sample(self, t_s: float) -> None:
        self.tally.samples += 1
        if self.protocol == "bridge":
            if self.record_truth:
                self.truth[self._seq] = t_s
            self._emit(self._sample_frame(t_s, self.device_us(t_s)))
        else:
            for wire in self._wit_packets(t_s):
                self.tally.frames += 1
                f = self.faults
                if f.drop_rate and self._rng.random() < f.drop_rate:
                    self.tally.dropped += 1
                    continue
                if f.corrupt_rate and self._rng.random() < f.corrupt_rate:
                    b = bytearray(wire)
                    j = int(self._rng.integers(2, 10))  # a data byte: the checksum fails
                    b[j] ^= int(self._rng.integers(1, 256))
                    wire = bytes(b)
                    self.tally.corrupted += 1
                self._queue(wire)

    def _wit_packets(self, t_s: float) -> list[bytes]:
        st, gyr_true, acc_true, mag_true, temp_c = self._readings(t_s)
        gyr = gyr_true / DEG
        acc = acc_true / G0
        if self.noise and not getattr(self.motion, "measured", False):
            bw = 0.5 * self.rate_hz
            gyr = gyr + self._rng.normal(0.0, GYRO_NOISE_DPS_RTHZ * math.sqrt(bw), 3)
            acc = acc + self._rng.normal(0.0, ACC_NOISE_G_RTHZ * math.sqrt(bw), 3)
        temp = int(round(temp_c * 100))  # °C × 100 in the 4th word of 0x51 (WitMotion WT901 manual: T/100)
        q = np.asarray(st.q, dtype=float)
        w, x, y, z = q
        roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
        yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
        words = [
            (WIT_ACC, [_counts(v, 32768 / 16) for v in acc] + [temp]),
            (WIT_GYR, [_counts(v, 32768 / 2000) for v in gyr] + [0]),
            (WIT_ANGLE, [_counts(a / DEG, 32768 / 180) for a in (roll, pitch, yaw)] + [0]),
            (WIT_MAG, [_counts(v, 1 / WIT_SIM_MAG_UT_PER_LSB) for v in mag_true] + [temp]),
            (WIT_QUAT, [_counts(v, 32768) for v in q]),
        ]
        return [encode_packet(t, (v[0], v[1], v[2], v[3])) for t, v in words]

    def _flush(self, now: float) -> None:
        if not self._out:
            return
        if self.faults.burst_ms:
            if now < self._next_burst:
                return
            self._next_burst = now + self.faults.burst_ms * 1e-3
            self.tally.bursts += 1
        try:
            n = os.write(self._fd(), self._out)
        except BlockingIOError:
            return
        except OSError as exc:
            if exc.errno == errno.EIO:
                return
            raise
        del self._out[:n]

    def _sleep(self, now: float, connected: bool) -> None:
        if self._paused.is_set():
            wake = now + 0.01
        else:
            wake = min(self._next_sample if now >= self._streaming_at else self._streaming_at, now + 0.01)
        if self.faults.burst_ms and self._out:
            wake = min(wake, self._next_burst)
        if self.fast_forward:
            self._fast_forward_to(wake, connected)
            return
        timeout = max(0.0, wake - self._clock())
        if connected and self._master is not None:
            if self._out and not self.faults.burst_ms:
                select.select([self._master], [self._master], [], timeout)
            else:
                select.select([self._master], [], [], timeout)
        else:
            self._stop.wait(min(timeout, 0.005))

    #: Fast-forward: simulated time stands still while the client has more than this
    #: many bytes unread (about ten SAMPLE6 frames). Without the bound the twin ran ahead
    #: by what the pty holds (about 12 KB: 2.3 s of 200 Hz samples), and a client whose
    #: timeouts run on the shared clock timed out waiting for a reply that was queued
    #: behind seconds of samples it had not read yet.
    FAST_FORWARD_LEAD_BYTES = 256

    def _fast_forward_to(self, wake: float, connected: bool) -> None:
        """Fast-forward's sleep: jump to ``wake`` once the client has read what was sent."""
        if not connected or self._master is None:
            self._stop.wait(0.001)  # nobody reads: simulated time stands still
            return
        if self._out:
            # The pty is full: wait (real time) until the client reads some of it.
            select.select([self._master], [self._master], [], 0.05)
            return
        if self._unread_by_client() > self.FAST_FORWARD_LEAD_BYTES:
            # Wait (real time) for the client to read; a command it sends wakes us at once.
            select.select([self._master], [], [], 0.0005)
            return
        assert isinstance(self.clock, FastForwardClock)
        self.clock.advance_to(wake)

    def _unread_by_client(self) -> int:
        """Bytes written into the pty that the client has not read yet.

        The count is the slave's input queue (``FIONREAD``), read through a descriptor
        opened for the query alone: the simulator holds no slave descriptor, since the
        master's POLLHUP is how it sees a client open and close the port. That queue is
        the line discipline's (at most 4095 bytes); bytes beyond it wait in the tty's
        buffer, uncounted, which the caller avoids by never advancing past a full queue.
        A port that cannot be opened for the query (gone, or opened exclusively) counts
        as read, the behaviour without the bound.
        """
        if self._slave_path is None:
            return 0
        try:
            fd = os.open(self._slave_path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError:
            return 0
        try:
            return struct.unpack("i", fcntl.ioctl(fd, termios.FIONREAD, b"\0" * 4))[0]
        except OSError:
            return 0
        finally:
            os.close(fd)


class FastForwardClock:
    """Simulated time for a fast-forwarding twin: a callable returning seconds, moved on
    only by :meth:`advance_to` (never backwards). Thread-safe for one writer.

    Parameters
    ----------
    start : float
        Initial time, s.
    """

    def __init__(self, start: float = 0.0) -> None:
        self._t = float(start)

    def __call__(self) -> float:
        """Current simulated time, s."""
        return self._t

    def advance_to(self, t: float) -> None:
        """Move time on to ``t`` (s); earlier times are ignored."""
        if t > self._t:
            self._t = float(t)

    def sleep(self, seconds: float) -> None:
        """A client's sleep: real time passes briefly (the twin advances the clock)."""
        time.sleep(min(max(seconds, 0.0), 0.001))


def _with_seq(frame, seq: int):
    return dataclasses.replace(frame, seq=seq)


def _with_t(frame, t_us: int):
    return dataclasses.replace(frame, t_us=t_us)


# --------------------------------------------------------------------------- CLI


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``python -m gimbalsim serial-imu``."""
    p.add_argument(
        "--rate",
        type=float,
        default=None,
        help="sample rate, Hz (bridge default 1000, rounded to the MPU-6050 divider; wit default 100)",
    )
    p.add_argument(
        "--motion",
        default="yaw-sine",
        choices=sorted([*MOTIONS, *GENERATED_MOTIONS]),
        help="true motion the IMU measures (default yaw-sine; random and "
        "random-mems from gimbalsim.motion / imu_model)",
    )
    p.add_argument(
        "--protocol",
        choices=("bridge", "wit"),
        default="bridge",
        help="firmware bridge frames (default) or WitMotion 0x55 packets",
    )
    p.add_argument("--mag", action="store_true", help="bridge: send SAMPLE9 with a magnetometer")
    p.add_argument("--no-noise", action="store_true", help="ideal sensor, no white noise")
    p.add_argument("--seed", type=int, default=0, help="seed of noise and faults")
    p.add_argument("--baud", type=int, default=1_000_000, help="baud rate reported in INFO")
    p.add_argument(
        "--no-reset-on-open",
        action="store_true",
        help="bridge: do not reset when the port is opened (DTR reset disabled)",
    )
    p.add_argument(
        "--boot-delay", type=float, default=0.05, help="seconds from reset to the boot INFO (default 0.05)"
    )
    p.add_argument("--drift-ppm", type=float, default=0.0, help="device clock rate error, ppm")
    p.add_argument(
        "--link",
        default=None,
        help="keep a symlink at this path pointing at the current pty (print it instead of the pty path)",
    )
    p.add_argument(
        "--corrupt-rate", type=float, default=0.0, help="probability that a frame has a byte changed"
    )
    p.add_argument("--drop-rate", type=float, default=0.0, help="probability that a frame is not sent")
    p.add_argument(
        "--burst",
        type=float,
        default=0.0,
        metavar="MS",
        help="deliver output in bursts every MS milliseconds",
    )
    p.add_argument(
        "--reset-at",
        type=float,
        action="append",
        default=[],
        metavar="S",
        help="reset the board S seconds after start (repeatable)",
    )
    p.add_argument(
        "--vanish-at",
        type=float,
        action="append",
        default=[],
        metavar="S",
        help="the port vanishes S seconds after start (repeatable)",
    )
    board = p.add_argument_group(
        "board errors",
        "deterministic sensor errors (known truth for calibration tests): "
        "m_raw = soft·m + hard, a_raw = M·a + offset, w_raw = w + bias + coeff·(T − 25 °C)",
    )
    board.add_argument("--mag-hard-iron", metavar="X,Y,Z", help="magnetometer hard iron, µT")
    board.add_argument(
        "--mag-soft-iron",
        metavar="XX,YY,ZZ,XY,XZ,YZ",
        help="magnetometer soft iron: the six entries of a symmetric positive-definite matrix",
    )
    board.add_argument("--acc-offset", metavar="X,Y,Z", help="accelerometer offset, m/s²")
    board.add_argument(
        "--acc-matrix",
        metavar="M00,M01,...,M22",
        help="accelerometer scale/misalignment, nine numbers row by row",
    )
    board.add_argument("--gyro-bias", metavar="X,Y,Z", help="gyro bias at 25 °C, °/s")
    board.add_argument("--gyro-temp-coeff", metavar="X,Y,Z", help="change of the gyro bias per °C, °/s/°C")
    board.add_argument("--temp", type=float, default=25.0, help="board temperature at start, °C")
    board.add_argument(
        "--temp-rise", type=float, default=0.0, metavar="C_PER_S", help="warm-up rate, °C/s (default 0)"
    )
    board.add_argument("--temp-max", type=float, default=85.0, help="temperature the warm-up stops at, °C")
    p.add_argument(
        "--vanish-for",
        type=float,
        default=1.0,
        metavar="S",
        help="seconds a vanished port stays away (default 1)",
    )


def _numbers(text: str | None, n: int, option: str) -> np.ndarray | None:
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise ValueError(f"{option} {text!r}: expected {n} comma-separated numbers") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{option} {text!r}: expected {n} comma-separated finite numbers")
    return np.array(values)


def board_errors(args: argparse.Namespace) -> BoardErrors | None:
    """The :class:`BoardErrors` the command line asks for (None when it asks for none).

    Raises
    ------
    ValueError
        A malformed list, or a soft iron that is not positive definite (naming the option).
    """
    from gimbalsim.imu_model import SensorErrors

    hard = _numbers(args.mag_hard_iron, 3, "--mag-hard-iron")
    soft6 = _numbers(args.mag_soft_iron, 6, "--mag-soft-iron")
    acc_off = _numbers(args.acc_offset, 3, "--acc-offset")
    acc_m = _numbers(args.acc_matrix, 9, "--acc-matrix")
    g_bias = _numbers(args.gyro_bias, 3, "--gyro-bias")
    g_coeff = _numbers(args.gyro_temp_coeff, 3, "--gyro-temp-coeff")
    mag = acc = gyr = None
    if hard is not None or soft6 is not None:
        soft = np.eye(3)
        if soft6 is not None:
            xx, yy, zz, xy, xz, yz = soft6
            soft = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
            if np.linalg.eigvalsh(soft)[0] <= 0:
                raise ValueError(
                    f"--mag-soft-iron {args.mag_soft_iron!r}: the matrix must be positive definite"
                )
        mag = SensorErrors.linear(soft, 0.0 if hard is None else hard)
    if acc_off is not None or acc_m is not None:
        acc = SensorErrors.linear(
            np.eye(3) if acc_m is None else acc_m.reshape(3, 3), 0.0 if acc_off is None else acc_off
        )
    if g_bias is not None or g_coeff is not None:
        gyr = SensorErrors(
            bias=0.0 if g_bias is None else g_bias * DEG,
            temp_coeff=0.0 if g_coeff is None else g_coeff * DEG,
            temp_ref=25.0,
        )
    if mag is None and acc is None and gyr is None and args.temp == 25.0 and args.temp_rise == 0.0:
        return None
    return BoardErrors(
        gyr=gyr,
        acc=acc,
        mag=mag,
        temp_c=args.temp,
        temp_rise_c_per_s=args.temp_rise,
        temp_max_c=args.temp_max,
    )


def run(args: argparse.Namespace) -> int:
    """Run the simulator until SIGTERM/SIGINT; the port path is stdout's first line.

    SIGUSR1 pauses (and resumes) sampling, so a receiver can drain the link; at exit the
    fault tally goes to stderr.
    """
    for name in ("corrupt_rate", "drop_rate"):
        v = getattr(args, name)
        if not 0.0 <= v <= 1.0:
            print(f"--{name.replace('_', '-')} {v}: must be a probability 0 … 1", file=sys.stderr)
            return 2
    faults = Faults(
        corrupt_rate=args.corrupt_rate,
        drop_rate=args.drop_rate,
        burst_ms=args.burst,
        reset_at=args.reset_at,
        vanish_at=args.vanish_at,
        vanish_for=args.vanish_for,
    )
    try:
        errors = board_errors(args)
        sim = SerialIMUSimulator(
            args.rate,
            args.protocol,
            args.motion,
            faults,
            with_mag=args.mag,
            noise=not args.no_noise,
            seed=args.seed,
            baud=args.baud,
            reset_on_open=False if args.no_reset_on_open else None,
            boot_delay_s=args.boot_delay,
            drift_ppm=args.drift_ppm,
            link=args.link,
            errors=errors,
        )
    except ValueError as exc:
        print(f"serial-imu: {exc}", file=sys.stderr)
        return 2
    done = threading.Event()

    def _terminate(signum, _frame):
        done.set()

    def _toggle_pause(signum, _frame):
        if sim._paused.is_set():
            sim.resume()
        else:
            sim.pause()

    old = {s: signal.signal(s, _terminate) for s in (signal.SIGTERM, signal.SIGINT)}
    old[signal.SIGUSR1] = signal.signal(signal.SIGUSR1, _toggle_pause)
    sim.start()
    try:
        print(sim.port, flush=True)
        while not done.wait(0.2):
            if not sim.running:
                break
    finally:
        sim.stop()
        for s, h in old.items():
            signal.signal(s, h)
    if sim.error is not None:
        print(f"serial-imu: simulator failed: {sim.error!r}", file=sys.stderr)
        return 1
    for label, t in (("total", sim.tally), ("since last boot", sim.tally.since(sim.boot_tally))):
        print(
            f"serial-imu {label}: {t.frames} frames ({t.samples} samples), corrupted "
            f"{t.corrupted}, dropped {t.dropped}, overruns {t.overruns}, late {t.late}, "
            f"resets {t.resets}, "
            f"vanishes {t.vanishes}, commands {t.commands}",
            file=sys.stderr,
        )
    return 0
