"""``gimbalkit publish --source URI``: an IMU on the ROS 2 graph, with no rig (a driver node).

Every sample of the source goes out as ``<namespace>/imu/data_raw`` (``sensor_msgs/Imu``,
orientation not provided) and, with a magnetometer, ``<namespace>/imu/mag``
(``sensor_msgs/MagneticField``, tesla), over Zenoh in rmw_zenoh's format, so ROS 2 Jazzy
nodes with ``RMW_IMPLEMENTATION=rmw_zenoh_cpp`` see them. Like a ROS node it connects to
the router at ``tcp/localhost:7447`` and listens on loopback only unless told otherwise.
"""

from __future__ import annotations

import sys
import time


def register(sub) -> None:
    """Add the ``publish`` subcommand."""
    p = sub.add_parser(
        "publish",
        help="publish an IMU source on a ROS 2 graph (Zenoh, rmw_zenoh format)",
        description="Read IMU samples from a source URI and publish them as ROS 2 sensor_msgs/Imu "
        "and sensor_msgs/MagneticField over Zenoh (needs the ros2 extra).",
    )
    p.add_argument("--source", required=True, metavar="URI", help="sample source, e.g. serial:/dev/ttyUSB0")
    p.add_argument("--namespace", default="/gimbal", help="ROS namespace of the topics (default /gimbal)")
    p.add_argument("--domain", type=int, default=0, metavar="ID", help="ROS_DOMAIN_ID (default 0)")
    p.add_argument("--mode", choices=("peer", "client"), default="peer", help="Zenoh mode (default peer)")
    p.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help="Zenoh endpoint to connect to, repeatable (default the router at tcp/localhost:7447)",
    )
    p.add_argument(
        "--listen",
        action="append",
        metavar="ENDPOINT",
        help="Zenoh endpoint to listen on, repeatable (default loopback only: tcp/127.0.0.1:0)",
    )
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
    p.set_defaults(func=run)


def run(args) -> int:
    """Entry point of ``gimbalkit publish``."""
    from gimbalkit.devices import open_source
    from gimbalkit.errors import GimbalkitError
    from gimbalkit.ros2.node import DEFAULT_CONNECT, DEFAULT_LISTEN, Node, SessionSettings
    from gimbalkit.ros2.topics import SamplePublisher

    if args.duration is not None and not args.duration > 0:
        print(f"gimbalkit publish: --duration must be > 0 s, got {args.duration}", file=sys.stderr)
        return 2
    try:
        settings = SessionSettings(
            domain=args.domain,
            namespace=args.namespace,
            mode=args.mode,
            connect=tuple(args.connect or DEFAULT_CONNECT),
            listen=tuple(args.listen or DEFAULT_LISTEN),
        )
        source = open_source(args.source)
        with source, Node("gimbalkit_imu", settings) as node:
            pub = SamplePublisher(node)
            print(
                f"publishing {args.source} as {pub.raw.topic} and {pub.mag.topic} "
                f"(domain {settings.domain}, {settings.mode}, connect {', '.join(settings.connect)})",
                file=sys.stderr,
            )
            t_end = None if args.duration is None else time.monotonic() + args.duration
            try:
                while t_end is None or time.monotonic() < t_end:
                    wait = 0.1 if t_end is None else max(0.0, min(0.1, t_end - time.monotonic()))
                    for s in source.read(timeout=wait):
                        pub.publish(s)
            except EOFError:
                pass
            print(f"published {pub.raw.published} imu, {pub.mag.published} mag messages", file=sys.stderr)
    except GimbalkitError as exc:
        print(f"gimbalkit publish: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"gimbalkit publish: {args.source}: {exc}", file=sys.stderr)
        return 1
    return 0
