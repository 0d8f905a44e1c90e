"""The live view's channels: topics, schemas, encodings and per-channel rates.

One schema set serves the live WebSocket stream and the MCAP file written beside a
``--log`` (every channel of a :class:`foxglove.Context` goes to every sink of it, so a
recording opened later shows the same view).

Geometry uses Foxglove's own message types (protobuf, schema names ``foxglove.*``), which
the 3D panel understands; the signals meant for plots are JSON with a JSON Schema
(schema names ``gimbalkit.*``), so any path of them can be plotted.

Frames (REP-103/105 names, as the ROS 2 topics use): ``world`` (ENU), ``base_link`` (the
rig's base, x forward, y left, z up), ``imu_link`` (the IMU's sensor frame), ``pan_link``,
``tilt_link``, ``camera_link`` (x along the camera's forward axis) and, in the demo,
``camera_true`` (the simulator's true camera pose, in the same world frame).

Rates: the loop runs at 200 Hz by default; a channel is let through at most at its rate
in :data:`RATES_HZ` (Hz) of *message* time (0 = every cycle or sample), because the 3D
panel redraws at the display's rate and plots of a few thousand points per second only
cost the client. Events (``/events``) are never decimated.
"""

from __future__ import annotations

import math

from gimbalkit.control.kinematics import Frames

#: Topic names.
TOPIC_TF = "/tf"
TOPIC_SCENE = "/scene"
TOPIC_CAMERA_POSE = "/camera/pose"
TOPIC_CAMERA_TRUE = "/camera/pose_true"
TOPIC_IMU_RAW = "/imu/raw"
TOPIC_IMU_CALIBRATED = "/imu/calibrated"
TOPIC_ORIENTATION = "/orientation"
TOPIC_FILTER = "/filter/state"
TOPIC_JOINTS = "/joints"
TOPIC_LOOP = "/loop"
TOPIC_POINTING_ERROR = "/pointing_error"
TOPIC_EVENTS = "/events"


#: Maximum rate of each channel, Hz of message time (0: not decimated).
RATES_HZ: dict[str, float] = {
    TOPIC_TF: 50.0,
    TOPIC_SCENE: 10.0,
    TOPIC_CAMERA_POSE: 50.0,
    TOPIC_CAMERA_TRUE: 50.0,
    TOPIC_IMU_RAW: 100.0,
    TOPIC_IMU_CALIBRATED: 100.0,
    TOPIC_ORIENTATION: 100.0,
    TOPIC_FILTER: 20.0,
    TOPIC_JOINTS: 50.0,
    TOPIC_LOOP: 20.0,
    TOPIC_POINTING_ERROR: 50.0,
    TOPIC_EVENTS: 0.0,
}

#: Foxglove message type of the typed (protobuf) channels, by topic.
TYPED: dict[str, str] = {
    TOPIC_TF: "FrameTransforms",
    TOPIC_SCENE: "SceneUpdate",
    TOPIC_CAMERA_POSE: "PoseInFrame",
    TOPIC_CAMERA_TRUE: "PoseInFrame",
    TOPIC_EVENTS: "Log",
}

_VEC3 = {
    "type": "object",
    "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}},
}
_QUAT = {
    "type": "object",
    "properties": {k: {"type": "number"} for k in ("w", "x", "y", "z")},
}
_STAMP = {"type": "number", "description": "message time, s since the Unix epoch"}
_JOINTS = {
    "type": "object",
    "properties": {"pan": {"type": "number"}, "tilt": {"type": "number"}},
}

#: JSON Schemas of the JSON channels, by topic (the ``title`` is the schema name).
JSON_SCHEMAS: dict[str, dict] = {
    TOPIC_IMU_RAW: {
        "title": "gimbalkit.ImuSample",
        "description": "One IMU sample in the sensor frame: gyro rad/s, accelerometer m/s², "
        "magnetometer µT (absent when the IMU has none), temperature °C (absent when none); "
        "on /imu/raw before, on /imu/calibrated after the source's calibration file",
        "type": "object",
        "properties": {
            "t": _STAMP,
            "gyr": _VEC3,
            "acc": _VEC3,
            "mag": _VEC3,
            "temp": {"type": "number"},
            "calibrated": {"type": "boolean", "description": "the source's calibration was applied"},
        },
    },
    TOPIC_ORIENTATION: {
        "title": "gimbalkit.Orientation",
        "description": "The filter's sensor-to-ENU estimate (Hamilton, scalar first) and, for "
        "plots only, intrinsic Z-Y-X yaw, pitch, roll in degrees",
        "type": "object",
        "properties": {
            "t": _STAMP,
            "q": _QUAT,
            "ypr_deg": {
                "type": "object",
                "properties": {k: {"type": "number"} for k in ("yaw", "pitch", "roll")},
            },
        },
    },
    TOPIC_FILTER: {
        "title": "gimbalkit.FilterState",
        "description": "Gyro bias estimate (rad/s, sensor frame, and its norm in °/s), rest "
        "and magnetic-disturbance flags, where the filter has them",
        "type": "object",
        "properties": {
            "t": _STAMP,
            "gyro_bias": _VEC3,
            "gyro_bias_norm_dps": {"type": "number"},
            "at_rest": {"type": "boolean"},
            "mag_disturbed": {"type": "boolean"},
        },
    },
    TOPIC_JOINTS: {
        "title": "gimbalkit.Joints",
        "description": "Joint commands and the servos' present positions (rig joint angles, "
        "degrees), the servo error count and whether the loop holds",
        "type": "object",
        "properties": {
            "t": _STAMP,
            "command_deg": _JOINTS,
            "present_deg": _JOINTS,
            "servo_errors": {"type": "integer"},
            "holding": {"type": "boolean"},
        },
    },
    TOPIC_LOOP: {
        "title": "gimbalkit.LoopTiming",
        "description": "The previous cycle's compute time (µs), the time between the last two "
        "cycles (ms), the deadline misses and cycles so far",
        "type": "object",
        "properties": {
            "t": _STAMP,
            "compute_us": {"type": "number"},
            "period_ms": {"type": "number"},
            "deadline_misses": {"type": "integer"},
            "cycles": {"type": "integer"},
        },
    },
    TOPIC_POINTING_ERROR: {
        "title": "gimbalkit.PointingError",
        "description": "Angle between the camera's true forward axis and the commanded one, "
        "degrees (only where the truth is known: the demo)",
        "type": "object",
        "properties": {"t": _STAMP, "error_deg": {"type": "number"}},
    },
}
# Raw and calibrated samples share one schema (``calibrated`` tells them apart).
JSON_SCHEMAS[TOPIC_IMU_CALIBRATED] = JSON_SCHEMAS[TOPIC_IMU_RAW]

#: Every topic, in the order channels are created.
TOPICS: tuple[str, ...] = (
    TOPIC_TF,
    TOPIC_SCENE,
    TOPIC_CAMERA_POSE,
    TOPIC_CAMERA_TRUE,
    TOPIC_IMU_RAW,
    TOPIC_IMU_CALIBRATED,
    TOPIC_ORIENTATION,
    TOPIC_FILTER,
    TOPIC_JOINTS,
    TOPIC_LOOP,
    TOPIC_POINTING_ERROR,
    TOPIC_EVENTS,
)


class Decimator:
    """Lets a channel through at most ``hz`` times a second of message time.

    Parameters
    ----------
    hz : float
        Maximum rate, Hz; 0 lets everything through.

    Notes
    -----
    The schedule advances by whole periods from the first message, so a 200 Hz stream
    decimated to 50 Hz keeps every fourth message exactly; a gap restarts it.
    """

    def __init__(self, hz: float):
        if not (hz >= 0 and math.isfinite(hz)):
            raise ValueError(f"channel rate must be >= 0 Hz, got {hz!r}")
        self.period = 1.0 / hz if hz > 0 else 0.0
        self.next = -math.inf

    def due(self, t: float) -> bool:
        """True when a message at time ``t`` (s) is to be sent; advances the schedule."""
        if self.period == 0.0:
            return True
        if t + 1e-9 < self.next:
            return False
        nxt = self.next + self.period
        self.next = nxt if math.isfinite(nxt) and nxt > t - self.period else t + self.period
        return True


def create_channels(context, topics=TOPICS) -> dict:
    """The view's channels in a :class:`foxglove.Context`, by topic.

    Parameters
    ----------
    context : foxglove.Context
        Where the channels live (its sinks: the WebSocket server and an MCAP writer).
    topics : iterable of str
        Which of :data:`TOPICS` to create (the demo's truth channels only where truth exists).

    Returns
    -------
    dict
        ``topic -> channel``; typed channels take ``foxglove.messages`` objects, the JSON
        channels dicts.
    """
    import foxglove
    from foxglove import channels as fc

    out = {}
    for topic in topics:
        kind = TYPED.get(topic)
        if kind is not None:
            out[topic] = getattr(fc, f"{kind}Channel")(topic, context=context)
        else:
            out[topic] = foxglove.Channel(
                topic, schema=JSON_SCHEMAS[topic], message_encoding="json", context=context
            )
    return out


__all__ = [
    "Decimator",
    "Frames",
    "JSON_SCHEMAS",
    "RATES_HZ",
    "TOPICS",
    "TYPED",
    "create_channels",
    "TOPIC_CAMERA_POSE",
    "TOPIC_CAMERA_TRUE",
    "TOPIC_EVENTS",
    "TOPIC_FILTER",
    "TOPIC_IMU_CALIBRATED",
    "TOPIC_IMU_RAW",
    "TOPIC_JOINTS",
    "TOPIC_LOOP",
    "TOPIC_ORIENTATION",
    "TOPIC_POINTING_ERROR",
    "TOPIC_SCENE",
    "TOPIC_TF",
]
