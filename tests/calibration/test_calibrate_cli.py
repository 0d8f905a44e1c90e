"""``gimbalkit calibrate``: the guidance display, the verdict thresholds, the fit from a log and
through the live-source path (a ``log:`` source replayed as fast as possible), and its errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gimbalkit import calibration
from gimbalkit.calibration import quality
from gimbalkit.cli import main
from gimbalkit.commands.calibrate import accel_guidance, coverage_map, mag_guidance, progress_bar
from gimbalkit.devices import Sample
from gimbalkit.logs.mcap_log import McapRecorder
from gimbalsim.board_iron import BoardIron
from gimbalsim.imu_model import SensorErrors
from gimbalsim.motion import Rest, Turn, calibration_dance, scripted_motion

SOFT = np.array([[1.08, 0.03, -0.02], [0.03, 0.94, 0.015], [-0.02, 0.015, 1.0]])
HARD = np.array([22.0, -14.0, 9.0])
ACC_M = np.array([[1.02, 0.01, -0.005], [0.0, 0.98, 0.008], [0.0, 0.0, 1.01]])
ACC_O = np.array([0.3, -0.2, 0.15])


def _write_mcap(path, t, gyr, acc, mag=None):
    with McapRecorder(path) as rec:
        for k in range(len(t)):
            rec.record_sample(Sample(float(t[k]), gyr[k], acc[k], None if mag is None else mag[k]))
    return path


@pytest.fixture(scope="module")
def dance_log(tmp_path_factory):
    """A 100 Hz calibration dance with a known hard/soft iron and accelerometer error, as MCAP."""
    rng = np.random.default_rng(3)
    tr = calibration_dance(100.0)
    mag = BoardIron(HARD, SOFT).distort(tr.mag) + rng.normal(0, 0.15, tr.mag.shape)
    acc = SensorErrors.linear(ACC_M, ACC_O).distort(tr.acc) + rng.normal(0, 0.02, tr.acc.shape)
    gyr = tr.gyr + rng.normal(0, 0.002, tr.gyr.shape)
    return _write_mcap(tmp_path_factory.mktemp("dance") / "dance.mcap", tr.t, gyr, acc, mag)


def _soft_error(fitted: np.ndarray) -> float:
    """How far ``fitted @ SOFT`` is from a multiple of the identity (0 = the shape recovered)."""
    p = fitted @ SOFT
    return float(np.max(np.abs(p / np.mean(np.diag(p)) - np.eye(3))))


# --------------------------------------------------------------------------- display


def test_coverage_map_has_the_hundred_regions_in_six_rows():
    counts = np.zeros(100, dtype=int)
    counts[[0, 1, 16, 50]] = 3
    rows = coverage_map(counts)
    cells = "".join(r.split()[-1] for r in rows)
    assert len(rows) == 6 and len(cells) == 100 and cells.count("#") == 4
    assert rows[0].endswith("#") and rows[5].endswith("#")  # the two caps
    with pytest.raises(ValueError, match=r"\(100,\)"):
        coverage_map(np.zeros(99))


def test_progress_bar_is_clamped():
    assert progress_bar(0.5, 10) == "[#####.....]  50%"
    assert progress_bar(2.0, 4) == "[####] 100%" and progress_bar(-1, 4) == "[....]   0%"


def test_mag_guidance_names_the_missing_axis_of_a_level_spin():
    yaw = np.linspace(0, 2 * math.pi, 400)
    field = np.column_stack([20 * np.cos(yaw), 20 * np.sin(yaw), np.full_like(yaw, -44.0)]) + HARD
    counts, missing, prompt = mag_guidance(field)
    assert "+z" in missing and "points along the field" in prompt
    assert np.count_nonzero(counts) < 40


def test_accel_guidance_counts_still_poses_and_asks_for_the_next():
    rate = 100.0
    tr = scripted_motion([Rest(2.5), Turn((1, 0, 0), math.pi / 2, 1.0), Rest(2.5)], rate)
    poses, missing, prompt = accel_guidance(tr.acc, tr.gyr, rate)
    assert poses == 2 and "-z" in missing and "pointing up" in prompt


# --------------------------------------------------------------------------- verdicts


def test_verdicts_of_a_good_and_a_poor_magnetometer_fit():
    good = calibration.MagCalibration(HARD, np.eye(3), 50.0, coverage=0.95, residual_pct=0.5, samples=1000)
    assert quality.judge_magnetometer(good).good
    poor = calibration.MagCalibration(
        np.array([200.0, 0, 0]), np.eye(3), 90.0, coverage=0.5, residual_pct=6.0, samples=800, outliers=200
    )
    v = quality.judge_magnetometer(poor)
    text = " ".join(v.reasons)
    assert not v.good and v.word == "retry" and len(v.reasons) == 5
    for what in ("coverage 50%", "residual 6.0 %", "field 90.0 µT", "hard iron 200 µT", "20% of the samples"):
        assert what in text
    # A field scaled to a given value is not a finding.
    assert not any(r.startswith("field ") for r in quality.judge_magnetometer(poor, field_fixed=True).reasons)
    skewed = calibration.MagCalibration(
        np.zeros(3), np.diag([8.0, 1.0, 0.125]), 50.0, coverage=0.9, samples=500
    )
    assert any("soft iron" in r for r in quality.judge_magnetometer(skewed).reasons)


def test_the_threshold_edges_are_inclusive():
    edge = calibration.MagCalibration(
        np.zeros(3),
        np.eye(3),
        quality.MAG_FIELD_RANGE_UT[0],
        coverage=quality.MAG_MIN_COVERAGE,
        residual_pct=quality.MAG_MAX_RESIDUAL_PCT,
        samples=900,
        outliers=100,
    )
    assert quality.judge_magnetometer(edge).good


def test_verdicts_of_accelerometer_and_gyro_fits():
    poses = np.array([[9.8, 0, 0], [0, 9.8, 0], [0, 0, 9.8]] * 1)
    few = calibration.AccelCalibration(np.zeros(3), np.eye(3), poses=poses, residual=0.1)
    v = quality.judge_accelerometer(few)
    assert (
        not v.good and any("3 distinct" in r for r in v.reasons) and any("residual" in r for r in v.reasons)
    )
    g = calibration.GyroCalibration(np.radians([0.5, 0, 0]), samples=500, noise=np.full(3, 1e-3))
    v = quality.judge_gyroscope(g, rate=100.0)
    assert not v.good and "5.0 s of still data" in v.reasons[0]
    g.samples = 2000
    assert quality.judge_gyroscope(g, rate=100.0).good
    g.temp_range, g.temp_ref = (25.0, 28.0), 26.5
    assert any("temperature span 3.0" in r for r in quality.judge_gyroscope(g, rate=100.0).reasons)


# --------------------------------------------------------------------------- the command


def test_mag_from_log_recovers_the_distortion_and_writes_the_file(dance_log, tmp_path, capsys):
    out = tmp_path / "cal.toml"
    assert main(["calibrate", "mag", "--from-log", str(dance_log), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "verdict        GOOD" in text
    cal = calibration.load(out)
    assert np.allclose(cal.mag.hard_iron, HARD, atol=0.5)
    assert _soft_error(cal.mag.soft_iron) < 0.01
    assert cal.source == f"log:{dance_log}" and cal.created.endswith("Z")


def test_accel_through_the_live_path_keeps_the_mag_table(dance_log, tmp_path, capsys):
    out = tmp_path / "cal.toml"
    assert main(["calibrate", "mag", "--from-log", str(dance_log), "--out", str(out)]) == 0
    uri = f"log:{dance_log}?speed=max"
    assert main(["calibrate", "accel", "--source", uri, "--out", str(out), "--duration", "60"]) == 0
    captured = capsys.readouterr()
    text = captured.out
    assert "fitted on log:" in captured.err  # the mag table came from another source: said so
    assert "poses" in text and "verdict        GOOD" in text
    cal = calibration.load(out)
    assert cal.mag is not None and cal.accel is not None  # the earlier table kept
    assert np.allclose(cal.accel.offset, ACC_O, atol=0.02)
    assert np.allclose(cal.accel.matrix @ ACC_M, np.eye(3), atol=0.005)


@pytest.mark.slow
def test_plot_draws_an_image(dance_log, tmp_path):
    pytest.importorskip("matplotlib")
    png = tmp_path / "mag.png"
    code = main(
        [
            "calibrate",
            "mag",
            "--from-log",
            str(dance_log),
            "--out",
            str(tmp_path / "c.toml"),
            "--plot",
            str(png),
        ]
    )
    assert code == 0 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_table_top_spin_is_a_retry_naming_the_missing_directions(tmp_path, capsys):
    tr = scripted_motion([Rest(0.5), Turn((0, 0, 1), 4 * math.pi, 8.0)], 100.0)
    log = _write_mcap(tmp_path / "spin.mcap", tr.t, tr.gyr, tr.acc, BoardIron(HARD, SOFT).distort(tr.mag))
    out = tmp_path / "cal.toml"
    assert main(["calibrate", "mag", "--from-log", str(log), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "cannot fit" in err and "one plane" in err and "missing directions" in err
    assert "Traceback" not in err and not out.exists()


def test_a_poor_fit_is_not_written_unless_forced(dance_log, tmp_path, capsys):
    out = tmp_path / "cal.toml"
    # 25 s of the dance: enough to fit, not enough coverage for a good verdict.
    args = [
        "calibrate",
        "mag",
        "--source",
        f"log:{dance_log}?speed=max",
        "--out",
        str(out),
        "--duration",
        "14",
    ]
    assert main(args) == 1
    assert "not written" in capsys.readouterr().err and not out.exists()
    assert main([*args, "--force"]) == 1 and calibration.load(out).mag is not None


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["calibrate", "mag", "--source", "nope:x", "--out", "c.toml"], "error:"),
        (["calibrate", "mag", "--from-log", "missing.mcap", "--out", "c.toml"], "no such file"),
        (["calibrate", "gyro", "--from-log", "x.mcap", "--out", "c.toml", "--duration", "-1"], "--duration"),
    ],
)
def test_errors_are_messages_not_tracebacks(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_mag_on_a_six_axis_log_is_an_error(tmp_path, capsys):
    tr = scripted_motion([Rest(3.0)], 100.0)
    log = _write_mcap(tmp_path / "six.mcap", tr.t, tr.gyr, tr.acc)
    assert main(["calibrate", "mag", "--from-log", str(log), "--out", str(tmp_path / "c.toml")]) == 2
    assert "no magnetometer" in capsys.readouterr().err


class _Tty:
    def __init__(self):
        self.text = ""

    def isatty(self):
        return True

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def test_the_terminal_display_redraws_in_place_and_a_pipe_gets_plain_lines():
    from gimbalkit.commands.calibrate import _Screen

    tty = _Tty()
    screen = _Screen(tty)
    screen.draw(["a", "b", "c"], 0.0, "plain")
    screen.draw(["d", "e", "f"], 0.5, "plain")
    assert tty.text == "a\nb\nc\n\x1b[3F\x1b[Jd\ne\nf\n"  # cursor up 3 lines, clear, redraw

    class Pipe(_Tty):
        def isatty(self):
            return False

    pipe = Pipe()
    screen = _Screen(pipe)
    for t in (0.0, 1.0, 4.9, 5.0, 7.0, 10.1):
        screen.draw(["x"], t, f"t={t}")
    assert pipe.text.splitlines() == ["t=0.0", "t=5.0", "t=10.1"]
