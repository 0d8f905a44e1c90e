"""Crash-safe logs: a recording SIGKILLed mid-run leaves a file that holds what was
recorded up to the last flush (≤ 1 s), and ``gimbalkit log repair`` makes it readable by
seeking readers and by rosbags (an independent reader)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gimbalkit.cli import main
from gimbalkit.errors import GimbalkitError
from gimbalkit.logs.mcap_repair import mcap_info, repair

#: A child that records a 200 Hz stream (timestamps from its counter, not the clock) and
#: a failsafe event, printing how many samples it queued; it never closes the recorder.
_MCAP_CHILD = """
import sys, time
import numpy as np
from gimbalkit.devices.sample import Sample
from gimbalkit.logs.mcap_log import McapRecorder
rec = McapRecorder(sys.argv[1])
rec.record_event(0.0, "imu lost", "hold")
i = 0
while True:
    rec.record_sample(Sample(i * 0.005, np.zeros(3), np.array([0.0, 0.0, 9.81]), seq=i))
    i += 1
    if i % 100 == 0:
        print(i, flush=True)
    time.sleep(0.002)
"""

_CSV_CHILD = """
import sys, time
import numpy as np
from gimbalkit.devices.sample import Sample
from gimbalkit.logs.csv_log import CsvRecorder
rec = CsvRecorder(sys.argv[1])
i = 0
while True:
    rec.record_sample(Sample(i * 0.005, np.zeros(3), np.array([0.0, 0.0, 9.81]), seq=i))
    i += 1
    if i % 100 == 0:
        print(i, flush=True)
    time.sleep(0.002)
"""


def _record_then_kill(code: str, path: Path, wait_for) -> int:
    """Run a recording child until ``wait_for(path)`` holds (generous deadline), SIGKILL it;
    returns the samples it had queued."""
    proc = subprocess.Popen([sys.executable, "-c", code, str(path)], stdout=subprocess.PIPE, text=True)
    queued = 0
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            queued = int(line)
            if queued >= 600 and wait_for(path):
                break
        else:
            pytest.fail("the recording child never wrote its file")
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
    return queued


def _has_messages(path: Path, n: int) -> bool:
    try:
        return path.exists() and mcap_info(path).messages.get("/imu", 0) >= n
    except GimbalkitError:
        return False


@pytest.mark.slow
def test_sigkilled_mcap_recording_is_repaired_for_seeking_readers_and_rosbags(tmp_path, capsys):
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    cut = tmp_path / "cut.mcap"
    # Wait until at least one flush put 200 samples on disk: the writer flushes by time.
    queued = _record_then_kill(_MCAP_CHILD, cut, lambda p: _has_messages(p, 200))
    info = mcap_info(cut)
    assert not info.complete and info.messages["/imu"] >= 200
    assert info.messages["/gimbalkit/failsafe"] == 1
    # Before repair, a seeking reader fails on the missing footer.
    with cut.open("rb") as fh, pytest.raises(Exception):  # noqa: B017 - mcap's own error types
        list(make_reader(fh).iter_messages())

    fixed = tmp_path / "fixed.mcap"
    assert main(["log", "repair", str(cut), str(fixed)]) == 0
    assert main(["log", "repair", str(cut), str(fixed)]) == 2  # refuses to overwrite
    assert "exists" in capsys.readouterr().err
    kept = info.messages["/imu"]
    with fixed.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == kept + 1
        assert sum(1 for _ in reader.iter_messages(topics=["/imu"])) == kept
    with AnyReader([fixed]) as rd:
        conns = [c for c in rd.connections if c.topic == "/gimbalkit/failsafe"]
        (msg,) = [rd.deserialize(raw, c.msgtype) for c, _, raw in rd.messages(connections=conns)]
        assert json.loads(msg.data) == {"reason": "imu lost", "action": "hold"}
        assert sum(1 for c in rd.connections if c.topic == "/imu") == 1
    # Lost: at most what the child queued in the last second before the kill (~400 at its pace).
    assert queued - kept <= 1000
    assert main(["log", "info", str(fixed)]) == 0
    out = capsys.readouterr().out
    assert "complete   yes" in out and "/imu" in out
    assert main(["log", "info", str(cut)]) == 1


@pytest.mark.slow
def test_sigkilled_csv_recording_leaves_the_rows_written(tmp_path):
    from gimbalkit.logs.csv_log import read_csv

    path = tmp_path / "cut.csv"

    def rows_on_disk(p):
        return p.exists() and p.read_text().count("\n") > 250

    _record_then_kill(_CSV_CHILD, path, rows_on_disk)
    rec = read_csv(path)
    assert len(rec.t) >= 200


def test_repair_refuses_what_is_not_mcap(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    with pytest.raises(GimbalkitError, match="not an MCAP file"):
        repair(junk, tmp_path / "out.mcap")
    with pytest.raises(GimbalkitError, match="no such file"):
        repair(tmp_path / "missing.mcap", tmp_path / "out.mcap")
    with pytest.raises(GimbalkitError, match="must not overwrite"):
        repair(junk, junk)
    assert main(["log", "info", str(junk)]) == 2


def test_rotation_bounds_each_file_and_keeps_every_message(tmp_path):
    import numpy as np

    from gimbalkit.devices.sample import Sample
    from gimbalkit.logs.mcap_log import McapRecorder

    rec = McapRecorder(tmp_path / "run.mcap", rotate_s=0.05, flush_every=0.02)
    n = 0
    deadline = time.monotonic() + 60.0
    while len(rec.paths) < 3 and time.monotonic() < deadline:
        rec.record_sample(Sample(n * 0.001, np.zeros(3), np.array([0.0, 0.0, 9.81]), seq=n))
        n += 1
        time.sleep(0.001)
    rec.close()
    assert len(rec.paths) >= 3 and rec.paths[1].name == "run.0001.mcap"
    infos = [mcap_info(p) for p in rec.paths]
    assert all(i.complete for i in infos)
    assert sum(i.messages.get("/imu", 0) for i in infos) == n
    assert [i.metadata["gimbalkit"]["part"] for i in infos] == [str(k) for k in range(len(infos))]


def test_rotation_by_size_bounds_each_file_and_keeps_every_message(tmp_path):
    import numpy as np

    from gimbalkit.devices.sample import Sample
    from gimbalkit.logs.mcap_log import McapRecorder

    limit = 20_000  # bytes; checked at every flush (every 0.02 s here)
    rec = McapRecorder(tmp_path / "run.mcap", rotate_bytes=limit, flush_every=0.02)
    n = 0
    deadline = time.monotonic() + 60.0
    # The count of files, not the time, ends the loop: however slowly this runs, every
    # file but the last is rotated for its size.
    while len(rec.paths) < 3 and time.monotonic() < deadline:
        rec.record_sample(Sample(n * 0.001, np.zeros(3), np.array([0.0, 0.0, 9.81]), seq=n))
        n += 1
        if n % 50 == 0:
            time.sleep(0.001)
    rec.close()
    assert len(rec.paths) >= 3 and rec.paths[2].name == "run.0002.mcap"
    infos = [mcap_info(p) for p in rec.paths]
    assert all(i.complete for i in infos)
    assert sum(i.messages.get("/imu", 0) for i in infos) == n
    for p in rec.paths[:-1]:
        # rotated once it reached the limit: at least that big, and over it by at most
        # the messages of one flush interval plus the summary written at the end
        assert p.stat().st_size >= limit


def test_rotation_limits_must_be_positive(tmp_path):
    from gimbalkit.logs.mcap_log import McapRecorder

    with pytest.raises(ValueError, match="rotate_bytes=0"):
        McapRecorder(tmp_path / "a.mcap", rotate_bytes=0)
    with pytest.raises(ValueError, match="rotate_s=-1"):
        McapRecorder(tmp_path / "b.mcap", rotate_s=-1)


@pytest.mark.parametrize("fsync", [False, True])
def test_fsync_option_syncs_every_flush_and_the_finished_file(tmp_path, monkeypatch, fsync):
    import numpy as np

    from gimbalkit.devices.sample import Sample
    from gimbalkit.logs.csv_log import CsvRecorder
    from gimbalkit.logs.mcap_log import McapRecorder

    synced: list[int] = []
    real_fsync = os.fsync

    def counting_fsync(fd):
        synced.append(fd)
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", counting_fsync)
    for rec in (
        McapRecorder(tmp_path / "a.mcap", flush_every=0.02, fsync=fsync),
        CsvRecorder(tmp_path / "a.csv", flush_every=0.02, fsync=fsync),
    ):
        fd = rec._fh.fileno()
        n = 0
        deadline = time.monotonic() + 60.0
        # until the periodic flush has run at least twice (counted by the syncs when on;
        # when off, a generous fixed number of samples spans many flush intervals)
        while (synced.count(fd) < 2 if fsync else n < 200) and time.monotonic() < deadline:
            rec.record_sample(Sample(n * 0.001, np.zeros(3), np.array([0.0, 0.0, 9.81]), seq=n))
            n += 1
            time.sleep(0.001)
        during = synced.count(fd)
        rec.close()
        if fsync:
            assert during >= 2 and synced.count(fd) > during  # and once more at close
        else:
            assert synced.count(fd) == 0
