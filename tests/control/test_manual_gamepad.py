"""The gamepad through injected evdev events, and the pilot driving a simulated rig.

There is no ``/dev/uinput`` here to create a virtual gamepad, so the tests build real
``evdev.InputEvent`` and ``evdev.AbsInfo`` values and feed them through the reader's event
path (:meth:`GamepadReader.feed`), the path its thread takes for every event it reads.
Runs are on a simulated clock: every time below is loop time, not wall-clock time.
"""

from __future__ import annotations

import dataclasses
import errno
import math
import sys

import pytest

evdev = pytest.importorskip("evdev")
from evdev import AbsInfo, InputEvent  # noqa: E402
from evdev import ecodes as e  # noqa: E402

from gimbalkit.config import ManualSpec  # noqa: E402
from gimbalkit.control.manual_input.actions import Command  # noqa: E402
from gimbalkit.control.manual_input.gamepad import (  # noqa: E402
    GamepadMapper,
    GamepadReader,
    open_error,
    open_gamepad,
)
from gimbalkit.control.manual_input.pilot import ManualPilot  # noqa: E402
from gimbalkit.control.targets import az_el_from_direction  # noqa: E402
from gimbalkit.errors import DeviceError  # noqa: E402

D = math.radians
#: An Xbox-style stick: signed 16-bit, centred (the kernel's xpad driver reports these ranges).
STICK = {
    e.ABS_X: AbsInfo(value=0, min=-32768, max=32767, fuzz=16, flat=128, resolution=0),
    e.ABS_Y: AbsInfo(value=0, min=-32768, max=32767, fuzz=16, flat=128, resolution=0),
}


def ev(t, type_, code, value):
    """A real evdev event stamped ``t`` s (its own timestamp; the loop uses its own clock)."""
    sec = int(t)
    return InputEvent(sec, int(round((t - sec) * 1e6)), type_, code, value)


def syn(t):
    return ev(t, e.EV_SYN, e.SYN_REPORT, 0)


def test_mapper_turns_stick_frames_into_rates_and_buttons_into_actions():
    spec = ManualSpec()
    m = GamepadMapper(spec, STICK)
    assert m.handle(ev(0, e.EV_ABS, e.ABS_X, 32767)) == []  # nothing until the frame ends
    (cmd,) = m.handle(syn(0))
    assert cmd.kind == "rate"
    assert cmd.right == pytest.approx(spec.max_rate, rel=1e-4)
    assert cmd.up == pytest.approx(0.0)
    # Stick forward is evdev's negative Y: nose up.
    m.handle(ev(0, e.EV_ABS, e.ABS_Y, -32768))
    (cmd,) = m.handle(syn(0))
    assert cmd.up == pytest.approx(spec.max_rate)
    assert m.handle(syn(0)) == [Command("alive")]  # an unchanged frame is only activity
    # Inside the deadzone: no rate.
    m.handle(ev(0, e.EV_ABS, e.ABS_X, 2000))
    m.handle(ev(0, e.EV_ABS, e.ABS_Y, -2000))
    (cmd,) = m.handle(syn(0))
    assert (cmd.right, cmd.up) == (0.0, 0.0)
    # Buttons: the press, not the release, and only mapped ones.
    assert m.handle(ev(0, e.EV_KEY, e.BTN_WEST, 1)) == [Command("park", detail="BTN_WEST")]
    assert m.handle(ev(0, e.EV_KEY, e.BTN_WEST, 0)) == []
    assert m.handle(ev(0, e.EV_KEY, e.BTN_TL, 1)) == []


def test_inverted_tilt_and_other_axes_and_buttons_from_the_config():
    spec = dataclasses.replace(
        ManualSpec(), invert_tilt=True, pan_axis="ABS_RX", tilt_axis="ABS_RY", buttons={"BTN_START": "quit"}
    )
    axes = {e.ABS_RX: AbsInfo(512, 0, 1023, 0, 0, 0), e.ABS_RY: AbsInfo(512, 0, 1023, 0, 0, 0)}
    m = GamepadMapper(spec, axes)
    m.handle(ev(0, e.EV_ABS, e.ABS_RY, 0))
    (cmd,) = m.handle(syn(0))
    assert cmd.up == pytest.approx(-spec.max_rate)
    assert m.handle(ev(0, e.EV_KEY, e.BTN_START, 1))[0].kind == "quit"
    with pytest.raises(DeviceError, match="no ABS_X axis"):
        GamepadMapper(ManualSpec(), axes)
    with pytest.raises(DeviceError, match="ABS_NOPE"):
        GamepadMapper(dataclasses.replace(ManualSpec(), pan_axis="ABS_NOPE"), STICK)


def test_events_after_syn_dropped_are_discarded_until_the_next_report():
    m = GamepadMapper(ManualSpec(), STICK)
    m.handle(ev(0, e.EV_SYN, e.SYN_DROPPED, 0))
    assert m.dropped
    assert m.handle(ev(0, e.EV_ABS, e.ABS_X, 32767)) == []
    assert m.handle(ev(0, e.EV_KEY, e.BTN_WEST, 1)) == []
    assert m.ends_drop(syn(0))
    (cmd,) = m.handle(syn(0))
    # The discarded X was not applied; the reader re-reads the axes (resync) before this report.
    assert not m.dropped and cmd.kind == "rate" and cmd.right == 0.0
    m.resync({e.ABS_X: AbsInfo(-32768, -32768, 32767, 0, 0, 0)})
    assert m.handle(syn(0))[0].right == pytest.approx(-ManualSpec().max_rate)


class Script:
    """A loop observer that feeds evdev events to the reader at given loop times."""

    def __init__(self, reader, events):
        self.reader = reader
        self.events = sorted(events, key=lambda x: x[0])

    def __call__(self, loop, t, out):
        while self.events and self.events[0][0] <= t:
            _, event = self.events.pop(0)
            self.reader.feed(event)


def _drive(sim_rig, events, duration, spec=None):
    spec = spec or ManualSpec()
    sim = sim_rig()
    pilot = ManualPilot(spec, "gamepad:injected")
    reader = GamepadReader(pilot.post, spec)
    reader.attach(STICK)
    # The script runs first, then the pilot: both in the loop's thread, every cycle.
    sim.loop.observers[:0] = [Script(reader, events), pilot]
    seen = []
    sim.loop.observers.append(lambda lp, t, out: seen.append((t, out)))
    sim.loop.run(duration=duration)
    return sim, pilot, seen


def _az(entry):
    return entry["commanded_az_deg"]


def test_a_full_stick_moves_the_camera_right_then_the_deadman_holds(sim_rig):
    spec = ManualSpec()
    events = [(3.0, ev(3.0, e.EV_ABS, e.ABS_X, 32767)), (3.0, syn(3.0))]
    sim, pilot, seen = _drive(sim_rig, events, 6.0, spec)
    start, hold = pilot.changes[0], pilot.changes[1]
    assert start["state"] == "manual" and start["t"] == pytest.approx(3.0, abs=0.01)
    assert hold["state"] == "hold" and "dead-man" in hold["why"]
    # The stick sent nothing after its one frame: the rule held the camera after the timeout.
    assert hold["t"] - start["t"] == pytest.approx(spec.deadman, abs=0.01)
    assert pilot.deadman.trips == 1 and pilot.state == "hold"
    assert [f.reason for f in sim.loop.stats.failsafes] == ["manual input silent for 0.75 s"]
    # It turned right (azimuth decreasing, ENU) by about rate x timeout, through the
    # trajectory's acceleration limit.
    turned = math.remainder(D(_az(start) - _az(hold)), 2 * math.pi)
    assert math.degrees(turned) == pytest.approx(math.degrees(spec.max_rate) * spec.deadman, rel=0.15)
    # And then held that world pointing: the last commands point where the hold left it.
    last = seen[-1][1].commanded
    assert math.degrees(az_el_from_direction(last)[0]) == pytest.approx(
        _az(hold) - math.degrees(spec.max_rate) * 0.01, abs=2.0
    )


def test_stick_noise_keeps_it_moving_and_the_joint_limit_clamps_without_windup(sim_rig):
    # Full left with a jittering count every 0.2 s (real sticks' noise) for 5 s: 300° at
    # 60°/s, far past the pan limit of 170°; then full right.
    events = []
    for k in range(26):
        t = 3.0 + 0.2 * k
        events += [(t, ev(t, e.EV_ABS, e.ABS_X, -32768 + (k % 2))), (t, syn(t))]
    events += [(8.2, ev(8.2, e.EV_ABS, e.ABS_X, 32767)), (8.2, syn(8.2))]
    sim, pilot, seen = _drive(sim_rig, events, 9.2)
    # The noise kept the rule from tripping; only the silence after the last frame did.
    assert pilot.deadman.trips == 1
    assert [c["t"] for c in pilot.changes if "dead-man" in c["why"]] == [pytest.approx(8.95, abs=0.01)]
    assert sim.loop.stats.clamped > 0  # the IK clamped the manual pointing, counted as always
    pans = [out.pan for t, out in seen if out is not None]
    limit = sim.rig.pan_range
    assert all(limit.lower - 1e-9 <= p <= limit.upper + 1e-9 for p in pans)
    at_limit = [out.pan for t, out in seen if out is not None and 8.0 <= t < 8.2]
    after = [out.pan for t, out in seen if out is not None and 8.85 <= t < 8.95]
    assert max(at_limit) == pytest.approx(limit.upper, abs=D(1.0))
    # No windup: 0.65 s of full right brings the pan well off the limit at once.
    assert limit.upper - after[-1] > D(30)


def test_buttons_park_and_go_back_to_the_rigs_mode(sim_rig):
    events = [
        (3.0, ev(3.0, e.EV_KEY, e.BTN_WEST, 1)),
        (3.0, syn(3.0)),
        (5.5, ev(5.5, e.EV_KEY, e.BTN_EAST, 1)),
        (5.5, syn(5.5)),
    ]
    sim, pilot, seen = _drive(sim_rig, events, 8.0)
    assert [c["state"] for c in pilot.changes] == ["park", "stabilise"]
    parked = [out for t, out in seen if out is not None and 5.0 <= t < 5.5]
    assert all(abs(o.pan) < D(1.0) and abs(o.tilt) < D(1.0) for o in parked)
    assert sim.loop.controller.mode is pilot.rig_mode
    # Back on the rig's own mode the pointing error against its target settles again.
    assert sim.meter.summary()["pointing_error_rms_deg"] < 5.0


def test_a_lost_gamepad_holds_at_once(sim_rig):
    sim = sim_rig()
    pilot = ManualPilot(ManualSpec(), "gamepad:injected")
    posted = []

    def script(lp, t, out):
        if not posted and t >= 3.0:
            pilot.post(Command("rate", right=D(30), up=0.0))
            posted.append(t)
        elif len(posted) == 1 and t >= 3.3:
            pilot.post(Command("lost", detail="/dev/input/event7: No such device"))
            posted.append(t)

    sim.loop.observers[:0] = [script, pilot]
    sim.loop.run(duration=4.0)
    assert pilot.state == "lost" and pilot.right == 0.0
    assert "manual input lost: /dev/input/event7: No such device" in [
        f.reason for f in sim.loop.stats.failsafes
    ]
    assert pilot.summary()["lost"].startswith("/dev/input/event7")
    assert sim.loop.status_fields["manual"] == "lost"


def test_open_errors_name_the_path_and_the_fix(tmp_path, monkeypatch):
    spec = ManualSpec()
    with pytest.raises(DeviceError, match="no input devices in .*plug the gamepad in"):
        open_gamepad(None, spec, input_dir=str(tmp_path))
    with pytest.raises(DeviceError, match="event99: no such input device"):
        open_gamepad(str(tmp_path / "event99"), spec)
    (tmp_path / "event0").write_bytes(b"")  # not an input device: its ioctls fail
    with pytest.raises(DeviceError, match="none of the input devices .* is a gamepad"):
        open_gamepad(None, spec, input_dir=str(tmp_path))
    err = open_error("/dev/input/event3", PermissionError(errno.EACCES, "Permission denied"))
    assert "/dev/input/event3: permission denied" in str(err) and "input' group" in str(err)
    monkeypatch.setitem(sys.modules, "evdev", None)  # as if the extra were not installed
    with pytest.raises(DeviceError, match=r"pip install 'gimbalkit\[gamepad\]'"):
        open_gamepad(None, spec)


def test_a_rig_in_manual_mode_is_driven_from_the_first_cycle_and_ros2_may_take_over(sim_rig):
    from gimbalkit.control.modes import LookAt, Manual

    sim = sim_rig(mode=Manual())
    pilot = ManualPilot(ManualSpec(), "keyboard")
    other = LookAt(direction=(0.0, 1.0, 0.0))

    def script(lp, t, out):
        if abs(t - 3.0) < 1e-9:
            lp.controller.mode = other  # as the ROS 2 mode topic switches it
        if abs(t - 3.5) < 1e-9:
            pilot.post(Command("rate", right=D(10), detail="right"))

    sim.loop.observers[:0] = [pilot, script]
    states = []
    sim.loop.observers.append(lambda lp, t, out: states.append((round(t, 3), pilot.state)))
    sim.loop.run(duration=4.0)
    assert dict(states)[2.0] == "hold"  # the rig's manual mode, through the pilot, still
    assert dict(states)[3.2] == "look-at"  # switched by someone else: the pilot says so
    assert dict(states)[3.8] == "manual"  # and the next rate takes the controller back
    assert sim.loop.controller.mode is pilot.manual
