"""Hobby servos on the firmware bridge board's two PWM outputs, as a JointSink.

The bridge firmware (``firmware_bridge/``) drives two 50 Hz servo outputs (OC1A = D9 and
OC1B = D10 on a Nano) with 0.5 µs resolution, set by the wire protocol's ``SET_SERVOS``
command (``u16 pulse_us[2]``, 0 = output off; PROTOCOL.md). This sink turns joint angles
into pulse widths and sends them through the same serial link the IMU samples arrive on,
via :meth:`gimbalkit.devices.bridge.source.BridgeSource.set_servos`.

URIs:

* ``bridge:`` — the servo outputs of the bridge board that is already open as the IMU
  source (pass that source as ``source=``);
* ``bridge:PORT`` — open the board on ``PORT`` for the servos only (its samples are
  drained and discarded).

Query keys (one value for both outputs, or one per output, comma-separated):
``names`` (joint names), ``min_us`` / ``max_us`` (pulse range, µs; default 1000 / 2000,
the firmware's own clamp), ``range_deg`` (travel over that range, centred on 0; default
180), ``park_us`` (pulse held in the safe state; default 1500, the firmware's own safe
pulse), ``safe`` (``park`` or ``off``: hold the park pulse, or switch the outputs off so
the servos go limp), ``baud`` (for ``bridge:PORT``), ``timeout`` (s to wait for each ACK).

The firmware parks both outputs at its safe pulse on its own when the host falls silent
for 500 ms after a ``SET_SERVOS``: a crashed host never leaves the servos running away.
Hobby servos cannot report their position: :meth:`BridgeServos.read` returns the last
command.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gimbalkit.devices.registry import Scheme, register_scheme
from gimbalkit.devices.servo_pulse import PulseCalibration, joint_limits_within
from gimbalkit.devices.sink import JointLimits, JointSink
from gimbalkit.devices.uri import Param, degrees, integer, listed, number, per_item, word
from gimbalkit.errors import ConfigError, DeviceError

#: The firmware's defaults (firmware_bridge/avr/board.h): pulses outside 1000-2000 µs are
#: clamped by the board, and 1500 µs is its safe (parked) pulse.
FIRMWARE_MIN_US = 1000.0
FIRMWARE_MAX_US = 2000.0
FIRMWARE_SAFE_US = 1500.0
#: Largest pulse the protocol's u16 field carries, µs.
PROTOCOL_MAX_US = 0xFFFF


class BridgeServoError(DeviceError, RuntimeError):
    """A servo command the bridge board did not accept (message names the joint/port)."""


@dataclass(frozen=True)
class BridgeServo(PulseCalibration):
    """One hobby servo on a bridge output: its pulse range and the angles at its ends.

    Attributes
    ----------
    output : int
        0 (OC1A, D9) or 1 (OC1B, D10).
    min_pulse_us, max_pulse_us : float
        Pulse widths at the ends of the travel, µs.
    angle_at_min_rad, angle_at_max_rad : float
        Joint angles at those pulses, rad; swap them for a servo mounted reversed.
    park_pulse_us : float or None
        Pulse held in the safe state; None switches the output off instead.
    """

    output: int
    min_pulse_us: float = FIRMWARE_MIN_US
    max_pulse_us: float = FIRMWARE_MAX_US
    angle_at_min_rad: float = -math.pi / 2
    angle_at_max_rad: float = math.pi / 2
    park_pulse_us: float | None = FIRMWARE_SAFE_US

    def __post_init__(self):
        if self.output not in (0, 1):
            raise ValueError(f"bridge servo output {self.output!r}: the board has outputs 0 and 1")
        self._check_calibration(f"bridge servo {self.output}", PROTOCOL_MAX_US)


class BridgeServos(JointSink):
    """The bridge board's two servo outputs as position-controlled joints.

    Parameters
    ----------
    source : BridgeSource
        The board's serial source (open, or opened by :meth:`open` when ``own_source``).
    servos : sequence of BridgeServo
        One per joint, in command order; outputs 0 and 1 at most once each.
    names : sequence of str, optional
        Joint names (default ``pan``, ``tilt``).
    limits : sequence of JointLimits, optional
        Commanded-position limits, rad; default each servo's full angle range; must lie
        inside it.
    safe : str
        ``"park"`` (hold each servo's park pulse) or ``"off"`` (outputs off).
    timeout : float
        Seconds to wait for each command's ACK.
    own_source : bool
        The sink opened the source (``bridge:PORT``): it opens, drains and closes it.

    Notes
    -----
    A joint the servos do not cover gets pulse 0 (its output stays off).
    """

    def __init__(
        self,
        source,
        servos: Sequence[BridgeServo],
        *,
        names: Sequence[str] | None = None,
        limits: Sequence[JointLimits] | None = None,
        safe: str = "park",
        timeout: float = 0.25,
        own_source: bool = False,
    ) -> None:
        self.source = source
        self.servos = tuple(servos)
        if not 1 <= len(self.servos) <= 2:
            raise ValueError(f"the bridge board has two servo outputs; got {len(self.servos)} servos")
        outputs = [s.output for s in self.servos]
        if len(set(outputs)) != len(outputs):
            raise ValueError(f"bridge servos: outputs {outputs} repeat")
        self.names = tuple(names) if names is not None else ("pan", "tilt")[: len(self.servos)]
        if len(self.names) != len(self.servos):
            raise ValueError(f"{len(self.names)} joint names for {len(self.servos)} servos")
        self.limits = joint_limits_within(self.names, self.servos, limits)
        if safe not in ("park", "off"):
            raise ValueError(f"bridge servos: safe={safe!r}; allowed: park, off")
        self.safe = safe
        self.timeout = float(timeout)
        self.own_source = own_source
        self._last = np.full(len(self.servos), np.nan)
        #: Pulses last accepted by the board, µs, per output (0 = off).
        self.pulses_us = [0, 0]
        #: Commands the board clamped (a pulse beyond its own limits).
        self.clamped = 0
        self._open = False

    def open(self) -> BridgeServos:
        """Open the source when the sink owns it, and give it each output's pulse range
        (:attr:`BridgeSource.servo_pulse_limits_us`); the outputs stay as they are."""
        if not self._open:
            if self.own_source:
                self.source.open()
            limits = getattr(self.source, "servo_pulse_limits_us", None)
            if limits is not None:
                # Direct set_servos calls on the shared link are checked against the servos too.
                for servo in self.servos:
                    lo, hi = sorted((servo.min_pulse_us, servo.max_pulse_us))
                    limits[servo.output] = (lo, hi)
            self._open = True
        return self

    def pulses_for(self, positions_rad) -> list[int]:
        """Whole-µs pulse per output for a command (after the limit check; nothing sent).

        Returns
        -------
        list of int, length 2
            ``[output 0, output 1]``, 0 for an output no joint uses.
        """
        pos = self.check_limits(positions_rad)
        out = [0, 0]
        for servo, p in zip(self.servos, pos):
            # The wire field is whole µs (the board's 0.5 µs resolution is unused by v1).
            out[servo.output] = int(round(servo.pulse_for(float(p))))
        return out

    def _send(self, pulses: list[int]) -> None:
        from gimbalkit.devices.bridge.protocol import AckResult
        from gimbalkit.devices.bridge.source import BridgeError

        try:
            ack = self.source.set_servos(pulses[0], pulses[1], timeout=self.timeout)
        except BridgeError as exc:
            raise BridgeServoError(f"bridge servos {self.names}: {exc}") from exc
        if ack.result == AckResult.CLAMPED:
            self.clamped += 1
        self.pulses_us = list(pulses)
        if self.own_source:
            self.source.read(timeout=0)  # samples nobody uses: keep the queue short

    def write(self, positions_rad) -> None:
        """Command every joint, rad: limits checked, then one SET_SERVOS, ACK awaited.

        Raises
        ------
        JointLimitError
            A position outside its limits (nothing is sent).
        BridgeServoError
            No ACK within ``timeout``, or the board refused the command.
        """
        pulses = self.pulses_for(positions_rad)
        self._send(pulses)
        self._last = np.asarray(positions_rad, dtype=np.float64).copy()

    def read(self) -> np.ndarray:
        """The last commanded positions, rad (NaN before the first command)."""
        return self._last.copy()

    def safe_state(self) -> None:
        """Park each servo at its park pulse (``safe="park"``), or switch the outputs off."""
        pulses = [0, 0]
        if self.safe == "park":
            for s in self.servos:
                pulses[s.output] = int(round(s.park_pulse_us)) if s.park_pulse_us else 0
        self._send(pulses)

    def close(self) -> None:
        """Safe state, then release the source if the sink opened it. Safe to call twice."""
        if not self._open:
            return
        self._open = False
        try:
            self.safe_state()
        finally:
            if self.own_source:
                self.source.close()


def bridge_servos(
    port: str | None = None,
    *,
    source=None,
    names: Sequence[str] | None = None,
    limits: Sequence[JointLimits] | None = None,
    min_us=FIRMWARE_MIN_US,
    max_us=FIRMWARE_MAX_US,
    travel=math.pi,
    park_us=FIRMWARE_SAFE_US,
    safe: str = "park",
    baud: int = 1_000_000,
    timeout: float = 0.25,
) -> BridgeServos:
    """Build (unopened) :class:`BridgeServos` on the bridge board's PWM outputs.

    Per-output parameters take one value for both outputs or one per output.

    Parameters
    ----------
    port : str or None
        Open the board on this serial port for the servos only; None: use ``source``.
    source : BridgeSource, optional
        The open IMU source of the same board; required without ``port``.
    names : sequence of str, optional
        Joint names, one per output used (default ``pan``, ``tilt``).
    limits : sequence of JointLimits, optional
        Joint limits, rad (default: each servo's full range).
    min_us, max_us : float or sequence of float
        Pulse range, µs (default the firmware's own clamp, 1000 / 2000).
    travel : float or sequence of float
        Travel over that range, rad, centred on 0 (default π).
    park_us : float or sequence of float
        Pulse held in the safe state, µs (default the firmware's safe pulse, 1500).
    safe : str
        ``park`` (hold the park pulse) or ``off`` (outputs off, servos limp).
    baud : int
        UART baud rate with ``port``.
    timeout : float
        Seconds to wait for each ACK.

    Raises
    ------
    ConfigError
        Neither a port nor the board's source, or more joints than outputs.
    """
    names = None if names is None else [n for n in names if n]
    n = len(names) if names is not None else 2
    if not 1 <= n <= 2:
        raise ConfigError(f"{n} joints named; the board has two outputs")
    servos = [
        BridgeServo(i, float(lo), float(hi), -t / 2, t / 2, p)
        for i, (lo, hi, t, p) in enumerate(
            zip(
                per_item(min_us, n, "min_us"),
                per_item(max_us, n, "max_us"),
                per_item(travel, n, "range_deg"),
                per_item(park_us, n, "park_us"),
            )
        )
    ]
    own = bool(port)
    if port:
        from gimbalkit.devices.bridge.source import BridgeSource

        source = BridgeSource(port, baud)
    elif source is None or not hasattr(source, "set_servos"):
        raise ConfigError(
            "'bridge:' without a port needs the bridge board's open BridgeSource (source.uri = serial:PORT)"
        )
    return BridgeServos(
        source, servos, names=names, limits=limits, safe=safe, timeout=timeout, own_source=own
    )


register_scheme(
    Scheme(
        "bridge",
        "sink",
        bridge_servos,
        lambda target: {"port": target or None},
        {
            "names": Param(listed(word)),
            "min_us": Param(listed(number)),
            "max_us": Param(listed(number)),
            "range_deg": Param(listed(degrees), "travel"),
            "park_us": Param(listed(number)),
            "safe": Param(word),
            "baud": Param(integer),
            "timeout": Param(number),
        },
        inject=("source", "limits", "names"),
    )
)

__all__ = ["BridgeServo", "BridgeServoError", "BridgeServos", "bridge_servos"]
