"""``python -m gimbalsim dynamixel``: first stdout line is the pty; the SDK drives it."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import dynamixel_sdk as sdk


def start(*args):
    proc = subprocess.Popen(
        [sys.executable, "-m", "gimbalsim", "dynamixel", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    port = proc.stdout.readline().strip()
    return proc, port


def stop(proc):
    proc.send_signal(signal.SIGTERM)
    try:
        return proc.wait(timeout=60)  # generous: an interpreter's exit on two busy cores
    finally:
        if proc.poll() is None:
            proc.kill()


def ping(pk, ph, servo_id, deadline_s=30.0):
    """The first answered ping of ``servo_id`` within the deadline: ``(model, error)``.

    The twin is another process: on a loaded machine it may not run within one status
    timeout (~0.5 s here), which is a scheduling stall, not a bus fault, so the ping is
    repeated. A late answer to an earlier try is skipped by the SDK (the ID is checked)
    or is the same answer.
    """
    end = time.monotonic() + deadline_s
    while True:
        model, result, error = pk.ping(ph, servo_id)
        if result == sdk.COMM_SUCCESS or time.monotonic() > end:
            return model, result, error


def test_cli_protocol_2_bus():
    proc, port = start("--ids", "1,2", "--model", "xm430", "--baud", "1000000")
    try:
        assert port.startswith("/dev/"), proc.stderr.read()
        ph, pk = sdk.PortHandler(port), sdk.PacketHandler(2.0)
        assert ph.openPort() and ph.setBaudRate(1_000_000)
        assert ping(pk, ph, 1)[:3] == (1020, sdk.COMM_SUCCESS, 0)
        assert ping(pk, ph, 2)[:3] == (1020, sdk.COMM_SUCCESS, 0)
        ph.closePort()
    finally:
        assert stop(proc) == 0


def test_cli_protocol_1_bus():
    proc, port = start("--ids", "5", "--protocol", "1.0")
    try:
        ph, pk = sdk.PortHandler(port), sdk.PacketHandler(1.0)
        assert ph.openPort() and ph.setBaudRate(1_000_000)
        assert ping(pk, ph, 5)[:3] == (12, sdk.COMM_SUCCESS, 0)
        ph.closePort()
    finally:
        assert stop(proc) == 0


def test_cli_rejects_inconsistent_options():
    out = subprocess.run(
        [sys.executable, "-m", "gimbalsim", "dynamixel", "--model", "ax12", "--protocol", "2.0"],
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert out.returncode == 2 and "Protocol 1.0" in out.stderr


def test_readme_example_runs(capsys):
    from pathlib import Path

    readme = Path(__file__).resolve().parents[2] / "README.md"
    text = readme.read_text()
    section = text.split("### Test your code against a simulated Dynamixel bus", 1)[1]
    code = section.split("```python", 1)[1].split("```", 1)[0]
    exec(compile(code, "README.md (Dynamixel example)", "exec"), {})
