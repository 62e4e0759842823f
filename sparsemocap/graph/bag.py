"""MCAP recordings: write, read, summarise and recover (plain file I/O, no sockets).

Files are standard MCAP (https://mcap.dev) written with the official ``mcap``
package: every topic is a channel with message encoding ``cdr``; its schema has
encoding ``ros2msg``, name ``pkg/msg/Name`` and the type's full schema text (the
``.msg`` text plus its nested definitions), so a recording decodes without this
project (e.g. with ``mcap_ros2`` or Foxglove). Messages are chunked and compressed.

A recorder that dies (even by SIGKILL) leaves every chunk it completed on disk:
chunks are closed by size and by ``chunk_interval_s`` of log time, and the file is
flushed after each one. :class:`BagReader` reads such a file linearly up to the
last complete chunk, and :func:`recover` rewrites it as a complete file.

Times are integer nanoseconds: ``log_time_ns`` (when the recorder received the
message) and ``publish_time_ns`` (the message's header stamp, its sensor time).

Each channel's metadata holds ``offered_qos_profiles`` as rosbag2 writes it: a YAML list
with one entry per publisher seen (``history``, ``depth``, ``reliability``,
``durability``), so ``bag play`` can offer the same QoS (a latched status topic is
latched again) and other tools read it too.
"""

from __future__ import annotations

import functools
import os
import struct
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Iterable, Iterator, NamedTuple

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from sparsemocap.graph.qos import QoSProfile, qos_from_ros2, qos_to_ros2

__all__ = ["BagRecord", "BagWriter", "BagReader", "BagSummary", "TopicSummary", "BagError", "recover",
           "header_stamp_ns", "qos_metadata", "parse_qos_metadata"]

QOS_KEY = "offered_qos_profiles"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE, "": CompressionType.NONE}


class BagError(Exception):
    """A recording that cannot be opened or written as asked; names the file."""


def qos_metadata(profiles: Iterable[QoSProfile | dict]) -> str:
    """The ``offered_qos_profiles`` YAML text for a channel (profiles, or dicts as ``QoSProfile.to_dict``)."""
    import yaml

    out = []
    for q in profiles:
        q = q if isinstance(q, QoSProfile) else QoSProfile.from_dict(q)
        if qos_to_ros2(q) not in out:
            out.append(qos_to_ros2(q))
    return yaml.safe_dump(out, default_flow_style=False, sort_keys=False)


def parse_qos_metadata(text: str, where: str = "offered_qos_profiles") -> list[QoSProfile]:
    """Profiles from an ``offered_qos_profiles`` YAML text (``[]`` for an empty text).

    Raises
    ------
    BagError
        Not YAML, not a list, or a policy value that is not known (the message names ``where``).
    """
    import yaml

    if not text or not text.strip():
        return []
    try:
        items = yaml.safe_load(text)
        if not isinstance(items, list):
            raise ValueError(f"expected a list of QoS profiles, got {type(items).__name__}")
        return [qos_from_ros2(d, f"entry {i}") for i, d in enumerate(items)]
    except (yaml.YAMLError, ValueError) as exc:
        raise BagError(f"{where}: {exc}") from None


class BagRecord(NamedTuple):
    """One recorded message."""

    topic: str
    type: str  # "pkg/msg/Name"
    data: bytes  # CDR payload, header included, exactly as published
    log_time_ns: int
    publish_time_ns: int


def _type_and_schema(msg_class: Any) -> tuple[str, str]:
    if isinstance(msg_class, tuple) and len(msg_class) == 2:
        return str(msg_class[0]), str(msg_class[1])
    try:
        return msg_class._type, msg_class._schema_text
    except AttributeError:
        raise TypeError(
            f"expected a message class (with _type and _schema_text) or a (type_name, schema_text) tuple, got {msg_class!r}") from None


_STAMP = struct.Struct("<iI")


@functools.lru_cache(maxsize=256)
def _starts_with_header(schema_text: str) -> bool:
    for line in schema_text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if line.startswith("="):
            return False
        parts = line.split()
        return len(parts) >= 2 and "=" not in line and parts[0] in ("std_msgs/Header", "std_msgs/msg/Header")
    return False


def header_stamp_ns(schema_text: str, data: bytes) -> int | None:
    """The header stamp (ns) of CDR bytes whose type starts with ``std_msgs/Header``, else None.

    Reads only the first 8 bytes after the encapsulation header (``int32 sec, uint32 nanosec``),
    so a recorder can take publish times without decoding messages.
    """
    if len(data) < 12 or not _starts_with_header(schema_text):
        return None
    sec, nsec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


def _header_stamp_ns(msg: Any) -> int | None:
    header = getattr(msg, "header", None)
    stamp = getattr(header, "stamp", None)
    if stamp is None:
        return None
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class BagWriter:
    """Write messages to a chunked, compressed MCAP file.

    Parameters
    ----------
    path : str or Path
        Output file (overwritten).
    compression : {"zstd", "lz4", "none"}, default="zstd"
    chunk_size : int, default=1 MiB
        Uncompressed bytes after which a chunk is closed.
    chunk_interval_s : float or None, default=1.0
        Also close a chunk once it spans this much log time, so a killed recorder
        loses at most about this much. None: by size only.
    metadata : dict of str to str, optional
        Written as an MCAP metadata record named ``sparsemocap``.

    Examples
    --------
    >>> with BagWriter("run.mcap") as bag:                      # doctest: +SKIP
    ...     bag.write("/imu", Imu, msg.serialize(), log_time_ns=t, publish_time_ns=stamp)
    """

    def __init__(self, path: str | Path, compression: str = "zstd", chunk_size: int = 1 << 20,
                 chunk_interval_s: float | None = 1.0, metadata: dict[str, str] | None = None) -> None:
        if compression not in _COMPRESSION:
            raise BagError(f"{path}: compression must be one of {sorted(k for k in _COMPRESSION if k)}, got {compression!r}")
        if chunk_size <= 0:
            raise BagError(f"{path}: chunk_size must be > 0, got {chunk_size}")
        self.path = Path(path)
        try:
            self._file: BinaryIO = open(self.path, "wb")
        except OSError as exc:
            raise BagError(f"{path}: cannot create recording: {exc.strerror}") from None
        self._writer = Writer(self._file, chunk_size=chunk_size, compression=_COMPRESSION[compression])
        self._writer.start(profile="ros2", library="sparsemocap")
        if metadata:
            self._writer.add_metadata("sparsemocap", {str(k): str(v) for k, v in metadata.items()})
        self._interval_ns = None if chunk_interval_s is None else int(chunk_interval_s * 1e9)
        self._chunk_start_ns: int | None = None
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, tuple[int, str]] = {}
        self._lock = threading.Lock()
        self._count = 0
        self._closed = False

    @property
    def message_count(self) -> int:
        return self._count

    def write(self, topic: str, msg_class: Any, data: bytes, log_time_ns: int, publish_time_ns: int | None = None,
              qos: Iterable[QoSProfile | dict] | None = None) -> None:
        """Append one serialised message.

        Parameters
        ----------
        topic : str
        msg_class : message class or (type_name, schema_text)
            Registers schema and channel on first use of the topic.
        data : bytes
            CDR payload with encapsulation header.
        log_time_ns : int
            Receive time, ns.
        publish_time_ns : int, optional
            Sensor time (header stamp), ns; defaults to ``log_time_ns``.
        qos : iterable of QoSProfile (or their ``to_dict()``), optional
            The QoS offered by the topic's publishers; stored in the channel's metadata
            (``offered_qos_profiles``) when the topic is first written, ignored after.

        Raises
        ------
        BagError
            If the topic was already recorded with another type, or the writer is closed.
        """
        type_name, schema_text = _type_and_schema(msg_class)
        log_time_ns = int(log_time_ns)
        publish_time_ns = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        with self._lock:
            if self._closed:
                raise BagError(f"{self.path}: writer is closed")
            chan = self._channels.get(topic)
            if chan is None:
                sid = self._schemas.get(type_name + "\0" + schema_text)
                if sid is None:
                    sid = self._writer.register_schema(type_name, SCHEMA_ENCODING, schema_text.encode("utf-8"))
                    self._schemas[type_name + "\0" + schema_text] = sid
                meta = {QOS_KEY: qos_metadata(qos)} if qos else {}
                cid = self._writer.register_channel(topic, MESSAGE_ENCODING, sid, meta)
                chan = self._channels[topic] = (cid, type_name)
            elif chan[1] != type_name:
                raise BagError(f"{self.path}: topic {topic!r} is recorded as {chan[1]}, got a {type_name} message")
            before = self._file.tell()
            self._writer.add_message(chan[0], log_time_ns, bytes(data), publish_time_ns, sequence=self._count & 0xFFFFFFFF)
            self._count += 1
            if self._chunk_start_ns is None:
                self._chunk_start_ns = log_time_ns
            if self._file.tell() != before:  # the writer closed a chunk by size
                self._file.flush()
                self._chunk_start_ns = None
            elif self._interval_ns is not None and log_time_ns - self._chunk_start_ns >= self._interval_ns:
                self._flush_locked()

    def write_message(self, topic: str, msg: Any, log_time_ns: int, publish_time_ns: int | None = None,
                      qos: Iterable[QoSProfile | dict] | None = None) -> None:
        """Serialise and append a message instance; publish time defaults to its header stamp."""
        if publish_time_ns is None:
            publish_time_ns = _header_stamp_ns(msg)
        self.write(topic, type(msg), msg.serialize(), log_time_ns, publish_time_ns, qos=qos)

    def _flush_locked(self) -> None:
        self._writer.flush()  # closes the chunk in progress and flushes the stream
        self._chunk_start_ns = None

    def flush(self) -> None:
        """Close the chunk in progress and push it to the OS (a recorder calls this on a timer)."""
        with self._lock:
            if not self._closed:
                self._flush_locked()

    def close(self) -> None:
        """Write the summary (index, statistics) and close the file."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._writer.finish()
            finally:
                self._file.close()

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


@dataclass
class TopicSummary:
    topic: str
    type: str
    count: int


@dataclass
class BagSummary:
    """What ``bag info`` shows."""

    path: str
    file_size: int
    message_count: int
    start_ns: int | None
    end_ns: int | None
    topics: dict[str, TopicSummary] = field(default_factory=dict)
    chunk_count: int = 0
    compression: str = ""
    complete: bool = True  # False: no summary section (e.g. recorder killed); counts from a scan

    @property
    def duration_s(self) -> float:
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) / 1e9

    def format(self) -> str:
        """Human-readable text, one line per topic."""
        import datetime as _dt

        def when(ns: int | None) -> str:
            if ns is None:
                return "-"
            t = _dt.datetime.fromtimestamp(ns / 1e9, tz=_dt.timezone.utc)
            return f"{t.isoformat(timespec='milliseconds')} ({ns / 1e9:.9f})"

        lines = [
            f"Files:        {self.path}",
            f"Size:         {self.file_size / 1024:.1f} KiB",
            f"Complete:     {'yes' if self.complete else 'no (no summary section; read up to the last complete chunk — run `bag recover`)'}",
            f"Duration:     {self.duration_s:.3f} s",
            f"Start:        {when(self.start_ns)}",
            f"End:          {when(self.end_ns)}",
            f"Messages:     {self.message_count}",
            f"Chunks:       {self.chunk_count}" + (f" ({self.compression})" if self.compression else ""),
            f"Topics:       {len(self.topics)}",
        ]
        width = max((len(t) for t in self.topics), default=0)
        for name in sorted(self.topics):
            t = self.topics[name]
            lines.append(f"  {name:<{width}}  {t.count:>8} msgs  {t.type}")
        return "\n".join(lines)


class BagReader:
    """Read an MCAP recording (complete, or truncated up to its last complete chunk).

    Parameters
    ----------
    path : str or Path

    Examples
    --------
    >>> for rec in BagReader("run.mcap"):                       # doctest: +SKIP
    ...     msg = get_message_class(rec.type).deserialize(rec.data)
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            self._size = self.path.stat().st_size
            with open(self.path, "rb") as f:
                if f.read(8) != b"\x89MCAP0\r\n":
                    raise BagError(f"{self.path}: not an MCAP file (bad magic)")
        except OSError as exc:
            raise BagError(f"{self.path}: cannot open recording: {exc.strerror}") from None
        self._summary = None
        self._complete = False
        try:
            with open(self.path, "rb") as f:
                s = make_reader(f).get_summary()
            self._complete = s is not None
            if s is not None and s.chunk_indexes and s.statistics is not None:
                self._summary = s  # indexed reading; otherwise a linear scan
        except (McapError, OSError, ValueError, EOFError, IndexError, KeyError, AssertionError) as exc:  # no valid footer
            self._summary_error = exc
        self._scan_chunks = 0
        self.schemas: dict[str, str] = {}  # type name -> schema text
        self.topic_types: dict[str, str] = {}  # topic -> type name
        self._qos_text: dict[str, str] = {}  # topic -> offered_qos_profiles YAML
        if self._summary is not None:
            for ch in self._summary.channels.values():
                if ch.metadata.get(QOS_KEY):
                    self._qos_text[ch.topic] = ch.metadata[QOS_KEY]
                sc = self._summary.schemas.get(ch.schema_id)
                if sc is not None:
                    self.topic_types[ch.topic] = sc.name
                    self.schemas[sc.name] = sc.data.decode("utf-8", "replace")
        else:
            for _ in self._scan():  # collect schemas and channels of the readable part
                pass

    @property
    def complete(self) -> bool:
        """True when the file has its summary section (closed properly)."""
        return self._complete

    def __iter__(self) -> Iterator[BagRecord]:
        return self.messages()

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                 end_ns: int | None = None) -> Iterator[BagRecord]:
        """Messages in log-time order (file order for a truncated file).

        Parameters
        ----------
        topics : iterable of str, optional
            Only these topics.
        start_ns, end_ns : int, optional
            Log-time window, ``start_ns <= t < end_ns``.
        """
        wanted = set(topics) if topics is not None else None
        if self._summary is None:
            for rec in self._scan():
                if wanted is not None and rec.topic not in wanted:
                    continue
                if (start_ns is not None and rec.log_time_ns < start_ns) or (end_ns is not None and rec.log_time_ns >= end_ns):
                    continue
                yield rec
            return
        with open(self.path, "rb") as f:
            reader = make_reader(f)
            for schema, channel, msg in reader.iter_messages(
                    topics=sorted(wanted) if wanted is not None else None, starting_at=start_ns, ending_before=end_ns,
                    log_time_order=True):
                yield BagRecord(channel.topic, schema.name if schema else "", msg.data, msg.log_time, msg.publish_time)

    def _scan(self) -> Iterator[BagRecord]:
        """Linear read of every complete chunk (and loose message), stopping at the first damage."""
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        chunks = 0
        with open(self.path, "rb") as f:
            stream = StreamReader(f, emit_chunks=True, record_size_limit=max(self._size, 1))
            records = stream.records
            while True:
                try:
                    record = next(records)
                    inner = breakup_chunk(record, validate_crc=True) if isinstance(record, Chunk) else [record]
                    if isinstance(record, Chunk):
                        chunks += 1
                        self._scan_chunks = max(self._scan_chunks, chunks)
                except StopIteration:
                    return
                except Exception:  # noqa: BLE001 - any damage ends the readable part
                    return
                for r in inner:
                    if isinstance(r, Schema):
                        schemas[r.id] = r
                    elif isinstance(r, Channel):
                        channels[r.id] = r
                        if r.metadata.get(QOS_KEY):
                            self._qos_text[r.topic] = r.metadata[QOS_KEY]
                        sc = schemas.get(r.schema_id)
                        if sc is not None:
                            self.topic_types[r.topic] = sc.name
                            self.schemas[sc.name] = sc.data.decode("utf-8", "replace")
                    elif isinstance(r, Message):
                        ch = channels.get(r.channel_id)
                        if ch is None:
                            continue
                        sc = schemas.get(ch.schema_id)
                        yield BagRecord(ch.topic, sc.name if sc else "", r.data, r.log_time, r.publish_time)
                    elif isinstance(r, Footer):
                        return

    def qos_of(self, topic: str) -> list[QoSProfile]:
        """The QoS profiles recorded for ``topic`` (``[]`` if the recording has none, e.g. an older file).

        Raises
        ------
        BagError
            The stored ``offered_qos_profiles`` cannot be read (names the file and topic).
        """
        return parse_qos_metadata(self._qos_text.get(topic, ""), f"{self.path}: topic {topic!r} offered_qos_profiles")

    def schema_of(self, type_name: str) -> str:
        """The schema text stored for a type."""
        try:
            return self.schemas[type_name]
        except KeyError:
            raise BagError(f"{self.path}: no schema for {type_name!r} (types: {', '.join(sorted(self.schemas)) or 'none'})") from None

    def summary(self) -> BagSummary:
        """Topics, types, counts, start/end and duration (scans a truncated file)."""
        if self._summary is not None:
            st = self._summary.statistics
            topics = {}
            for cid, ch in self._summary.channels.items():
                sc = self._summary.schemas.get(ch.schema_id)
                topics[ch.topic] = TopicSummary(ch.topic, sc.name if sc else "", st.channel_message_counts.get(cid, 0))
            comp = sorted({ci.compression or "none" for ci in self._summary.chunk_indexes})
            return BagSummary(str(self.path), self._size, st.message_count,
                              st.message_start_time if st.message_count else None,
                              st.message_end_time if st.message_count else None,
                              topics, st.chunk_count, ",".join(comp), True)
        topics: dict[str, TopicSummary] = {}
        count, start, end = 0, None, None
        for rec in self._scan():
            t = topics.get(rec.topic)
            if t is None:
                t = topics[rec.topic] = TopicSummary(rec.topic, rec.type, 0)
            t.count += 1
            count += 1
            start = rec.log_time_ns if start is None else min(start, rec.log_time_ns)
            end = rec.log_time_ns if end is None else max(end, rec.log_time_ns)
        return BagSummary(str(self.path), self._size, count, start, end, topics, self._scan_chunks, "", self._complete)


def recover(src: str | Path, dst: str | Path, compression: str = "zstd") -> int:
    """Rewrite the readable part of a (possibly truncated) recording as a complete file.

    Parameters
    ----------
    src : path
        Damaged or complete MCAP file.
    dst : path
        New file (must differ from ``src``).

    Returns
    -------
    int
        Number of messages recovered (everything up to the last complete chunk).
    """
    src, dst = Path(src), Path(dst)
    if src.resolve() == dst.resolve():
        raise BagError(f"{dst}: recover needs a new output file, not the input")
    reader = BagReader(src)
    n = 0
    tmp = dst.with_name(dst.name + ".part")
    try:
        with BagWriter(tmp, compression=compression, chunk_interval_s=None) as out:
            for rec in reader._scan():  # linear, CRC-checked, stops at the first damage even if indexed
                out.write(rec.topic, (rec.type, reader.schemas.get(rec.type, "")), rec.data, rec.log_time_ns,
                          rec.publish_time_ns, qos=reader.qos_of(rec.topic))
                n += 1
        os.replace(tmp, dst)
    finally:
        if tmp.exists():
            tmp.unlink()
    return n
