"""No file crashes a reader: damaged or hostile logs give a RecordingError naming the file
(issue 20, item 5). Each reader gets a short seeded fuzz run here; tests/fuzz/ has the
long atheris harnesses."""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np
import pytest

from gimbalkit.errors import LogError
from gimbalkit.logs.broad import read_broad
from gimbalkit.logs.matfile import read_matfile
from gimbalkit.logs.recording import RecordingError, read_recording

DATA = Path(__file__).resolve().parents[1] / "data"
EXCERPT = DATA / "broad_05_undisturbed_slow_rotation_with_breaks_B_excerpt.mat"


def mutations(data: bytes, seed: int, count: int):
    """Seeded damaged copies of ``data``: byte flips, cuts, inserted and deleted runs."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        b = bytearray(data)
        kind = rng.integers(4)
        if kind == 0:
            for pos in rng.integers(0, len(b), size=rng.integers(1, 4)):
                b[pos] = int(rng.integers(256))
        elif kind == 1:
            del b[int(rng.integers(0, len(b))) :]
        elif kind == 2:
            pos = int(rng.integers(0, len(b)))
            b[pos:pos] = rng.integers(0, 256, size=int(rng.integers(1, 64))).astype(np.uint8).tobytes()
        else:
            pos = int(rng.integers(0, len(b)))
            del b[pos : pos + int(rng.integers(1, 64))]
        yield bytes(b)


def survives(reader, path: Path, data: bytes, seed: int, count: int) -> int:
    """Feed ``count`` mutations through ``reader``; returns how many it refused (cleanly)."""
    refused = 0
    for k, blob in enumerate(mutations(data, seed, count)):
        path.write_bytes(blob)
        try:
            reader(path)
        except LogError as exc:
            assert str(path) in str(exc), f"mutation {k}: message does not name the file: {exc}"
            refused += 1
    return refused


@pytest.fixture(scope="module")
def uncompressed_mat(tmp_path_factory) -> bytes:
    """The excerpt saved without compression (scipy as the independent writer), so that
    damage reaches the element parser instead of stopping at zlib's checksum."""
    scipy_io = pytest.importorskip("scipy.io")
    m = read_matfile(EXCERPT).variables
    path = tmp_path_factory.mktemp("mat") / "plain.mat"
    scipy_io.savemat(path, {k: v for k, v in m.items()}, do_compression=False)
    return path.read_bytes()


def test_matfile_equals_scipy_on_the_excerpt():
    scipy_io = pytest.importorskip("scipy.io")
    ours = read_matfile(EXCERPT)
    ref = scipy_io.loadmat(EXCERPT)
    assert not ours.skipped
    for key, value in ours.variables.items():
        if key == "info":
            assert value == str(ref["info"][0])
        else:
            assert np.array_equal(
                np.asarray(ref[key], dtype=float), np.asarray(value, dtype=float), equal_nan=True
            )


def test_compressed_mat_fuzz(tmp_path):
    refused = survives(read_broad, tmp_path / "f.mat", EXCERPT.read_bytes(), seed=1, count=300)
    assert refused > 250  # most damage is caught; what is read is whole


def test_uncompressed_mat_fuzz(tmp_path, uncompressed_mat):
    refused = survives(read_broad, tmp_path / "f.mat", uncompressed_mat, seed=2, count=400)
    assert refused > 100


def test_the_byte_that_crashes_scipy_loadmat_is_a_clean_error(tmp_path):
    """Setting the flags byte of the first array to 0xFF marks it complex, global and
    logical; scipy 1.17's loadmat then reads past its data and the process dies with
    SIGSEGV (the reproducer in the docs' reliability page). Ours skips the complex array
    and says the trial lacks it."""
    scipy_io = pytest.importorskip("scipy.io")
    buf = io.BytesIO()
    scipy_io.savemat(buf, {"imu_gyr": np.zeros((10, 3)), "imu_acc": np.ones((10, 3))}, do_compression=False)
    data = bytearray(buf.getvalue())
    data[145] = 0xFF
    p = tmp_path / "crash.mat"
    p.write_bytes(bytes(data))
    assert read_matfile(p).skipped == {"imu_gyr": "complex"}
    with pytest.raises(RecordingError, match="crash.mat: missing key"):
        read_broad(p)


def test_mat_refusals_say_what(tmp_path):
    p = tmp_path / "x.mat"
    p.write_bytes(b"MATLAB 7.3 MAT-file, Platform: GLNXA64, HDF5 schema".ljust(128, b" "))
    with pytest.raises(RecordingError, match="7.3 \\(HDF5\\)"):
        read_broad(p)
    p.write_bytes(b"\x00" * 200)
    with pytest.raises(RecordingError, match="not a level-5 MAT-file"):
        read_broad(p)
    p.write_bytes(b"abc")
    with pytest.raises(RecordingError, match="not a MAT-file"):
        read_broad(p)


def test_truncated_npz_is_a_recording_error(tmp_path):
    buf = io.BytesIO()
    np.savez_compressed(
        buf, imu_gyr=np.zeros((100, 3)), imu_acc=np.zeros((100, 3)), sampling_rate=np.array([[100.0]])
    )
    p = tmp_path / "cut.npz"
    p.write_bytes(buf.getvalue()[:200])
    with pytest.raises(RecordingError, match="cut.npz: not a readable .npz"):
        read_broad(p)
    assert issubclass(zipfile.BadZipFile, Exception)


def csv_bytes() -> bytes:
    lines = ["# rate_hz=100", "t,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z"]
    lines += [f"{i / 100:.2f},0.01,0.0,0.0,0.0,0.0,9.81" for i in range(60)]
    return ("\n".join(lines) + "\n").encode()


def test_csv_fuzz(tmp_path):
    survives(read_recording, tmp_path / "f.csv", csv_bytes(), seed=3, count=400)


def test_csv_with_repeated_times_and_no_rate(tmp_path):
    p = tmp_path / "dup.csv"
    p.write_text("t,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z\n1.0,0,0,0,0,0,9.8\n1.0,0,0,0,0,0,9.8\n")
    with pytest.raises(RecordingError, match="dup.csv"):
        read_recording(p)


def test_non_utf8_csv_names_the_file(tmp_path):
    p = tmp_path / "latin1.csv"
    p.write_bytes(b"# info=caf\xe9\n" + csv_bytes())
    with pytest.raises(RecordingError, match="latin1.csv: not UTF-8"):
        read_recording(p)


def test_mcap_fuzz(tmp_path):
    from gimbalkit.devices import Sample
    from gimbalkit.logs.mcap_log import McapRecorder

    src = tmp_path / "src.mcap"
    rec = McapRecorder(src)
    for i in range(60):
        rec.record_sample(
            Sample(
                t=i / 100,
                gyr=np.array([0.01, 0.0, 0.0]),
                acc=np.array([0.0, 0.0, 9.81]),
                mag=np.array([0.0, 20.0, -40.0]),
                seq=i,
            )
        )
    rec.close()
    survives(read_recording, tmp_path / "f.mcap", src.read_bytes(), seed=4, count=80)
