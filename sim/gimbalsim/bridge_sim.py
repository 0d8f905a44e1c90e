"""The bridge firmware itself, running in simavr, as a simulated device on a pty.

:class:`BridgeSimulator` builds (when needed) and starts ``firmware_bridge``'s simavr
harness (``firmware_bridge/build/bridge_sim``): the real firmware ELF on an instruction-
level ATmega328P at 16 MHz, with a simulated MPU-6050 on its TWI bus, its UART on a
pseudo-terminal and its servo pins observed. Point :class:`gimbalkit.devices.bridge.source.
BridgeSource` (or anything else that speaks the wire protocol) at :attr:`~BridgeSimulator.
port`:

>>> from gimbalsim.bridge_sim import BridgeSimulator
>>> from gimbalkit.devices.bridge.source import BridgeSource
>>> with BridgeSimulator() as sim, BridgeSource(sim.port) as src:   # doctest: +SKIP
...     samples = src.read(timeout=1.0)
...     src.set_servos(1200, 1800)

What the simulated sensor measures (its *truth*) comes from, in order of precedence,

* :meth:`BridgeSimulator.set_motion` — a live, constant rate and specific force from now on;
* the ``motion`` argument — a motion file path (lines ``t gx gy gz ax ay az``: s, rad/s,
  m/s², sensor frame, linearly interpolated), a :class:`gimbalsim.motion.Trajectory`, a
  ``(t, gyr, acc)`` tuple of arrays, or a rigid-body motion object with
  ``state(t) -> (q_world_base, body_rate, world_linear_acc)`` such as
  :class:`gimbalsim.rig.HandheldMotion` (with ``mount``, the base-to-sensor quaternion);
* nothing: flat and still.

Simulated time runs at ``speed`` times real time (1 by default, so a host meets a device
that behaves like the board); when the machine cannot keep up, simulated time falls
behind, which :attr:`BridgeSimulator.lag` reports. The pty is flow-controlled: while a host
leaves more than 4 kB unread, simulated time waits for it, so a slow reader loses nothing
and the device cannot tell (only a host that reads nothing for 10 s is treated as absent
and its bytes are dropped, counted in ``stats.sim["pty_dropped"]``). Times reported here (pulses, events)
are simulated seconds since the simulation started.

Requires ``gcc-avr avr-libc simavr libsimavr-dev`` (``make -C firmware_bridge toolchain``);
without them :meth:`BridgeSimulator.start` raises :class:`BridgeSimUnavailable`.
"""

from __future__ import annotations

import os
import select
import shutil
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TYPE_CHECKING

import numpy as np

from gimbalkit.quat import mul_s, rotate_inv_s

if TYPE_CHECKING:
    from gimbalkit.devices.bridge.protocol import FrameDecoder

#: The firmware project, found beside this package in a source checkout (override with
#: the environment variable GIMBALKIT_FIRMWARE_DIR).
FIRMWARE_DIR = Path(
    os.environ.get("GIMBALKIT_FIRMWARE_DIR", Path(__file__).resolve().parents[2] / "firmware_bridge")
)
#: Standard gravity, m/s², for motions given as world accelerations.
GRAVITY = 9.81
#: The firmware's own default sample rate, Hz (firmware_bridge/avr/board.h).
FIRMWARE_DEFAULT_RATE_HZ = 200


class BridgeSimUnavailable(RuntimeError):
    """The AVR toolchain or simavr is missing, or the firmware or harness did not build."""


def toolchain_missing() -> list[str]:
    """Debian package names of the firmware toolchain parts that are not installed."""
    missing = []
    if shutil.which("avr-gcc") is None:
        missing.append("gcc-avr")
    if not Path("/usr/lib/avr/include/avr/io.h").exists():
        missing.append("avr-libc")
    if not Path("/usr/include/simavr/sim_avr.h").exists():
        missing.append("libsimavr-dev")
    if shutil.which("make") is None:
        missing.append("make")
    return missing


def build(firmware_dir: Path = FIRMWARE_DIR, test_hooks: bool = False) -> tuple[Path, Path]:
    """Build the firmware ELF and the simavr harness if they are out of date.

    Parameters
    ----------
    firmware_dir : Path
        The ``firmware_bridge`` folder.
    test_hooks : bool
        Build and return the test variant (``firmware_bridge_hooks.elf``: host frame 0x7E
        hangs the main loop, for watchdog tests; never flashed).

    Returns
    -------
    (elf, harness) : tuple of Path

    Raises
    ------
    BridgeSimUnavailable
        With the missing packages, or the build's output.
    """
    missing = toolchain_missing()
    if missing:
        raise BridgeSimUnavailable(
            f"the bridge simulator needs {' '.join(missing)}: install them with "
            f"`sudo apt-get install gcc-avr avr-libc simavr libsimavr-dev` "
            f"(or `make -C firmware_bridge toolchain`)"
        )
    firmware_dir = Path(firmware_dir)
    if not (firmware_dir / "Makefile").exists():
        raise BridgeSimUnavailable(
            f"no firmware project at {firmware_dir} (set "
            f"GIMBALKIT_FIRMWARE_DIR to the firmware_bridge folder)"
        )
    elf = "build/firmware_bridge_hooks.elf" if test_hooks else "build/firmware_bridge.elf"
    r = subprocess.run(
        ["make", "-s", "-C", str(firmware_dir), elf, "build/bridge_sim"], capture_output=True, text=True
    )
    if r.returncode != 0:
        raise BridgeSimUnavailable(
            f"building the firmware simulator in {firmware_dir} failed:\n{r.stdout}{r.stderr}"
        )
    return firmware_dir / elf, firmware_dir / "build" / "bridge_sim"


# --------------------------------------------------------------------------- motion files


def sample_rigid_motion(motion, mount=None, rate: float = 500.0, duration: float = 120.0):
    """Sample a rigid-body motion into what a mounted IMU measures.

    Parameters
    ----------
    motion : object
        ``motion.state(t) -> (q_world_base, body_rate, world_linear_acc)``: unit quaternion
        base-to-ENU ``[w, x, y, z]``, rad/s in the base frame, m/s² in ENU.
    mount : array_like, shape (4,), optional
        Sensor-to-base rotation ``q_bs`` (default identity).
    rate : float
        Samples per second, Hz.
    duration : float
        Seconds sampled from t = 0.

    Returns
    -------
    t : numpy.ndarray, shape (N,)
        s.
    gyr : numpy.ndarray, shape (N, 3)
        rad/s, sensor frame.
    acc : numpy.ndarray, shape (N, 3)
        Specific force, m/s², sensor frame (+g up at rest).
    """
    q_bs = tuple(float(v) for v in (mount if mount is not None else (1.0, 0.0, 0.0, 0.0)))
    n = int(round(duration * rate)) + 1
    t = np.arange(n) / float(rate)
    gyr = np.empty((n, 3))
    acc = np.empty((n, 3))
    for i, tt in enumerate(t):
        q_wb, w_b, a_w = motion.state(float(tt))
        q_ws = mul_s(q_wb, q_bs)
        gyr[i] = rotate_inv_s(q_bs, w_b)
        acc[i] = rotate_inv_s(q_ws, (a_w[0], a_w[1], a_w[2] + GRAVITY))
    return t, gyr, acc


def write_motion_file(path, t, gyr, acc) -> Path:
    """Write ``t gx gy gz ax ay az`` lines (s, rad/s, m/s², sensor frame) for the harness."""
    t = np.asarray(t, dtype=np.float64)
    gyr = np.asarray(gyr, dtype=np.float64)
    acc = np.asarray(acc, dtype=np.float64)
    if t.ndim != 1 or gyr.shape != (t.size, 3) or acc.shape != (t.size, 3):
        raise ValueError(
            f"motion needs t (N,), gyr (N, 3), acc (N, 3); got {t.shape}, {gyr.shape}, {acc.shape}"
        )
    if t.size == 0 or np.any(np.diff(t) <= 0) or not np.all(np.isfinite(gyr)) or not np.all(np.isfinite(acc)):
        raise ValueError("motion needs at least one sample, strictly increasing t and finite values")
    table = np.column_stack([t, gyr, acc])
    path = Path(path)
    np.savetxt(path, table, fmt="%.9g", header="t_s gx gy gz (rad/s) ax ay az (m/s2), sensor frame")
    return path


# --------------------------------------------------------------------------- the simulator


@dataclass
class HarnessStats:
    """Figures the harness prints when it stops.

    Attributes
    ----------
    isr : dict
        Per interrupt vector name: ``{"max": cycles, "mean": cycles, "count": n}``, from
        vector entry to the end of RETI plus the 4-cycle hardware response.
    loop : dict
        Main-loop work per sample, cycles, from the INT0 handler's RETI to the next SLEEP
        with interrupt handlers' cycles taken out: ``{"max", "mean", "count"}``.
    passes : dict
        One main-loop pass, cycles, from its first instruction (WDR) to the next pass or
        to SLEEP, handlers' cycles taken out: ``{"max", "mean", "count"}``. The firmware
        checks for a sample at the start of every pass, so the longest pass bounds how
        long a data-ready waits for its read.
    passes_cmd : dict
        The same for the passes that handled a host frame (called ``command_handle``).
    sensor : dict
        Simulated MPU-6050: ``samples`` taken, data ``reads``, ``nacked`` addresses,
        ``resets`` (DEVICE_RESET writes), ``unread`` data-ready events whose read never
        started before the next one, and ``read_latency_max_us`` / ``read_latency_mean_us``
        (µs from a data-ready edge to the start of its burst read).
    sim : dict
        ``seconds`` simulated, ``wall`` seconds, AVR ``resets`` (watchdog), bytes the host
        did not read in time (``pty_dropped``: only when nobody read the pty for 10 s; a
        slow reader stops simulated time instead), ``host_frames`` injected.
    """

    isr: dict = field(default_factory=dict)
    loop: dict = field(default_factory=dict)
    passes: dict = field(default_factory=dict)
    passes_cmd: dict = field(default_factory=dict)
    sensor: dict = field(default_factory=dict)
    sim: dict = field(default_factory=dict)


class BridgeSimulator:
    """The bridge firmware in simavr with a simulated MPU-6050, on a pseudo-terminal.

    Parameters
    ----------
    motion : None, str, Path, Trajectory, tuple or rigid-body motion, optional
        The sensor's truth (see the module docstring).
    mount : array_like, shape (4,), optional
        Sensor-to-base quaternion, for a rigid-body ``motion``.
    rate_hz : int, optional
        Sample rate to set (by SET_RATE over the pty, through
        :class:`gimbalkit.devices.bridge.source.BridgeSource`) before :meth:`start` returns;
        None keeps the firmware's default (200 Hz).
    speed : float
        Simulated / real time (1 = real time; 0 = as fast as the machine can).
    noise : tuple (gyr rad/s, acc m/s²), optional
        White noise (1 σ) on each reading; default none (quantisation only).
    faults : sequence of str, optional
        Scheduled faults in the harness's syntax, ``"nack:T_MS:DUR_MS"``,
        ``"stuck:T_MS:CLOCKS"`` or ``"hang:T_MS:DUR_MS"`` (simulated ms).
    motion_rate, motion_duration : float
        Sampling of a rigid-body ``motion`` into the motion file, Hz and s (after the end
        the last reading holds).
    duration : float, optional
        Stop by itself after this many simulated seconds.
    firmware_dir : Path
        The ``firmware_bridge`` folder.
    test_hooks : bool
        Run the test build of the firmware (host frame 0x7E hangs its main loop), for
        watchdog tests.
    sensor : bool
        False: nothing answers on the TWI bus (an unplugged sensor).
    host_frames : sequence of bytes, optional
        Wire frames (delimiter included, e.g. from
        :func:`gimbalkit.devices.bridge.protocol.encode_raw`) that the harness itself feeds into
        the UART, one every ``host_frame_period`` simulated s from ``host_frame_start``,
        cycling through the list: commands at exact simulated times, whatever the host
        does (a frame the host writes at the same moment waits for the injected one to
        end, and the other way round). At most 8 frames of 64 bytes.
    host_frame_period, host_frame_start : float
        Simulated s between injected frames, and of the first one.

    Attributes
    ----------
    port : str
        The pty's path (after :meth:`start`).
    t_start : float
        ``time.monotonic()`` at simulated time 0 (motion time 0).
    stats : HarnessStats or None
        Filled by :meth:`stop`.
    """

    def __init__(
        self,
        motion=None,
        *,
        mount=None,
        rate_hz: int | None = None,
        speed: float = 1.0,
        noise: tuple[float, float] | None = None,
        faults=(),
        motion_rate: float = 500.0,
        motion_duration: float = 120.0,
        duration: float | None = None,
        firmware_dir: Path = FIRMWARE_DIR,
        test_hooks: bool = False,
        sensor: bool = True,
        host_frames=(),
        host_frame_period: float = 0.1,
        host_frame_start: float = 0.0,
    ):
        if not (speed >= 0):
            raise ValueError(f"speed must be >= 0 (0 = unpaced), got {speed!r}")
        host_frames = [bytes(f) for f in host_frames]
        if len(host_frames) > 8 or not all(0 < len(f) <= 64 for f in host_frames):
            raise ValueError(
                f"host_frames: want at most 8 frames of 1 to 64 bytes, got {[len(f) for f in host_frames]}"
            )
        if host_frames and not (host_frame_period >= 1e-6 and host_frame_start >= 0):
            raise ValueError(
                f"host_frame_period must be >= 1 µs and host_frame_start >= 0, "
                f"got {host_frame_period!r}, {host_frame_start!r}"
            )
        self.motion = motion
        self.mount = mount
        #: The programmed rate, Hz (the device's own figure once it has reported one).
        self.rate_hz: float | None = rate_hz
        self.speed = float(speed)
        self.noise = noise
        self.faults = list(faults)
        self.motion_rate = float(motion_rate)
        self.motion_duration = float(motion_duration)
        self.duration = duration
        self.firmware_dir = Path(firmware_dir)
        self.test_hooks = bool(test_hooks)
        self.sensor = bool(sensor)
        self.host_frames = host_frames
        self.host_frame_period = float(host_frame_period)
        self.host_frame_start = float(host_frame_start)
        self.port = ""
        #: The decoder :meth:`collect_frames` reads with (its ``counters`` count rejected
        #: bytes); None before the first call.
        self.frame_decoder: FrameDecoder | None = None
        self.t_start = float("nan")
        self.stats: HarnessStats | None = None
        self._proc: subprocess.Popen | None = None
        self._stderr: IO[str] | None = None
        self._reader: threading.Thread | None = None
        self._tmp: tempfile.TemporaryDirectory | None = None
        self._lock = threading.Condition()
        self._pulses: tuple[list, list] = ([], [])
        self._servos: list | None = None  # servo_angles(): hobby servos on the outputs
        self._events: list[tuple[str, float, tuple]] = []
        self._resets: list[float] = []
        self._errors: list[str] = []
        self._sim_s = 0.0
        self._wall_s = 0.0
        self._stats_lines: list[str] = []
        self._port_line = threading.Event()

    # ------------------------------------------------------------------ lifecycle

    def _motion_file(self) -> str | None:
        m = self.motion
        if m is None:
            return None
        if isinstance(m, (str, Path)):
            return str(m)
        self._tmp = tempfile.TemporaryDirectory(prefix="gimbalkit-bridge-sim-")
        path = Path(self._tmp.name) / "motion.txt"
        if hasattr(m, "state"):
            t, gyr, acc = sample_rigid_motion(m, self.mount, self.motion_rate, self.motion_duration)
        elif hasattr(m, "gyr") and hasattr(m, "acc") and hasattr(m, "t"):
            t, gyr, acc = m.t, m.gyr, m.acc
        else:
            try:
                t, gyr, acc = m
            except (TypeError, ValueError):
                raise ValueError(
                    f"motion {m!r}: want a path, a Trajectory, (t, gyr, acc) or an object with state(t)"
                ) from None
        write_motion_file(path, t, gyr, acc)
        return str(path)

    def start(self, timeout: float = 120.0) -> BridgeSimulator:
        """Build if needed, start the harness, wait for its pty; returns self.

        Raises
        ------
        BridgeSimUnavailable
            Toolchain missing or build failed.
        RuntimeError
            The harness did not come up within ``timeout`` s.
        """
        if self._proc is not None:
            return self
        elf, harness = build(self.firmware_dir, self.test_hooks)
        cmd = [str(harness), "--speed", repr(self.speed)]
        motion = self._motion_file()
        if motion:
            cmd += ["--motion", motion]
        if self.noise is not None:
            cmd += ["--noise", f"{float(self.noise[0])!r}:{float(self.noise[1])!r}"]
        for f in self.faults:
            cmd += ["--fault", str(f)]
        if self.duration:
            cmd += ["--duration", repr(float(self.duration))]
        if not self.sensor:
            cmd.append("--no-sensor")
        if self.host_frames:
            cmd += [
                "--host-frames",
                f"{round(self.host_frame_period * 1e6)}:"
                f"{round(self.host_frame_start * 1e6)}:" + ",".join(f.hex() for f in self.host_frames),
            ]
        cmd.append(str(elf))
        # stderr goes to a file: a pipe nobody drains could fill and stall the harness.
        self._stderr = tempfile.TemporaryFile(mode="w+")
        self._proc = subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._stderr, text=True, bufsize=1
        )
        self._reader = threading.Thread(target=self._read_stdout, name="bridge-sim-stdout", daemon=True)
        self._reader.start()
        if not self._port_line.wait(timeout):
            err = self._stop_process()
            raise RuntimeError(f"bridge simulator did not start within {timeout:g} s: {err}")
        if not self.port:
            err = self._stop_process()
            raise RuntimeError(f"bridge simulator exited at start: {err}")
        if self.rate_hz is not None and int(self.rate_hz) != FIRMWARE_DEFAULT_RATE_HZ:
            self._set_rate(int(self.rate_hz))
        return self

    def _set_rate(self, rate_hz: int) -> None:
        from gimbalkit.devices.bridge.source import BridgeSource  # gimbalsim may use gimbalkit

        try:
            with BridgeSource(self.port, rate_hz=rate_hz, info_timeout=30.0, command_timeout=30.0) as src:
                self.rate_hz = src.info.rate_hz
        except BaseException:
            self.stop()
            raise

    def _read_stdout(self) -> None:
        proc = self._proc
        assert proc is not None and proc.stdout is not None  # started with stdout=PIPE
        for line in proc.stdout:
            self._parse(line.split())
        self._port_line.set()
        with self._lock:
            self._lock.notify_all()

    def _parse(self, w: list[str]) -> None:
        if not w:
            return
        kind = w[0]
        with self._lock:
            if kind == "pwm" and len(w) == 4:
                self._pulses[int(w[1])].append((int(w[2]) * 1e-6, float(w[3])))
            elif kind == "time" and len(w) == 3:
                self._sim_s, self._wall_s = int(w[1]) * 1e-6, float(w[2])
            elif kind == "event" and len(w) >= 3:
                self._events.append((w[1], float(w[2]) * 1e-6, tuple(w[3:])))
            elif kind == "reset" and len(w) == 2:
                self._resets.append(int(w[1]) * 1e-6)
            elif kind == "stats":
                self._stats_lines.append(" ".join(w[1:]))
            elif kind == "error":
                self._errors.append(" ".join(w[1:]))
            elif kind == "pty" and len(w) == 2:
                self.port = w[1]
            elif kind == "ready" and len(w) == 2:
                self.t_start = float(w[1])
                self._port_line.set()
            self._lock.notify_all()

    def _stop_process(self) -> str:
        p, self._proc = self._proc, None
        if p is None:
            return ""
        try:
            assert p.stdin is not None  # started with stdin=PIPE
            p.stdin.write("quit\n")
            p.stdin.flush()
            p.stdin.close()
        except (OSError, ValueError):
            pass
        try:
            p.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            p.terminate()
            p.wait(timeout=5.0)
        if self._reader is not None:
            self._reader.join(timeout=5.0)
        if p.stdout:
            p.stdout.close()
        err = ""
        if self._stderr is not None:
            self._stderr.seek(0)
            err = self._stderr.read()[-4000:]
            self._stderr.close()
            self._stderr = None
        return err.strip() + (f" (exit code {p.returncode})" if p.returncode else "")

    def stop(self) -> HarnessStats:
        """Stop the harness (it prints its statistics) and return them. Safe to call twice."""
        if self._proc is not None:
            self._stop_process()
            self.stats = _parse_stats(self._stats_lines)
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None
        return self.stats if self.stats is not None else HarnessStats()

    def __enter__(self) -> BridgeSimulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # ------------------------------------------------------------------ control

    def _send(self, line: str) -> None:
        if self._proc is None or self._proc.stdin is None:
            raise RuntimeError("bridge simulator is not running")
        self._proc.stdin.write(line + "\n")
        self._proc.stdin.flush()

    def set_motion(self, gyr, acc) -> None:
        """From now on the sensor measures this constant truth.

        Parameters
        ----------
        gyr : array_like, shape (3,)
            Angular rate, rad/s, sensor frame.
        acc : array_like, shape (3,)
            Specific force, m/s², sensor frame.
        """
        g = [float(v) for v in gyr]
        a = [float(v) for v in acc]
        if len(g) != 3 or len(a) != 3 or not np.all(np.isfinite(g + a)):
            raise ValueError(f"set_motion needs finite 3-vectors, got {gyr!r}, {acc!r}")
        self._send("motion " + " ".join(repr(v) for v in g + a))

    def inject_nack(self, duration_s: float) -> None:
        """The sensor stops acknowledging its address for ``duration_s`` simulated s."""
        self._send(f"fault nack {max(1, int(round(duration_s * 1000)))}")

    def inject_hang(self, duration_s: float) -> None:
        """The sensor holds SCL low (an endless clock stretch) for ``duration_s``
        simulated s: no TWI step completes, so the firmware's bus timeouts fire."""
        self._send(f"fault hang {max(1, int(round(duration_s * 1000)))}")

    def inject_stuck_sda(self, clocks: int = 5) -> None:
        """The sensor holds SDA low (stuck mid-byte) until SCL is clocked ``clocks`` times."""
        self._send(f"fault stuck {int(clocks)}")

    # ------------------------------------------------------------------ observation

    def collect_frames(self, until: float, timeout: float = 900.0) -> list:
        """Every frame the device sends, decoded, until simulated time ``until`` s.

        Reads the pty itself (not through pyserial, whose ``open`` flushes what arrived
        before), so the list starts with what the firmware sent at boot (a lone 0x00, then
        INFO with ``seq`` 0) when called before anything else read the port. The pty is
        flow-controlled, so however slowly this runs, nothing is lost.

        Parameters
        ----------
        until : float
            Simulated seconds to read up to (the harness reports time every 0.1 s, so
            frames of up to 0.1 s beyond may be included).
        timeout : float
            Wall seconds before giving up (a hang guard), TimeoutError.

        Returns
        -------
        list of gimbalkit.devices.bridge.protocol.Frame
            In the order sent; rejected bytes are counted in :attr:`frame_decoder`.
        """
        from gimbalkit.devices.bridge.protocol import FrameDecoder  # gimbalsim may use gimbalkit

        if not self.port:
            raise RuntimeError("bridge simulator is not running")
        decoder = self.frame_decoder
        if decoder is None:
            decoder = self.frame_decoder = FrameDecoder(synced=False)
        frames: list = []
        deadline = time.monotonic() + timeout
        fd = os.open(self.port, os.O_RDONLY | os.O_NOCTTY | os.O_NONBLOCK)
        try:
            while self.sim_time < until:
                if time.monotonic() > deadline or self._proc is None:
                    raise TimeoutError(
                        f"bridge simulator reached {self.sim_time:.2f} s of "
                        f"simulated time, not {until:.2f} s, within "
                        f"{timeout:g} s"
                    )
                select.select([fd], [], [], 0.05)
                try:
                    frames.extend(decoder.feed(os.read(fd, 65536)))
                except BlockingIOError:
                    pass
        finally:
            os.close(fd)
        return frames

    @property
    def sim_time(self) -> float:
        """Simulated seconds reached (updated every 0.1 simulated s)."""
        with self._lock:
            return self._sim_s

    @property
    def lag(self) -> float:
        """Wall seconds minus simulated seconds / speed at the last report (> 0: behind)."""
        with self._lock:
            return self._wall_s - (self._sim_s / self.speed if self.speed else self._wall_s)

    def wait_sim_time(self, t: float, timeout: float = 60.0) -> float:
        """Block until simulated time reaches ``t`` s; returns it (TimeoutError if not)."""
        deadline = time.monotonic() + timeout
        with self._lock:
            while self._sim_s < t:
                left = deadline - time.monotonic()
                if left <= 0 or self._proc is None:
                    raise TimeoutError(
                        f"bridge simulator reached {self._sim_s:.2f} s of "
                        f"simulated time, not {t:.2f} s, within {timeout:g} s"
                    )
                self._lock.wait(min(left, 0.5))
            return self._sim_s

    def pulses(self, channel: int) -> list[tuple[float, float]]:
        """Pulses seen on servo output ``channel`` (0 = PB1/D9, 1 = PB2/D10).

        Returns
        -------
        list of (rise_s, width_us)
            Simulated time of each rising edge, s, and the high time, µs (1/16 µs
            resolution: one 16 MHz cycle).
        """
        with self._lock:
            return list(self._pulses[channel])

    def servo_angles(self, part: str = "mg996r", servo_model: str = "realistic") -> tuple[float, float]:
        """True horn angles (output 0, output 1) of hobby servos on the two PWM outputs,
        rad (0 = 1500 µs), at the simulator's current simulated time: each output's pulse
        train drives a :class:`gimbalsim.hobby_sim.PulseTrainServo` (``realistic``: the
        part's dead band, amplifier and backlash acting on each pulse as it arrives;
        ``ideal``: the angle of the last pulse). The first call fixes part and model."""
        from gimbalsim.hobby_sim import PulseTrainServo

        if self._servos is None:
            self._servos = [PulseTrainServo(part, servo_model, seed=ch + 1) for ch in range(2)]
        with self._lock:
            trains = [list(self._pulses[0]), list(self._pulses[1])]
            now = self._sim_s
        a, b = (s.advance(p, now) for s, p in zip(self._servos, trains))
        return (a, b)

    @property
    def events(self) -> list[tuple[str, float, tuple]]:
        """Harness events ``(name, sim_s, args)``: ``clock-start``, ``fault-nack``,
        ``fault-stuck``, ``fault-hang``, ``sda-released``, ``scl-released``,
        ``sensor-reset``."""
        with self._lock:
            return list(self._events)

    @property
    def device_clock_origin(self) -> float:
        """Simulated time, s, at which the firmware's microsecond clock read 0 (its
        Timer1 started) since the last reset: ``sim_s = t_us * 1e-6 + origin``. NaN
        before the firmware got there."""
        with self._lock:
            starts = [t for name, t, _ in self._events if name == "clock-start"]
        return starts[-1] if starts else float("nan")

    @property
    def resets(self) -> list[float]:
        """Simulated times of AVR resets after the start (the watchdog's), s."""
        with self._lock:
            return list(self._resets)

    @property
    def errors(self) -> list[str]:
        """Error lines from the harness (unknown control commands, a crashed core)."""
        with self._lock:
            return list(self._errors)


def _parse_stats(lines: list[str]) -> HarnessStats:
    st = HarnessStats()
    for line in lines:
        w = line.split()
        if not w:
            continue
        if w[0] == "isr" and len(w) >= 8:
            st.isr[w[1]] = {"max": int(w[3]), "mean": float(w[5]), "count": int(w[7])}
        elif w[0] in ("loop", "pass", "pass_cmd") and len(w) >= 7:
            figures = {"max": int(w[2]), "mean": float(w[4]), "count": int(w[6])}
            setattr(st, {"loop": "loop", "pass": "passes", "pass_cmd": "passes_cmd"}[w[0]], figures)
        elif w[0] in ("sensor", "sim"):
            d = st.sensor if w[0] == "sensor" else st.sim
            for k, v in zip(w[1::2], w[2::2]):
                d[k] = float(v) if "." in v else int(v)
    return st


__all__ = [
    "BridgeSimUnavailable",
    "BridgeSimulator",
    "FIRMWARE_DIR",
    "HarnessStats",
    "build",
    "sample_rigid_motion",
    "toolchain_missing",
    "write_motion_file",
]
