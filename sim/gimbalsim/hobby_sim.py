"""Hobby servos on a simulated PCA9685, in real time: the twin behind ``demo --servos hobby``.

A :class:`~gimbalsim.smbus.FakeSMBus` carries a :class:`~gimbalsim.smbus.PCA9685Model`;
gimbalkit's real PCA9685 driver writes its registers through that bus (pass
:attr:`HobbyPCA9685Twin.smbus` as the rig's I2C bus). A thread steps two
:class:`~gimbalsim.actuators.HobbyServo` models every millisecond of wall-clock time,
each reading its channel's pulse width from the chip model, what the wire would carry
(``realistic``: the 20 ms frame, deadband, saturated proportional loop, backlash), or
setting the horn to the commanded angle at once (``ideal``). :meth:`positions` gives the
true horn angles for :class:`gimbalsim.rig.RigTruth`.
"""

from __future__ import annotations

import threading
import time

from gimbalsim.actuators import HobbyServo, Payload

#: The demo's hobby servo: a standard-size metal-gear servo.
HOBBY_DEMO_PART = "mg996r"


class HobbyPCA9685Twin:
    """Two hobby servos on channels 0 and 1 of a simulated PCA9685.

    Parameters
    ----------
    part : str
        :data:`gimbalsim.actuators.HOBBY_PARTS` key.
    servo_model : {"realistic", "ideal"}
    payload : Payload, optional
        Default a 120 g camera 15 mm off the axis (realistic model).
    period : float
        Physics step, s of wall-clock time.
    seed : int
    """

    def __init__(
        self,
        part: str = HOBBY_DEMO_PART,
        servo_model: str = "realistic",
        payload: Payload | None = None,
        period: float = 0.001,
        seed: int = 1,
    ):
        from gimbalsim.smbus import FakeSMBus, PCA9685Model, WallClock

        if servo_model not in ("realistic", "ideal"):
            raise ValueError(f"servo_model must be realistic or ideal, got {servo_model!r}")
        self.servo_model = servo_model
        self.smbus = FakeSMBus(clock=WallClock())
        self.chip = self.smbus.attach(PCA9685Model())
        pl = payload if payload is not None else Payload(0.12, 0.015)
        self.servos = [HobbyServo(part, payload=pl, seed=seed + i) for i in range(2)]
        self.period = float(period)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def _step_once(self, dt: float) -> None:
        with self._lock:
            for ch, s in enumerate(self.servos):
                pulse = self.chip.pulse_us(ch)
                if self.servo_model == "ideal":
                    if pulse is not None:
                        s.place(s.angle_of(pulse))
                    continue
                s.command(pulse)
                s.step(dt)

    def _run(self) -> None:
        last = time.monotonic()
        while not self._stop.wait(self.period):
            now = time.monotonic()
            # A late wake-up is integrated in one go, capped so a stalled host does not
            # make the physics take one huge step.
            self._step_once(min(now - last, 0.02))
            last = now

    def start(self) -> HobbyPCA9685Twin:
        """Start stepping; returns self."""
        self._thread = threading.Thread(target=self._run, name="hobby-servos", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop stepping (safe to call twice)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def positions(self) -> tuple[float, float]:
        """True horn angles (channel 0, channel 1), rad (0 = 1500 µs)."""
        with self._lock:
            return (self.servos[0].horn, self.servos[1].horn)


class PulseTrainServo:
    """A hobby servo driven by a recorded pulse train (rising-edge time, width).

    The bridge firmware in simavr reports every pulse it outputs
    (:meth:`gimbalsim.bridge_sim.BridgeSimulator.pulses`); fed those, the servo acts on
    each pulse when it arrives (so the firmware's own frame timing is what the servo
    sees), ``realistic``, or jumps to each pulse's angle, ``ideal``.

    Parameters
    ----------
    part : str
    servo_model : {"realistic", "ideal"}
    payload : Payload, optional
    seed : int
    """

    def __init__(self, part: str = HOBBY_DEMO_PART, servo_model: str = "realistic", payload=None, seed=1):
        if servo_model not in ("realistic", "ideal"):
            raise ValueError(f"servo_model must be realistic or ideal, got {servo_model!r}")
        self.servo_model = servo_model
        self.servo = HobbyServo(part, payload=payload, seed=seed, framed=False)
        self.t = 0.0
        self._seen = 0

    def advance(self, pulses, t: float) -> float:
        """Feed the pulses (the whole list so far, oldest first) and step to time ``t``
        (s, the pulses' time base); returns the horn angle, rad (0 = 1500 µs)."""
        s = self.servo
        for rise, width in pulses[self._seen :]:
            if rise > t:
                break
            if rise > self.t and self.servo_model == "realistic":
                s.step(rise - self.t)
            self.t = max(self.t, rise)
            if self.servo_model == "ideal":
                s.place(s.angle_of(width))
            else:
                s.receive_pulse(width)
            self._seen += 1
        if t > self.t and self.servo_model == "realistic":
            s.step(t - self.t)
        self.t = max(self.t, t)
        return s.horn


__all__ = ["HOBBY_DEMO_PART", "HobbyPCA9685Twin", "PulseTrainServo"]
