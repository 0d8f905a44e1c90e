"""Helpers of the CLI tests: the real ``gimbalkit`` command in a subprocess, and twins.

Every test here runs ``python -m gimbalkit ...`` as a user would and checks its stdout,
stderr and exit code. Twins are the real simulators (``python -m gimbalsim ...``) on
pseudo-terminals, read by the real pyserial.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from dataclasses import dataclass, field

import pytest


@dataclass
class Result:
    """What a finished command printed and returned."""

    code: int
    out: str
    err: str


def gimbalkit(*args: str, timeout: float = 120.0, cwd=None) -> Result:
    """Run ``gimbalkit ARGS`` to completion; returns its exit code, stdout and stderr."""
    p = subprocess.run(
        [sys.executable, "-m", "gimbalkit", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    return Result(p.returncode, p.stdout, p.stderr)


@dataclass
class Running:
    """A command running in its own process group, as a terminal's foreground job."""

    proc: subprocess.Popen
    err_lines: list = field(default_factory=list)
    out_lines: list = field(default_factory=list)
    _seen: threading.Event = field(default_factory=threading.Event)
    _marker: str = ""

    def wait_for(self, marker: str, timeout: float = 90.0) -> None:
        """Block until a line containing ``marker`` is printed (stdout or stderr)."""
        self._marker = marker
        if any(marker in line for line in self.err_lines + self.out_lines):
            return
        if not self._seen.wait(timeout):
            self.proc.kill()
            raise AssertionError(
                f"no line with {marker!r} within {timeout:g} s; stderr so far:\n" + "".join(self.err_lines)
            )

    def ctrl_c(self, timeout: float = 60.0) -> Result:
        """Send SIGINT to the whole process group (what Ctrl-C at a terminal does) and wait."""
        os.killpg(self.proc.pid, signal.SIGINT)
        try:
            self.proc.wait(timeout)
        finally:
            for th in self._threads:
                th.join(timeout=10)
        return Result(self.proc.returncode, "".join(self.out_lines), "".join(self.err_lines))


def start(*args: str) -> Running:
    """Start ``gimbalkit ARGS`` in a new process group; read its output as it comes."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "gimbalkit", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        process_group=0,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    run = Running(proc)

    def pump(stream, lines):
        for line in iter(stream.readline, ""):
            lines.append(line)
            if run._marker and run._marker in line:
                run._seen.set()

    run._threads = [
        threading.Thread(target=pump, args=(proc.stdout, run.out_lines), daemon=True),
        threading.Thread(target=pump, args=(proc.stderr, run.err_lines), daemon=True),
    ]
    for th in run._threads:
        th.start()
    return run


@pytest.fixture
def serial_twin(gimbalsim_child):
    """Factory: ``serial_twin(protocol="bridge", *extra)`` starts ``python -m gimbalsim
    serial-imu`` and returns its pty path; every twin is stopped after the test."""

    def make(protocol: str = "bridge", *extra: str) -> str:
        return gimbalsim_child("serial-imu", "--protocol", protocol, *extra)

    return make


@pytest.fixture(name="gimbalkit")
def gimbalkit_fixture():
    """``gimbalkit(*args, timeout=...) -> Result``: the real command, run to completion."""
    return gimbalkit


@pytest.fixture(name="start_gimbalkit")
def start_fixture():
    """``start_gimbalkit(*args) -> Running``: the real command in its own process group;
    killed after the test if still running."""
    runs = []

    def make(*args: str) -> Running:
        runs.append(start(*args))
        return runs[-1]

    yield make
    for r in runs:
        if r.proc.poll() is None:
            r.proc.kill()
            r.proc.wait(timeout=10)
