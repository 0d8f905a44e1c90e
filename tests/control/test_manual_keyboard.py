"""The keyboard through a real terminal: a pseudo-terminal pair, in process and end to end.

End to end, ``gimbalkit demo --manual keyboard`` runs as a child process whose controlling
terminal is the pty's slave side; the test types on the master side as a terminal
emulator would (arrow keys as escape sequences, Ctrl-C as the interrupt character) and
waits for what the demo prints (its key help, the status line's ``manual=`` state) with
generous deadlines, never for a fixed time. The assertions are on the report: the
commands and mode changes the pilot recorded, the end of the run, the terminal's settings
afterwards.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import signal
import subprocess
import sys
import termios
import threading
import time

import pytest

from gimbalkit.config import ManualSpec
from gimbalkit.control.manual_input.keyboard import KeyboardReader
from gimbalkit.control.manual_input.keys import KEY_HELP
from gimbalkit.errors import DeviceError

RIGHT, UP = b"\x1b[C", b"\x1b[A"
#: Deadline for anything the demo should print, s (a loaded CI machine starts the twins slowly).
DEADLINE = 90.0


class Collector:
    """Commands posted by a reader, with a wait on how many arrived."""

    def __init__(self):
        self.items = []
        self.cond = threading.Condition()

    def __call__(self, cmd):
        with self.cond:
            self.items.append(cmd)
            self.cond.notify_all()

    def wait(self, n, timeout=30.0):
        with self.cond:
            assert self.cond.wait_for(lambda: len(self.items) >= n, timeout), self.items
        return list(self.items)


def test_reader_sets_cbreak_reads_keys_and_restores_the_terminal():
    master, slave = os.openpty()
    try:
        before = termios.tcgetattr(slave)
        got = Collector()
        reader = KeyboardReader(got, ManualSpec(), fd=slave, help_stream=None).open()
        mode = termios.tcgetattr(slave)
        assert not mode[3] & termios.ICANON and not mode[3] & termios.ECHO
        assert mode[3] & termios.ISIG  # Ctrl-C still interrupts
        # A split escape sequence, a binding, an unbound key.
        os.write(master, b"\x1b[")
        os.write(master, b"Cpz" + UP)
        kinds = [(c.kind, c.detail) for c in got.wait(3)]
        assert kinds == [("rate", "right"), ("park", "'p'"), ("rate", "up")]
        reader.close()
        assert termios.tcgetattr(slave) == before
        reader.close()  # idempotent
    finally:
        os.close(master)
        os.close(slave)


def test_a_closed_terminal_is_a_lost_input():
    master, slave = os.openpty()
    got = Collector()
    reader = KeyboardReader(got, ManualSpec(), fd=slave, help_stream=None).open()
    try:
        os.close(master)  # the terminal window closed: the slave reads EIO or EOF
        (cmd,) = got.wait(1)
        assert cmd.kind == "lost"
    finally:
        reader.close()
        os.close(slave)


def test_keyboard_needs_a_terminal(tmp_path):
    with open(tmp_path / "keys", "w") as fh:
        with pytest.raises(DeviceError, match="not a terminal"):
            KeyboardReader(lambda c: None, fd=fh.fileno()).open()


class Terminal:
    """A child process on the slave side of a pty, its output collected from the master."""

    def __init__(self, argv):
        self.master, slave = os.openpty()
        self.settings_before = termios.tcgetattr(slave)
        self.slave = slave

        def controlling_tty():
            fcntl.ioctl(0, termios.TIOCSCTTY, 0)  # after setsid: the pty is its terminal

        self.proc = subprocess.Popen(
            argv,
            stdin=slave,
            stdout=slave,
            stderr=slave,
            start_new_session=True,
            preexec_fn=controlling_tty,
            env={**os.environ, "COLUMNS": "200"},
        )
        self.out = b""
        self.cond = threading.Condition()
        threading.Thread(target=self._drain, daemon=True).start()

    def _drain(self):
        while True:
            try:
                data = os.read(self.master, 4096)
            except OSError:
                data = b""
            with self.cond:
                if not data:
                    self.cond.notify_all()
                    return
                self.out += data
                self.cond.notify_all()

    def text(self) -> str:
        return self.out.decode("utf-8", "replace")

    def wait_for(self, pattern: str, after: int = 0) -> int:
        """Wait until ``pattern`` (a regex) appears in the output past ``after``; its end."""
        rx = re.compile(pattern.encode())
        with self.cond:
            ok = self.cond.wait_for(
                lambda: rx.search(self.out, after) is not None or self.proc.poll() is not None, DEADLINE
            )
            m = rx.search(self.out, after)
        assert ok and m is not None, f"no {pattern!r} in:\n{self.text()[-3000:]}"
        return m.end()

    def type(self, data: bytes) -> None:
        os.write(self.master, data)

    def finish(self) -> int:
        rc = self.proc.wait(timeout=DEADLINE)
        t_end = time.monotonic() + 10.0
        with self.cond:  # the rest of the output (the report) drained
            while b"report written" not in self.out and b"Traceback" not in self.out:
                if not self.cond.wait(max(0.0, t_end - time.monotonic())):
                    break
        return rc

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        os.close(self.master)
        os.close(self.slave)


def _demo(tmp_path, *extra):
    report = tmp_path / "report.json"
    argv = [sys.executable, "-m", "gimbalkit", "demo", "--manual", "keyboard", "--duration", "120"]
    argv += ["--no-realtime", "--report", str(report), *extra]
    return Terminal(argv), report


@pytest.mark.slow
def test_demo_keyboard_arrow_then_deadman_then_quit(tmp_path):
    term, report = _demo(tmp_path)
    try:
        pos = term.wait_for(re.escape(KEY_HELP.split(":")[0]))
        pos = term.wait_for(r"manual=stabilise", pos)  # the loop is running
        term.type(RIGHT)
        # No more keys: the dead-man rule stops the camera and holds.
        pos = term.wait_for(r"manual=hold\(dead-man\)", pos)
        term.type(b"q")
        rc = term.finish()
        out = term.text()
        assert rc == 0, out
        assert "Traceback" not in out
        assert termios.tcgetattr(term.slave) == term.settings_before
    finally:
        term.close()
    rep = json.loads(report.read_text())
    assert rep["end_reason"] == "stopped" and rep["safe_state_ok"]
    man = rep["manual"]
    assert man["input"] == "keyboard" and man["deadman_trips"] == 1
    assert man["commands"]["rate"] == 1 and man["commands"]["quit"] == 1
    states = [(c["state"], c["why"].split(" ")[0]) for c in man["changes"]]
    assert states == [("manual", "rate"), ("hold", "dead-man:"), ("hold", "quit")]
    start, hold = man["changes"][0], man["changes"][1]
    # Right is clockwise seen from above: the commanded world azimuth went down, at the key
    # rate for as long as the pilot saw it (both times are the loop's, whatever the
    # scheduling: a late cycle trips late and has turned further).
    span = hold["t"] - start["t"]
    assert span >= 0.75
    turned = (start["commanded_az_deg"] - hold["commanded_az_deg"] + 180.0) % 360.0 - 180.0
    assert turned == pytest.approx(20.0 * span, abs=2.0)
    assert abs(hold["commanded_el_deg"] - start["commanded_el_deg"]) < 1.0
    assert [f["reason"] for f in rep["failsafes"]] == ["manual input silent for 0.75 s"]


@pytest.mark.slow
def test_demo_keyboard_modes_and_ctrl_c_leave_the_terminal_as_it_was(tmp_path):
    term, report = _demo(tmp_path)
    try:
        pos = term.wait_for(r"manual=stabilise")
        term.type(b"p")
        pos = term.wait_for(r"manual=park", pos)
        term.type(UP)
        pos = term.wait_for(r"manual=manual man_rate=\+0/\+20°/s", pos)
        term.type(b"c")
        pos = term.wait_for(r"manual=hold", pos)
        term.type(b"s")
        pos = term.wait_for(r"manual=stabilise", pos)
        term.type(b"\x03")  # Ctrl-C: the terminal's interrupt character, SIGINT
        rc = term.finish()
        out = term.text()
        assert rc == 130, out
        assert "Traceback" not in out
        assert "interrupted: the figures cover the part that ran" in out
        assert termios.tcgetattr(term.slave) == term.settings_before
    finally:
        term.close()
    rep = json.loads(report.read_text())
    assert rep["end_reason"] == "interrupted" and rep["safe_state_ok"]
    states = [c["state"] for c in rep["manual"]["changes"]]
    assert states[:4] == ["park", "manual", "hold", "stabilise"]


@pytest.mark.slow
def test_sigterm_still_restores_the_terminal(tmp_path):
    term, _ = _demo(tmp_path)
    try:
        term.wait_for(r"manual=stabilise")
        mode = termios.tcgetattr(term.slave)
        assert not mode[3] & termios.ICANON  # cbreak while it runs
        term.proc.terminate()
        assert term.proc.wait(timeout=DEADLINE) == -signal.SIGTERM  # ended as SIGTERM ends it
        assert termios.tcgetattr(term.slave) == term.settings_before
    finally:
        term.close()


@pytest.mark.slow
def test_run_keyboard_parks_and_quits_on_the_twins(tmp_path, twin_rig):
    cfg = twin_rig('[manual]\ninput = "keyboard"\ndeadman_s = 0.5\n')
    report = tmp_path / "rep.json"
    term = Terminal([sys.executable, "-m", "gimbalkit", "run", "--config", str(cfg), "--report", str(report)])
    try:
        pos = term.wait_for(r"manual=stabilise")  # [manual] input: the keyboard, the config's mode
        term.type(b"p")
        pos = term.wait_for(r"manual=park", pos)
        term.type(b"q")
        rc = term.proc.wait(timeout=DEADLINE)
        assert rc == 0, term.text()
        assert "Traceback" not in term.text()
        assert termios.tcgetattr(term.slave) == term.settings_before
    finally:
        term.close()
    rep = json.loads(report.read_text())
    assert rep["end_reason"] == "stopped" and rep["safe_state_ok"]
    assert rep["manual"]["deadman_s"] == 0.5
    assert [c["state"] for c in rep["manual"]["changes"]] == ["park", "park"]  # park, then quit
