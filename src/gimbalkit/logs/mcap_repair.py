"""Inspect MCAP files and rebuild a complete, indexed file from one that was cut off.

A recording killed mid-write (kill -9, power loss) ends inside a record or a chunk and has
no summary section or footer: streaming readers read it up to the cut, but seeking readers
(``mcap.reader.make_reader``'s indexed path, ``rosbags``) reject it ("File end magic is
invalid"). :func:`repair` streams every complete record up to the cut (schemas, channels,
messages, metadata, attachments), then writes them again through the ``mcap`` writer into
a new file with chunks, message indexes, statistics and a summary (MCAP specification,
https://mcap.dev/spec): any MCAP reader opens it.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from gimbalkit.logs.recording import RecordingError


@dataclass
class McapInfo:
    """What one MCAP file holds, read by streaming (so a cut file can be described too).

    Attributes
    ----------
    path : Path
    complete : bool
        The file ends with a footer and its magic (a seeking reader can open it).
    problem : str
        Why the stream stopped early ("" when it read to the end).
    profile, library : str
        From the header record.
    messages : dict
        ``{topic: message count}``.
    schemas : dict
        ``{topic: schema name}``.
    start_ns, end_ns : int or None
        First and last message log time, ns.
    metadata : dict
        ``{record name: {key: value}}``.
    attachments : int
    """

    path: Path
    complete: bool = False
    problem: str = ""
    profile: str = ""
    library: str = ""
    messages: dict = field(default_factory=dict)
    schemas: dict = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    metadata: dict = field(default_factory=dict)
    attachments: int = 0

    @property
    def total_messages(self) -> int:
        """Messages in every topic."""
        return sum(self.messages.values())

    @property
    def duration_s(self) -> float:
        """Span between the first and the last message, s (0 with fewer than two)."""
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) / 1e9


def _stream(path: Path, on_record):
    """Feed every complete record of ``path`` to ``on_record``; return (complete, problem)."""
    from mcap.records import Footer
    from mcap.stream_reader import StreamReader

    complete = False
    try:
        with path.open("rb") as fh:
            for record in StreamReader(fh, skip_magic=False, emit_chunks=False).records:
                if isinstance(record, Footer):
                    complete = True
                on_record(record)
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise RecordingError(f"{path}: is a directory, not an MCAP file") from None
    except Exception as exc:  # a cut file ends inside a record; anything else is corrupt
        return complete, f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    return complete, ""


def mcap_info(path) -> McapInfo:
    """Describe an MCAP file (complete or cut off) by streaming it.

    Raises
    ------
    RecordingError
        The file is missing, or is not MCAP at all (no header record could be read).
    """
    from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema

    path = Path(path)
    info = McapInfo(path)
    schemas: dict[int, str] = {}
    topics: dict[int, str] = {}
    counts: Counter = Counter()

    def on_record(r):
        if isinstance(r, Header):
            info.profile, info.library = r.profile, r.library
        elif isinstance(r, Schema):
            schemas[r.id] = r.name
        elif isinstance(r, Channel):
            topics[r.id] = r.topic
            info.schemas[r.topic] = schemas.get(r.schema_id, "")
        elif isinstance(r, Message):
            counts[topics.get(r.channel_id, f"channel {r.channel_id}")] += 1
            info.start_ns = r.log_time if info.start_ns is None else min(info.start_ns, r.log_time)
            info.end_ns = r.log_time if info.end_ns is None else max(info.end_ns, r.log_time)
        elif isinstance(r, Metadata):
            info.metadata[r.name] = dict(r.metadata)
        elif isinstance(r, Attachment):
            info.attachments += 1

    info.complete, info.problem = _stream(path, on_record)
    if not info.profile and not info.library and not counts and info.problem:
        raise RecordingError(f"{path}: not an MCAP file ({info.problem})")
    info.messages = dict(counts)
    return info


def repair(src, dst) -> McapInfo:
    """Rebuild a complete, indexed MCAP file ``dst`` from ``src`` (cut off or whole).

    Every complete record up to the cut is kept: the header's profile, schemas, channels,
    messages in file order, metadata and attachments. The chunk the cut split is lost (a
    chunk is one compressed record): at most the recorder's flush interval, 1 s.

    Parameters
    ----------
    src, dst : str or os.PathLike
        Input and output files; they must differ (``dst`` is created or overwritten).

    Returns
    -------
    McapInfo
        Of the file written.

    Raises
    ------
    RecordingError
        ``src`` is missing or no MCAP file, or ``dst`` is ``src``.
    """
    from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
    from mcap.writer import Writer

    src, dst = Path(src), Path(dst)
    if src.exists() and dst.exists() and src.resolve() == dst.resolve():
        raise RecordingError(f"{dst}: the repaired file must not overwrite its input {src}")
    if not src.exists():
        raise RecordingError(f"{src}: no such file")
    tmp = dst.with_name(dst.name + ".partial")
    state = {"writer": None, "header": None}
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    with tmp.open("wb") as out:

        def writer():
            if state["writer"] is None:
                w = Writer(out)
                h = state["header"]
                w.start(
                    profile=h.profile if h else "", library=(h.library if h else "") + " +gimbalkit repair"
                )
                state["writer"] = w
            return state["writer"]

        def on_record(r):
            if isinstance(r, Header):
                state["header"] = r
            elif isinstance(r, Schema):
                schema_ids[r.id] = writer().register_schema(r.name, r.encoding, r.data)
            elif isinstance(r, Channel):
                channel_ids[r.id] = writer().register_channel(
                    r.topic, r.message_encoding, schema_ids.get(r.schema_id, 0), dict(r.metadata)
                )
            elif isinstance(r, Message) and r.channel_id in channel_ids:
                writer().add_message(
                    channel_ids[r.channel_id], r.log_time, r.data, r.publish_time, r.sequence
                )
            elif isinstance(r, Metadata):
                writer().add_metadata(r.name, dict(r.metadata))
            elif isinstance(r, Attachment):
                writer().add_attachment(r.create_time, r.log_time, r.name, r.media_type, r.data)

        _, problem = _stream(src, on_record)
        if state["writer"] is None:
            tmp.unlink(missing_ok=True)
            raise RecordingError(f"{src}: not an MCAP file ({problem or 'no records'})")
        state["writer"].finish()
    tmp.replace(dst)
    info = mcap_info(dst)
    info.problem = problem  # what stopped the input (the output itself is complete)
    return info


__all__ = ["McapInfo", "mcap_info", "repair"]
