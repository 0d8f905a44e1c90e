"""``gimbalkit demo``: the whole rig against its simulated twins, no hardware, no arguments.

What runs (the twins in child processes, on pseudo-terminals):

- the simulated serial IMU (``gimbalsim.serial_imu``, or with ``--imu bridge-sim`` the real
  firmware in simavr) streaming the firmware's frames, whose motion *is* the rig base's
  scripted handheld motion; the real ``pyserial`` reads it through
  :class:`~gimbalkit.devices.bridge.source.BridgeSource`;
- the simulated Dynamixel bus (``gimbalsim.dynamixel_sim``, two XL430s), driven by the real
  ``dynamixel-sdk`` through :class:`~gimbalkit.devices.dynamixel.DynamixelJoints`;
- the rig model (``gimbalsim.rig``): the camera moves with the servos' *true* horn angles
  while the base follows the script, which gives the true pointing error;
- the real control loop (:mod:`gimbalkit.control.loop`) at 200 Hz.

The report (printed, and written with ``--report``) carries the loop's figures and the
pointing error after the first 2 s.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
from typing import Any

#: Default run length, s.
DEFAULT_DURATION = 20.0
WARMUP = 2.0


def register(sub) -> None:
    """Add the ``demo`` subcommand."""
    import argparse

    from gimbalkit.commands.view_cmd import add_view_option
    from gimbalkit.control.status import LEGEND

    p = sub.add_parser(
        "demo",
        help="run the simulated rig end to end (no hardware needed)",
        epilog=LEGEND
        + "\n\nThe report ends with a verdict against the documented targets: "
        + ", ".join(f"{w} {'≤' if op == '<=' else '≥'} {b:g}{u}" for _, w, u, op, b in TARGETS)
        + ".",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Run the control loop against the simulated serial IMU and Dynamixel "
        "bus on pseudo-terminals, with a rig model whose camera moves with the "
        "simulated servos while the base follows a scripted handheld motion.",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=DEFAULT_DURATION,
        metavar="S",
        help=f"run length in seconds (default {DEFAULT_DURATION:g})",
    )
    p.add_argument(
        "--no-live",
        action="store_true",
        help="print status lines one per line instead of updating one in place",
    )
    p.add_argument("--report", metavar="FILE.json", help="write the report as JSON")
    p.add_argument("--log", metavar="FILE.mcap", help="record the run (MCAP, ROS 2 types)")
    p.add_argument("--plot", metavar="FILE.png", help="plot pointing error and joints")
    p.add_argument(
        "--ros2",
        nargs="?",
        const="tcp/localhost:7447",
        metavar="ENDPOINT",
        help="publish the rig on ROS 2 (Zenoh; default router tcp/localhost:7447), namespace /gimbal",
    )
    add_view_option(p)
    p.add_argument(
        "--imu",
        choices=("python-sim", "bridge-sim"),
        default="python-sim",
        help="IMU twin: the Python serial simulator (default) or the firmware running in simavr",
    )
    p.add_argument(
        "--baseline",
        choices=("euler",),
        default=None,
        help="drive the servos with the naive Euler-angle baseline instead",
    )
    p.add_argument(
        "--scenario",
        choices=("handheld", "zenith-wrap"),
        default="handheld",
        help="handheld (default) or zenith-wrap: target behind the base across "
        "pan's ±180°, then over the zenith",
    )
    p.add_argument("--rate", type=float, default=200.0, metavar="HZ", help="loop rate (default 200)")
    p.add_argument("--imu-rate", type=int, default=500, metavar="HZ", help="IMU sample rate (default 500)")
    p.add_argument(
        "--no-realtime",
        action="store_true",
        help="do not ask for SCHED_FIFO priority for the loop thread (it is "
        "asked for by default and silently unavailable without privileges)",
    )
    p.add_argument(
        "--cpu",
        type=int,
        default=None,
        metavar="N",
        help="pin the loop thread to CPU N (default: the last CPU when running real-time; -1: do not pin)",
    )
    p.add_argument("--seed", type=int, default=1, help="motion and noise seed (default 1)")
    p.add_argument(
        "--manual",
        metavar="INPUT",
        default=None,
        help="steer the camera: keyboard (this terminal) or gamepad[:/dev/input/eventN] "
        "(evdev; pip install 'gimbalkit[gamepad]'); the report gets a 'manual' section",
    )
    p.add_argument(
        "--servos",
        choices=("dynamixel", "hobby"),
        default="dynamixel",
        help="the rig's servos: two XL430s on the simulated Dynamixel bus (default), or two "
        "MG996R hobby servos on the simulated PCA9685 (real driver, fake SMBus)",
    )
    p.add_argument(
        "--servo-model",
        choices=("realistic", "ideal"),
        default="realistic",
        help="realistic (default): the servos' position loop, motor, payload, backlash, "
        "deadband and pulse frame (gimbalsim.actuators); ideal: the horns follow exactly",
    )
    p.set_defaults(func=run)


def _loop_cpu(args):
    """The CPU the loop is pinned to: the last one (Linux sends most interrupts to CPU 0;
    the twins keep off it), unless asked otherwise or there is only one."""
    if args.cpu is not None:
        return None if args.cpu < 0 else args.cpu
    n = os.cpu_count() or 1
    return n - 1 if n > 1 and not args.no_realtime else None


def _machine_load() -> dict:
    try:
        la = os.getloadavg()
    except OSError:
        la = (math.nan,) * 3
    return {"cpus": os.cpu_count(), "loadavg_1_5_15": [round(x, 2) for x in la]}


def _start_imu(args, scen):
    """Start the IMU twin streaming the scenario's base motion; returns (twin, port, t0).

    ``t0`` is the clock time at which the twin's motion time 0 falls."""
    if args.imu == "bridge-sim":
        try:
            from gimbalsim.bridge_sim import BridgeSimulator
        except ImportError as exc:
            raise SystemExit(
                f"demo --imu bridge-sim: the firmware simulator is not available here ({exc})"
            ) from None
        # The firmware samples the base's motion (a file sampled from it) in simulated
        # time; its t_start is the host time of simulated time 0.
        sim = BridgeSimulator(
            motion=scen.motion,
            mount=scen.rig.mount,
            rate_hz=args.imu_rate,
            motion_duration=args.duration + 30.0,
        )
        try:
            sim.start()
        except Exception as exc:
            raise SystemExit(f"demo --imu bridge-sim: {exc}") from None
        return sim, sim.port, sim.t_start
    from gimbalsim.rig import SerialImuProcess

    sim = SerialImuProcess(scen.name, seed=args.seed, rate_hz=args.imu_rate).start()
    return sim, sim.port, sim.t_start


def run_demo(args) -> dict:
    """Run the demo with parsed arguments; returns the report dict."""
    from gimbalkit.commands.failure import UsageError
    from gimbalkit.config import ManualSpec, manual_input
    from gimbalkit.control.manual_input.session import open_manual_input

    if not (args.duration > 0):
        raise UsageError(f"--duration {args.duration:g}: must be > 0 s")
    choice = getattr(args, "manual", None)
    if choice is not None:
        manual_input(choice)
        if args.baseline:
            raise UsageError("--manual drives the quaternion controller; leave out --baseline")
    # --manual: opened first, so a missing gamepad is named before the twins start; closed
    # (the terminal restored) last.
    with open_manual_input(choice, ManualSpec()) as pilot:
        return _run_rig(args, pilot)


def _run_rig(args, pilot) -> dict:
    """The demo's twins and rig around the loop; returns the report."""
    from gimbalkit.config import AxisConfig, RigConfig, SinkSpec, SourceSpec
    from gimbalkit.control.rig import Rig
    from gimbalkit.control.status import StatusPrinter
    from gimbalkit.devices import SafeState
    from gimbalsim.rig import DynamixelSimProcess, RigTruth, build_scenario

    scen = build_scenario(args.scenario, seed=args.seed)
    rig = scen.rig
    # Shorter switch interval: the servo writer and log threads share the interpreter with
    # the loop, and the default 5 ms slice would be a whole 200 Hz period of latency.
    sys.setswitchinterval(0.0005)
    # Both twins run in child processes, so their work never holds this process's
    # interpreter lock while the loop wants it; the servo truth comes back through
    # shared memory.
    imu_sim, imu_port, t_imu = _start_imu(args, scen)
    bus: Any = None
    rig_devices = None
    printer = StatusPrinter(live=not args.no_live)
    servos = getattr(args, "servos", "dynamixel")
    servo_model = getattr(args, "servo_model", "realistic")
    i2c_bus = None
    try:
        if servos == "hobby":
            from gimbalsim.hobby_sim import HOBBY_DEMO_PART, HobbyPCA9685Twin

            rig = hobby_rig(rig)
            bus = HobbyPCA9685Twin(HOBBY_DEMO_PART, servo_model=servo_model).start()
            i2c_bus = bus.smbus
            sink = SinkSpec("pca9685", {"bus_id": 1, "address": 0x40, "channels": (0, 1)})
            part = HOBBY_DEMO_PART
        else:
            from gimbalkit.control.compensation import PART_GAINS

            bus = DynamixelSimProcess(
                ids=(1, 2), model="xl430", baud=1_000_000, servo_model=servo_model
            ).start()
            part = "xl430"
            sink = SinkSpec(
                "dynamixel",
                {
                    "port": bus.port,
                    "ids": (1, 2),
                    "baud": 1_000_000,
                    "model": "xl430",
                    "gains": (PART_GAINS["xl430"], PART_GAINS["xl430"]),
                },
            )
        truth = RigTruth(rig, scen.motion, bus.positions, t0=t_imu)
        cfg = RigConfig(
            source=SourceSpec("serial", {"port": imu_port, "baud": 1_000_000}),
            sink=sink,
            tuning=demo_tuning(part, servo_model),
            safe_state=SafeState.TORQUE_OFF,
            mount=rig.mount,
            singular=rig.singular,
            camera_forward=rig.camera_forward,
            pan=AxisConfig(
                rig.pan_range.lower, rig.pan_range.upper, rig.pan_servo.zero_offset, rig.pan_servo.direction
            ),
            tilt=AxisConfig(
                rig.tilt_range.lower,
                rig.tilt_range.upper,
                rig.tilt_servo.zero_offset,
                rig.tilt_servo.direction,
            ),
            rate_hz=args.rate,
            stale_timeout=0.1,
            log_path=args.log,
        )
        # A simulator child on a loaded machine can miss the SDK's ~34 ms ping timeout
        # once (a real bus has the same failure after power-up): five attempts.
        rig_devices = Rig.from_config(
            cfg,
            bus=i2c_bus,
            sink_open_attempts=5,
            metadata={
                "rate_hz": args.imu_rate,
                "scenario": scen.name,
                "controller": args.baseline or "quaternion",
            },
        )
        with rig_devices:
            return _run_loop(args, scen, cfg, rig_devices, imu_sim, truth, printer, pilot)
    finally:
        printer.finish()
        for problem in rig_devices.close_errors if rig_devices is not None else ():
            print(f"demo: closing the {problem}", file=sys.stderr)
        imu_sim.stop()
        if bus is not None:
            bus.stop()


def hobby_rig(rig):
    """The scenario's rig with its joints inside a hobby servo's ±90° travel (±85°)."""
    from dataclasses import replace

    from gimbalkit.control.kinematics import JointRange

    lim = math.radians(85.0)
    return replace(rig, pan_range=JointRange(-lim, lim), tilt_range=JointRange(-lim, lim))


def demo_tuning(part: str, servo_model: str):
    """The demo's :class:`~gimbalkit.config.ServoTuning`: the part's documented defaults
    (:data:`gimbalkit.control.compensation.PART_DEFAULTS`); with ideal servos only the
    host's delays are compensated (an exact servo has no lag to lead and no pulse frame:
    the IMU sample's age and the compute, ~2 ms, and the hold over one 200 Hz period,
    2.5 ms)."""
    from gimbalkit.config import ServoTuning
    from gimbalkit.control.compensation import PART_DEFAULTS, PART_GAINS

    c = PART_DEFAULTS[part]
    if servo_model == "realistic":
        latency, lead = c.latency, c.lead
    else:
        latency, lead = 0.0045, (0.0, 0.0)
    g = PART_GAINS.get(part, {})
    return ServoTuning(part, latency, tuple(lead), (dict(g), dict(g)))


def _ros2_on(args, rig_devices, meter):
    """The rig on the ROS 2 graph (namespace /gimbal), publishing the true pointing error too."""
    from gimbalkit.ros2.node import SessionSettings
    from gimbalkit.ros2.rig import rig_on_graph
    from gimbalkit.ros2.settings import Ros2Settings

    settings = Ros2Settings(enabled=True, session=SessionSettings(connect=(args.ros2,)))
    return rig_on_graph(rig_devices, settings, pointing_error=lambda: math.radians(meter.last))


def _run_loop(args, scen, cfg, rig_devices, imu_sim, truth, printer, pilot=None) -> dict:
    """The demo's loop over the opened rig; returns the report."""
    from gimbalkit.commands.view_cmd import attach_view, open_view
    from gimbalkit.control.compensation import CompensatedController
    from gimbalkit.control.loop import LoopSettings, MonotonicClock
    from gimbalkit.control.modes import PointingController
    from gimbalsim.rig import EulerBaselineController, PointingErrorMeter

    source, sink = rig_devices.source, rig_devices.sink
    clock = MonotonicClock()
    t_loop = clock.now()
    if hasattr(imu_sim, "start_motion"):
        # The script (rest, then handheld motion) starts with the loop, so the filter
        # settles during the same 2 s rest whatever the start-up took.
        imu_sim.start_motion(t_loop)
        truth.t0 = t_loop
    mode = scen.mode(t_loop)
    model = cfg.rig_model()
    controller: EulerBaselineController | PointingController | CompensatedController
    if args.baseline == "euler":
        controller = EulerBaselineController(model, mode)
    else:
        controller = PointingController(model, mode, cfg.build_trajectory())
        if cfg.tuning.compensation().active:
            controller = CompensatedController(controller, cfg.tuning.compensation())
    meter = PointingErrorMeter(truth, warmup=WARMUP, t_start=t_loop)
    settings = LoopSettings(
        rate_hz=args.rate,
        stale_timeout=cfg.stale_timeout,
        status_every=0.5 if not args.no_live else 2.0,
        realtime=not args.no_realtime,
        cpu=_loop_cpu(args),
    )
    ros2 = contextlib.ExitStack()  # --ros2: the rig on the graph, with the true pointing error
    observers = [meter] + (ros2.enter_context(_ros2_on(args, rig_devices, meter)) if args.ros2 else [])
    # --view: the live view (true camera pose and pointing error too), off the loop's thread
    view = ros2.enter_context(open_view(args, rig=model, log_path=args.log, truth=True))
    observers += ros2.enter_context(
        attach_view(view, rig_devices, truth=truth, pointing_error=lambda: meter.last)
    )
    if pilot is not None:  # --manual: the keyboard or gamepad steers the camera
        observers.append(pilot)
    loop = rig_devices.loop(
        clock=clock, status=printer, observers=observers, controller=controller, settings=settings
    )
    joints_log = []

    def log_joints(lp, t, o):
        if o is not None:
            joints_log.append((t - t_loop, o.pan, o.tilt, *truth.joints()))

    loop.observers.append(log_joints)
    with ros2:
        loop.run(duration=args.duration)
    printer.finish()
    report = {
        "command": "gimbalkit demo",
        "scenario": scen.name,
        "scenario_description": scen.description,
        "controller": "euler-baseline" if args.baseline else "quaternion",
        "imu": args.imu,
        "imu_rate_hz": source.info.rate_hz or args.imu_rate,
        "filter": cfg.filter_name,
        "servos": getattr(args, "servos", "dynamixel"),
        "servo_part": cfg.tuning.part,
        "servo_model": getattr(args, "servo_model", "realistic"),
        "latency_compensation_ms": round(1000.0 * cfg.tuning.latency, 3),
        "rate_feedforward_lead_ms": [round(1000.0 * x, 3) for x in cfg.tuning.lead],
        "warmup_s": WARMUP,
    }
    report.update(loop.report())
    report.update(meter.summary())
    report["servo_bus_errors"] = {
        n: int(getattr(e, "total", 0)) for n, e in getattr(sink, "errors", {}).items()
    }
    if args.imu == "bridge-sim":
        # Simulated time behind wall time skews the truth's time line by that much.
        report["bridge_sim_lag_s"] = round(float(imu_sim.lag), 4)
    if pilot is not None:
        report["manual"] = pilot.summary()
    report["machine"] = _machine_load()
    report["verdict"] = verdict(report, args.rate)
    if args.plot:
        _plot(args.plot, meter, joints_log, report)
        report["plot"] = args.plot
    if args.log:
        report["log"] = args.log
    if view is not None:
        report["view"] = {"url": view.url, **view.stats}
    return report


def _plot(path, meter, joints_log, report) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise SystemExit("demo --plot needs matplotlib (pip install 'gimbalkit[plot]')") from None
    import numpy as np

    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    a1.plot(meter.all_times, meter.all_errors, lw=0.8)
    a1.axvline(WARMUP, color="grey", ls="--", lw=0.8)
    a1.set_ylabel("pointing error (°)")
    a1.set_title(
        f"gimbalkit demo ({report['scenario']}, {report['controller']}): RMS "
        f"{report['pointing_error_rms_deg']:.2f}°, max {report['pointing_error_max_deg']:.2f}°"
    )
    if joints_log:
        j = np.asarray(joints_log)
        a2.plot(j[:, 0], np.degrees(j[:, 1]), label="pan command")
        a2.plot(j[:, 0], np.degrees(j[:, 2]), label="tilt command")
        a2.plot(j[:, 0], np.degrees(j[:, 3]), ":", label="pan true")
        a2.plot(j[:, 0], np.degrees(j[:, 4]), ":", label="tilt true")
        a2.legend(loc="upper right", fontsize=8)
    a2.set_ylabel("joint (°)")
    a2.set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


_SHOWN = (
    "scenario",
    "controller",
    "imu",
    "cycles",
    "rate_hz",
    "deadline_misses",
    "pointing_error_rms_deg",
    "pointing_error_max_deg",
    "pointing_error_p95_deg",
    "vibration_range_deg",
    "servos",
    "servo_model",
    "servo_errors",
    "imu_dropped",
    "imu_crc_errors",
    "stale_cycles",
    "ik_clamped_cycles",
    "compute_median_us",
    "compute_p99_us",
    "compute_max_us",
    "scheduling",
    "loop_cpu",
    "end_reason",
    "safe_state_ok",
)


#: The demo's documented bars (docs/guides/rig.md, "The demo": default scenario RMS ≤ 1°,
#: max ≤ 3° after the first 2 s, no deadline misses, no servo errors): report key, what
#: it is, unit, comparison and bound. A loaded host misses deadlines first.
TARGETS = (
    ("pointing_error_rms_deg", "pointing RMS", "°", "<=", 1.0),
    ("pointing_error_max_deg", "pointing max", "°", "<=", 3.0),
    ("deadline_misses", "deadline misses", "", "<=", 0),
    ("servo_errors", "servo errors", "", "<=", 0),
)


def verdict(report: dict, loop_rate: float) -> list[dict]:
    """Each target of :data:`TARGETS` against the report: value, bound, met.

    Parameters
    ----------
    report : dict
        The demo's report (``rate_hz`` is the achieved loop rate).
    loop_rate : float
        The loop rate asked for, Hz.

    Returns
    -------
    list of dict
        ``{"what", "key", "value", "target", "op", "unit", "met"}`` per target the report has.
    """
    values = dict(report)
    if report.get("rate_hz") is not None and loop_rate > 0:
        values["rate_fraction"] = float(report["rate_hz"]) / loop_rate
    rows = []
    for key, what, unit, op, bound in TARGETS:
        v = values.get(key)
        if v is None or (isinstance(v, float) and math.isnan(v)):
            continue
        met = v <= bound if op == "<=" else v >= bound
        rows.append(
            {"what": what, "key": key, "value": v, "target": bound, "op": op, "unit": unit, "met": bool(met)}
        )
    return rows


def verdict_lines(rows: list[dict]) -> list[str]:
    """``pointing RMS 0.17° (target ≤ 1°) ✓`` lines, and one overall line."""
    sym = {"<=": "≤", ">=": "≥"}
    out = []
    for r in rows:
        v, b = r["value"], r["target"]
        if r["unit"] == " of target":
            shown, bound = f"{100 * v:.1f}%", f"{100 * b:g}%"
        else:
            shown, bound = (f"{v:.2f}" if isinstance(v, float) else f"{v}") + r["unit"], f"{b:g}{r['unit']}"
        out.append(f"{r['what']} {shown} (target {sym[r['op']]} {bound}) {'✓' if r['met'] else '✗'}")
    met = sum(r["met"] for r in rows)
    out.append(f"verdict: {met} of {len(rows)} targets met" + (" ✓" if met == len(rows) else " ✗"))
    return out


def print_report(report: dict, out=sys.stdout) -> None:
    """Print the report's main figures, one per line, then the verdict against the targets."""
    out.write("gimbalkit demo report\n")
    for key in _SHOWN:
        if key in report:
            v = report[key]
            if isinstance(v, float):
                v = f"{v:.3f}"
            out.write(f"  {key:24s} {v}\n")
    out.write(f"  {'machine':24s} {report['machine']}\n")
    if "manual" in report:
        m = report["manual"]
        out.write(f"  {'manual':24s} {m['input']}: {m['state']}, dead-man trips {m['deadman_trips']}\n")
    if report.get("verdict"):
        if report.get("end_reason") == "interrupted":
            out.write("interrupted: the figures cover the part that ran\n")
        for line in verdict_lines(report["verdict"]):
            out.write(f"{line}\n")


def run(args) -> int:
    """Entry point of ``gimbalkit demo``."""
    report = run_demo(args)
    print_report(report)
    if args.report:
        with open(args.report, "w") as fh:
            json.dump(report, fh, indent=2)
        print(f"report written to {args.report}")
    if report.get("end_reason") == "interrupted":
        return 130
    return 0 if report.get("safe_state_ok") else 1
