"""Shared pytest configuration. Area fixtures live in each area's own conftest."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from hypothesis import settings

# CI (CI=true) runs every property test on the same derandomised examples, so a run
# passes or fails on the code alone, never on which random inputs a run happened to draw;
# a developer's run keeps exploring new inputs (and the examples it finds failing are
# replayed from hypothesis's local database).
settings.register_profile("ci", derandomize=True, database=None, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

REPO = Path(__file__).resolve().parents[1]
#: The project's shared folder (BROAD data, references) sits beside the checkout; a
#: user's clone does not have it, and tests that need it skip.
SHARED = REPO.parent / "shared"
BROAD_DIR = SHARED / "data" / "broad"


@pytest.fixture(scope="session")
def broad_dir() -> Path:
    """The full BROAD data folder, or skip with where to get it."""
    if not (BROAD_DIR / "trials.json").exists():
        pytest.skip(
            "full BROAD data not found at ../shared/data/broad; get it from "
            "the BROAD dataset (Laidig et al., Data 6(7), 2021, doi:10.3390/data6070072)"
        )
    return BROAD_DIR


class GimbalsimChildren:
    """Simulators started as ``python -m gimbalsim ARGS`` children, as real devices are
    separate from the process that uses them; each prints the port it serves on its first
    line of standard output. Call it to start one; :meth:`stop` ends them all."""

    def __init__(self) -> None:
        self._running: list[tuple[subprocess.Popen, object]] = []

    def __call__(self, *argv: str) -> str:
        """Start ``python -m gimbalsim *argv`` and return the port (a path) it printed."""
        err = tempfile.TemporaryFile(mode="w+")  # a file, not a pipe: a chatty child never blocks
        p = subprocess.Popen(
            [sys.executable, "-m", "gimbalsim", *argv], stdout=subprocess.PIPE, stderr=err, text=True
        )
        self._running.append((p, err))
        port = p.stdout.readline().strip()
        if not port.startswith("/"):
            err.seek(0)
            raise AssertionError(
                f"python -m gimbalsim {' '.join(argv)} printed {port!r}, not its port; it said: {err.read()}"
            )
        return port

    def stop(self) -> None:
        """Terminate every child (kill one that does not end in 10 s) and close its files."""
        for p, err in reversed(self._running):
            if p.poll() is None:
                p.terminate()
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
            p.stdout.close()
            err.close()
        self._running.clear()


@pytest.fixture
def gimbalsim_child():
    """``gimbalsim_child(*argv) -> port``: a ``python -m gimbalsim`` simulator in a child
    process (``"serial-imu", "--rate", "200"``, ``"dynamixel", "--ids", "1,2"``, ...);
    every child the test started is stopped after it."""
    children = GimbalsimChildren()
    try:
        yield children
    finally:
        children.stop()


@pytest.fixture
def twin_rig(tmp_path, gimbalsim_child):
    """``twin_rig(extra="", safe_state=None) -> Path``: a ``rig.toml`` in ``tmp_path`` for
    the twins as child processes (a 200 Hz serial IMU and Dynamixel servos 1 and 2), in
    look-at mode; ``extra`` is appended as more TOML tables (``[manual]`` ...)."""

    def make(extra: str = "", safe_state: str | None = None) -> Path:
        imu_port = gimbalsim_child("serial-imu", "--rate", "200")
        dxl_port = gimbalsim_child("dynamixel", "--ids", "1,2")
        safe = f'safe_state = "{safe_state}"\n' if safe_state else ""
        cfg = tmp_path / "rig.toml"
        cfg.write_text(
            f'[source]\nuri = "serial:{imu_port}"\n'
            f'[servos]\nuri = "dynamixel:{dxl_port}?ids=1,2&baud=1000000"\n{safe}'
            '[mode]\nname = "look-at"\ndirection = [1.0, 1.0, 0.2]\n' + extra
        )
        return cfg

    return make


class DynamixelChild:
    """``python -m gimbalsim dynamixel ARGS`` in a child process, which takes fault
    commands on its stdin and answers each with a line on its stderr."""

    def __init__(self, *args: str):
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "gimbalsim", "dynamixel", *args],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.port = self.proc.stdout.readline().strip()
        assert self.port.startswith("/dev/"), self.proc.stderr.read()
        self.proc.stderr.readline()  # the banner

    def command(self, line: str) -> str:
        """Send one fault command (``inject 2 no_reply=always``, ``clear``); its answer."""
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        return self.proc.stderr.readline().strip()

    def close(self) -> None:
        """End the child (continued first, if a test stopped it) and close its pipes."""
        if self.proc.poll() is None:
            os.kill(self.proc.pid, signal.SIGCONT)
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for f in (self.proc.stdin, self.proc.stdout, self.proc.stderr):
            try:
                f.close()
            except OSError:
                pass


@pytest.fixture
def dynamixel_child():
    """A :class:`DynamixelChild` with servos 1 and 2, ended after the test."""
    child = DynamixelChild("--ids", "1,2")
    yield child
    child.close()
