"""The Foxglove layout shipped with gimbalkit (``gimbalkit view --layout PATH`` writes it).

The layout is built with the SDK's own layout types (:mod:`foxglove.layouts`, layout
format version 1) by :func:`build_layout`; the package ships the result as
``gimbalkit/view/layout.json`` so writing it needs no SDK (a test keeps the two equal).

Panels, left to right: a 3D panel (fixed frame ``world``: the transform tree, the
pointing ray, target and commanded arrows, the base plate, the estimated and true camera
poses as axes) above the event log; on the right, tabs of plots: *IMU* (raw and
calibrated gyro, accelerometer, magnetometer), *Estimate* (yaw/pitch/roll, quaternion,
gyro bias, rest and magnetic-disturbance flags), *Servos* (pan and tilt commands against
present positions, servo errors), *Loop* (compute time, cycle period, deadline misses,
pointing error).
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

from gimbalkit.view import channels as ch

#: The shipped layout's file name inside the package.
LAYOUT_FILE = "layout.json"


def _plot(fl, title: str, series, y_label: str):
    return fl.PlotPanel(
        title=title,
        config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=v, label=label, timestamp_method="logTime") for v, label in series],
            show_legend=True,
            legend_display="floating",
            y_axis_label=y_label,
            is_synced=True,
        ),
    )


def _xyz(topic: str, field: str, what: str):
    return [(f"{topic}.{field}.{a}", f"{what} {a}") for a in "xyz"]


def build_layout():
    """The layout as a :class:`foxglove.layouts.Layout` (needs foxglove-sdk).

    Returns
    -------
    foxglove.layouts.Layout
    """
    import foxglove.layouts as fl

    three_d = fl.ThreeDeePanel(
        title="Rig",
        config=fl.ThreeDeeConfig(
            fixed_frame="world",
            follow_tf="base_link",
            topics={
                ch.TOPIC_SCENE: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                ch.TOPIC_CAMERA_POSE: fl.BaseRendererPoseTopicSettings(
                    visible=True, type="axis", axis_scale=0.6
                ),
                ch.TOPIC_CAMERA_TRUE: fl.BaseRendererPoseTopicSettings(
                    visible=True, type="axis", axis_scale=0.4
                ),
            },
        ),
    )
    log = fl.LogPanel(title="Events", config=fl.LogConfig(topic_to_render=ch.TOPIC_EVENTS, show_level=True))
    raw, cal = ch.TOPIC_IMU_RAW, ch.TOPIC_IMU_CALIBRATED
    imu = fl.StackContainer(
        panels=[
            fl.StackItem(
                panel=_plot(fl, "Gyro", _xyz(raw, "gyr", "raw") + _xyz(cal, "gyr", "cal"), "rad/s"), size=1
            ),
            fl.StackItem(
                panel=_plot(fl, "Accelerometer", _xyz(raw, "acc", "raw") + _xyz(cal, "acc", "cal"), "m/s²"),
                size=1,
            ),
            fl.StackItem(
                panel=_plot(fl, "Magnetometer", _xyz(raw, "mag", "raw") + _xyz(cal, "mag", "cal"), "µT"),
                size=1,
            ),
        ]
    )
    o, f = ch.TOPIC_ORIENTATION, ch.TOPIC_FILTER
    estimate = fl.StackContainer(
        panels=[
            fl.StackItem(
                panel=_plot(
                    fl,
                    "Yaw, pitch, roll (display only)",
                    [(f"{o}.ypr_deg.{a}", a) for a in ("yaw", "pitch", "roll")],
                    "°",
                ),
                size=1,
            ),
            fl.StackItem(panel=_plot(fl, "Quaternion", [(f"{o}.q.{a}", a) for a in "wxyz"], ""), size=1),
            fl.StackItem(
                panel=_plot(
                    fl,
                    "Gyro bias",
                    _xyz(f, "gyro_bias", "bias") + [(f"{f}.gyro_bias_norm_dps", "|bias| °/s")],
                    "rad/s",
                ),
                size=1,
            ),
            fl.StackItem(
                panel=fl.StateTransitionsPanel(
                    title="Rest and magnetic disturbance",
                    config=fl.StateTransitionsConfig(
                        paths=[
                            fl.StateTransitionsSeries(value=f"{f}.at_rest", label="at rest"),
                            fl.StateTransitionsSeries(value=f"{f}.mag_disturbed", label="mag disturbed"),
                        ],
                        is_synced=True,
                    ),
                ),
                size=0.6,
            ),
        ]
    )
    j = ch.TOPIC_JOINTS
    servos = fl.StackContainer(
        panels=[
            fl.StackItem(
                panel=_plot(
                    fl, "Pan", [(f"{j}.command_deg.pan", "command"), (f"{j}.present_deg.pan", "present")], "°"
                ),
                size=1,
            ),
            fl.StackItem(
                panel=_plot(
                    fl,
                    "Tilt",
                    [(f"{j}.command_deg.tilt", "command"), (f"{j}.present_deg.tilt", "present")],
                    "°",
                ),
                size=1,
            ),
            fl.StackItem(
                panel=_plot(fl, "Servo errors", [(f"{j}.servo_errors", "servo errors")], "count"), size=0.6
            ),
        ]
    )
    lp, pe = ch.TOPIC_LOOP, ch.TOPIC_POINTING_ERROR
    loop = fl.StackContainer(
        panels=[
            fl.StackItem(panel=_plot(fl, "Compute time", [(f"{lp}.compute_us", "compute")], "µs"), size=1),
            fl.StackItem(panel=_plot(fl, "Cycle period", [(f"{lp}.period_ms", "period")], "ms"), size=1),
            fl.StackItem(
                panel=_plot(fl, "Deadline misses", [(f"{lp}.deadline_misses", "deadline misses")], "count"),
                size=0.6,
            ),
            fl.StackItem(
                panel=_plot(fl, "Pointing error (demo)", [(f"{pe}.error_deg", "true pointing error")], "°"),
                size=1,
            ),
        ]
    )
    left = fl.SplitContainer(
        direction="column",
        items=[fl.SplitItem(proportion=3, content=three_d), fl.SplitItem(proportion=1, content=log)],
    )
    right = fl.TabContainer(
        tabs=[
            fl.TabItem(title="IMU", content=imu),
            fl.TabItem(title="Estimate", content=estimate),
            fl.TabItem(title="Servos", content=servos),
            fl.TabItem(title="Loop", content=loop),
        ]
    )
    return fl.Layout(
        content=fl.SplitContainer(
            direction="row",
            items=[fl.SplitItem(proportion=3, content=left), fl.SplitItem(proportion=2, content=right)],
        )
    )


def layout_json() -> str:
    """The layout built now, as indented JSON text (what the shipped file holds)."""
    return json.dumps(json.loads(build_layout().to_json()), indent=1, ensure_ascii=False) + "\n"


def shipped_layout() -> str:
    """The layout file shipped in the package, as text (no SDK needed)."""
    return resources.files("gimbalkit.view").joinpath(LAYOUT_FILE).read_text(encoding="utf-8")


def write_layout(path) -> Path:
    """Write the shipped layout to ``path`` (a file, or a folder to put ``gimbalkit-layout.json`` in).

    Returns
    -------
    pathlib.Path
        The file written.
    """
    p = Path(path)
    if p.is_dir():
        p = p / "gimbalkit-layout.json"
    p.write_text(shipped_layout(), encoding="utf-8")
    return p


__all__ = ["LAYOUT_FILE", "build_layout", "layout_json", "shipped_layout", "write_layout"]
