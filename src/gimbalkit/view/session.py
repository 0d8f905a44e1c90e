"""A live-view session: the Foxglove WebSocket server, the MCAP file, the channels and
the publisher, and how the loop, ``record`` and ``replay`` feed them.

>>> with ViewSession(("127.0.0.1", 0), rig=cfg.rig_model()) as view:   # doctest: +SKIP
...     with view.attach(rig) as observers:
...         rig.run(duration=10.0, observers=observers)

Recording: with ``log_path`` the session writes every channel to that MCAP file through
the SDK's writer (:func:`foxglove.open_mcap`) in the same :class:`foxglove.Context` as the
server, so the file carries exactly the live schemas and messages. The commands put it
*beside* the rig's own log (``run.mcap`` → ``run.view.mcap``, :func:`view_log_path`): the
rig's log keeps its ROS 2 types for ``ros2 bag play`` and ``gimbalkit replay``, and
Foxglove opens both files together.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from pathlib import Path

from gimbalkit.devices.sample_tap import SampleTap
from gimbalkit.errors import ConfigError
from gimbalkit.view import channels as ch
from gimbalkit.view.address import is_loopback
from gimbalkit.view.loop_view import LoopView, SinkTap
from gimbalkit.view.messages import MessageBuilder, StampClock
from gimbalkit.view.publisher import Schedule, ViewPublisher
from gimbalkit.view.snapshot import Event, Snapshot


class ViewUnavailable(ConfigError):
    """The ``view`` extra (foxglove-sdk) is not installed."""


def import_foxglove():
    """The ``foxglove`` module; :class:`ViewUnavailable` with the install command when missing."""
    try:
        import foxglove
        import foxglove.channels  # noqa: F401 - the typed channels
        import foxglove.messages  # noqa: F401
    except ImportError:
        raise ViewUnavailable(
            "the live view needs the foxglove-sdk package: pip install 'gimbalkit[view]'"
        ) from None
    return foxglove


def view_log_path(log_path) -> Path:
    """Where the view's MCAP goes beside a rig log: ``run.mcap`` → ``run.view.mcap``."""
    p = Path(log_path)
    return p.with_name(f"{p.stem}.view.mcap")


class ViewSession:
    """The live view: server, channels, optional MCAP file and publisher thread.

    Parameters
    ----------
    address : (str, int)
        Host and port (:func:`~gimbalkit.view.address.parse_address`); port 0 picks one.
    rig : RigModel, optional
        Kinematics of the transform tree (None for ``record`` and ``replay``: only the
        IMU's orientation in the world).
    log_path : str or os.PathLike, optional
        Also write every channel to this MCAP file (overwritten).
    truth : bool
        Create the demo's truth channels (true camera pose, pointing error).
    calibration : CalibrationFile, optional
        The source's calibration (the raw IMU channel is computed back from it).
    stamps : StampClock, optional
        How the producer's times become ns on the epoch (default: monotonic → epoch).
    rates : dict, optional
        Per-topic maximum rates overriding :data:`~gimbalkit.view.channels.RATES_HZ`.
    backlog : int
        The SDK's per-client queue (``message_backlog_size``): a client that reads slower
        loses its oldest messages beyond it.
    max_queue : int
        Snapshots waiting for the publisher thread beyond which new ones are dropped.
    name : str
        The server's name (``serverInfo``).
    listener : foxglove.websocket.ServerListener, optional
        Told of clients' subscriptions (tests wait on it).

    Attributes
    ----------
    host, port : str, int
        Where it listens (the real port when 0 was asked).
    publisher : ViewPublisher
    stats : dict
        After :meth:`close`: snapshots ``dropped``, publishing ``errors``, messages
        ``published`` per topic, the publishing thread's ``scheduling``.
    """

    def __init__(
        self,
        address: tuple[str, int],
        *,
        rig=None,
        log_path=None,
        truth: bool = False,
        calibration=None,
        stamps: StampClock | None = None,
        rates: dict | None = None,
        backlog: int = 1024,
        max_queue: int = 512,
        name: str = "gimbalkit",
        listener=None,
    ) -> None:
        self.host, self.port = str(address[0]), int(address[1])
        self.rig = rig
        self.log_path = None if log_path is None else Path(log_path)
        self.truth = truth
        self.calibration = calibration
        self.stamps = stamps or StampClock()
        self.rates = rates
        self.backlog = int(backlog)
        self.max_queue = int(max_queue)
        self.name = name
        self.listener = listener
        self.topics = tuple(
            t for t in ch.TOPICS if truth or t not in (ch.TOPIC_CAMERA_TRUE, ch.TOPIC_POINTING_ERROR)
        )
        self.server = None
        self.mcap = None
        self.context = None
        self.channels: dict = {}
        self.publisher: ViewPublisher | None = None
        self.stats: dict = {}

    # -- lifecycle ------------------------------------------------------------------------
    def start(self) -> ViewSession:
        """Start the server (and open the MCAP file); returns ``self``.

        Raises
        ------
        ViewUnavailable
            foxglove-sdk is not installed.
        ConfigError
            The address cannot be bound (in use, not this host's), naming it.
        """
        fox = import_foxglove()
        self.context = fox.Context()
        try:
            server = fox.start_server(
                name=self.name,
                host=self.host,
                port=self.port,
                context=self.context,
                message_backlog_size=self.backlog,
                server_listener=self.listener,
            )
        except Exception as exc:  # the SDK raises its own error types for bind failures
            raise ConfigError(f"--view {self.host}:{self.port}: cannot listen there ({exc})") from None
        self.server = server
        try:
            self.port = int(server.port)
            if self.log_path is not None:
                self.mcap = fox.open_mcap(str(self.log_path), allow_overwrite=True, context=self.context)
            self.channels = ch.create_channels(self.context, self.topics)
            builder = MessageBuilder(self.rig, self.stamps, calibration=self.calibration)
            self.publisher = ViewPublisher(self.channels, builder, max_queue=self.max_queue)
        except BaseException:
            self.close()
            raise
        return self

    def close(self) -> None:
        """Publish what is queued, close the MCAP file, stop the server (safe twice)."""
        publisher, mcap, server = self.publisher, self.mcap, self.server
        self.publisher = self.mcap = self.server = None
        try:
            if publisher is not None:
                publisher.close()
                self.stats = {
                    "dropped": publisher.dropped,
                    "errors": publisher.errors,
                    "published": dict(publisher.published),
                    "scheduling": publisher.scheduling,
                }
        finally:
            try:
                if mcap is not None:
                    mcap.close()
            finally:
                if server is not None:
                    server.stop()

    def __enter__(self) -> ViewSession:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def url(self) -> str:
        """``ws://HOST:PORT``, what Foxglove's "Open connection" takes."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    @property
    def exposed(self) -> bool:
        """True when the server listens on more than loopback."""
        return not is_loopback(self.host)

    def schedule(self) -> Schedule:
        """A fresh :class:`Schedule` over this session's topics."""
        return Schedule(self.topics, self.rates)

    def _publisher(self) -> ViewPublisher:
        if self.publisher is None:
            raise RuntimeError("ViewSession used before start()")
        return self.publisher

    # -- the control loop -----------------------------------------------------------------
    @contextlib.contextmanager
    def attach(self, rig, truth=None, pointing_error=None) -> Iterator[list]:
        """Tap an opened :class:`~gimbalkit.control.rig.Rig` while inside; yields the observers.

        Parameters
        ----------
        rig : Rig
            Opened; its ``source`` and ``sink`` are wrapped for the duration (attach
            before building the loop).
        truth : object, optional
            The demo's ``RigTruth`` (true camera pose).
        pointing_error : callable, optional
            ``() -> float`` the true pointing error, degrees.

        Yields
        ------
        list of callable
            The observers for :meth:`Rig.run` / :meth:`Rig.loop`.
        """
        source, sink = rig.source, rig.sink
        stap, ktap = SampleTap(source), SinkTap(sink)
        rig.source, rig.sink = stap, ktap
        try:
            yield [self.loop_observer(rig.cfg.rig_model(), stap, ktap, truth, pointing_error)]
        finally:
            if rig.source is stap:
                rig.source = source
            if rig.sink is ktap:
                rig.sink = sink

    def loop_observer(self, rig_model, sample_tap=None, sink_tap=None, truth=None, pointing_error=None):
        """A :class:`~gimbalkit.view.loop_view.LoopView` for a loop over ``rig_model``."""
        return LoopView(
            self._publisher(),
            self.schedule(),
            rig_model,
            sample_tap=sample_tap,
            sink_tap=sink_tap,
            truth=truth,
            pointing_error=pointing_error,
        )

    # -- record and replay ----------------------------------------------------------------
    def sample_feed(self):
        """A :class:`SampleFeed` for producers that run a filter sample by sample."""
        return SampleFeed(self._publisher(), self.schedule())


class SampleFeed:
    """Feeds the view from a sample-by-sample producer (``record``, ``replay``).

    Parameters
    ----------
    publisher : ViewPublisher
    schedule : Schedule
    """

    def __init__(self, publisher: ViewPublisher, schedule: Schedule) -> None:
        self.publisher = publisher
        self.schedule = schedule
        self._events: list = []

    def event(self, t: float, level: str, text: str) -> None:
        """Publish an event with the next sample (``level``: info, warning, error)."""
        self._events.append(Event(t, level, text))

    def __call__(self, sample, q=None, filt=None) -> None:
        """Offer one sample, the filter's estimate after it and the filter's flags."""
        t = float(sample.t)
        due = self.schedule.due(t)
        if not due and not self._events:
            return
        bias = None if filt is None else getattr(filt, "gyro_bias", None)
        events, self._events = self._events, []
        self.publisher.offer(
            Snapshot(
                t=t,
                due=due,
                sample=sample,
                q=None if q is None else tuple(float(c) for c in q),
                gyro_bias=None if bias is None else tuple(float(c) for c in bias),
                at_rest=None if filt is None else getattr(filt, "at_rest", None),
                mag_disturbed=None if filt is None else getattr(filt, "mag_disturbed", None),
                events=events,
            )
        )


class Pacer:
    """Sleeps a producer of time-stamped items to ``speed`` × real time.

    Parameters
    ----------
    speed : float
        1 = real time; ``math.inf`` = as fast as possible (no sleeping).
    """

    def __init__(self, speed: float) -> None:
        if not speed > 0:
            raise ConfigError(f"--speed {speed:g}: must be > 0 (or max)")
        self.speed = float(speed)
        self._t0: float | None = None
        self._wall0 = 0.0

    def wait(self, t: float) -> None:
        """Return when item time ``t`` (s) is due."""
        if self.speed == float("inf"):
            return
        if self._t0 is None:
            self._t0, self._wall0 = t, time.monotonic()
            return
        delay = self._wall0 + (t - self._t0) / self.speed - time.monotonic()
        if delay > 0:
            time.sleep(delay)


def stream_recording(feed: SampleFeed, filt, rec, use_mag: bool = True, speed: float = 1.0, progress=None):
    """Run ``filt`` over a recording sample by sample, feeding the view at ``speed``.

    Parameters
    ----------
    feed : SampleFeed
    filt : OrientationFilter
        A fresh filter built for ``rec.rate``.
    rec : Recording
        A :class:`~gimbalkit.logs.recording.Recording` (``t``, ``gyr``, ``acc``, ``mag``).
    use_mag : bool
        Feed the magnetometer (9D) when the recording has one.
    speed : float
        1 = real time, ``math.inf`` = as fast as the filter runs.
    progress : callable, optional
        Called with the number of samples done (every 1000 and at the end).

    Returns
    -------
    numpy.ndarray, shape (N, 4)
        The sensor-to-ENU estimate after each sample (the filter's ``update``, each step
        its stamp difference; the first one the nominal period).
    """
    import numpy as np

    from gimbalkit.devices.sample import Sample

    n = len(rec)
    out = np.empty((n, 4))
    t = np.asarray(rec.t, dtype=np.float64)
    mag = rec.mag if (use_mag and rec.mag is not None) else None
    pacer = Pacer(speed)
    feed.event(
        float(t[0]) if n else 0.0, "info", f"replay of {n} samples at {rec.rate:g} Hz, speed {speed:g}"
    )
    for i in range(n):
        m = None if mag is None else mag[i]
        dt = None if i == 0 else max(0.0, float(t[i] - t[i - 1]))
        q = filt.update(rec.gyr[i], rec.acc[i], m, dt)
        out[i] = q
        pacer.wait(float(t[i]))
        feed(Sample(t=float(t[i]), gyr=rec.gyr[i], acc=rec.acc[i], mag=m), q, filt)
        if progress is not None and (i % 1000 == 999 or i == n - 1):
            progress(i + 1)
    return out


def parse_speed(text: str) -> float:
    """``--speed``: a positive number (1 = real time) or ``max``; ConfigError otherwise."""
    if str(text).strip().lower() == "max":
        return float("inf")
    try:
        v = float(text)
    except ValueError:
        raise ConfigError(f"--speed {text}: a positive number (1 = real time) or max") from None
    if not (v > 0 and v != float("inf")):
        raise ConfigError(f"--speed {text}: must be > 0 (1 = real time) or max")
    return v


__all__ = [
    "Pacer",
    "SampleFeed",
    "ViewSession",
    "ViewUnavailable",
    "import_foxglove",
    "parse_speed",
    "stream_recording",
    "view_log_path",
]
