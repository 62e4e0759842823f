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

Damage inside the data (a disk or copy error: a chunk failing its CRC or decompression,
a malformed record) is not silent: reading checks every chunk's CRC and raises
:class:`BagDamaged` at the first bad one, after the good messages before it;
``summary(check=True)`` checks every chunk (decompression and CRC, no parsing); and
:func:`recover_report` copies every good chunk, before and after the damage, and says
what it had to leave out. A file that merely ends early
(a killed recorder) is read up to its end without an error, as before.

Times are integer nanoseconds: ``log_time_ns`` (when the recorder received the
message) and ``publish_time_ns`` (the message's header stamp, its sensor time).

Each channel's metadata holds ``offered_qos_profiles`` as rosbag2 writes it: a YAML list
with one entry per publisher seen (``history``, ``depth``, ``reliability``,
``durability``), so ``bag play`` can offer the same QoS (a latched status topic is
latched again) and other tools read it too.
"""

from __future__ import annotations

import functools
import io
import os
import struct
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO, Iterable, Iterator, NamedTuple

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError, RecordLengthLimitExceeded
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk, get_chunk_data_stream
from mcap.writer import CompressionType, Writer

from sparsemocap.graph.qos import QoSProfile, qos_from_ros2, qos_to_ros2

__all__ = ["BagRecord", "BagWriter", "BagReader", "BagSummary", "TopicSummary", "BagError", "BagDamaged",
           "RecoveryReport", "recover", "recover_report", "header_stamp_ns", "qos_metadata", "parse_qos_metadata"]

QOS_KEY = "offered_qos_profiles"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE, "": CompressionType.NONE}


class BagError(Exception):
    """A recording that cannot be opened or written as asked; names the file."""


class BagDamaged(BagError):
    """A recording damaged inside its data; names the file, the byte offset and what is wrong.

    Raised by :meth:`BagReader.messages` after the messages before the damage were yielded.
    """


def _damage_reason(exc: BaseException) -> str:
    """What a reading error means for the file, in words (the mcap library's errors are terse)."""
    if isinstance(exc, CRCValidationError):
        return f"a chunk fails its CRC check ({exc})"
    if type(exc).__module__.split(".")[0] in ("zstandard", "lz4"):
        return f"a chunk does not decompress ({type(exc).__name__}: {exc})"
    if isinstance(exc, KeyError):
        return f"a record names a channel or schema the file does not define (id {exc.args[0] if exc.args else '?'})"
    if isinstance(exc, EndOfFile):
        return "the file ends inside a record"
    if isinstance(exc, RecordLengthLimitExceeded):
        return "a record claims more bytes than the file has"
    return f"a malformed record ({type(exc).__name__}: {exc})"


def _next_good_chunk(f: BinaryIO, start: int, size: int) -> int | None:
    """Offset of the first chunk record at or after ``start`` that parses and passes its CRC, or None.

    After bytes that do not parse there is no record boundary to follow: every chunk
    opcode byte is tried, and only a whole chunk whose uncompressed CRC matches is taken
    (random bytes pass a 32-bit CRC about once in 4·10⁹ tries).
    """
    import mmap

    if size - start < 9:
        return None
    with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
        pos = start
        while True:
            pos = data.find(bytes([Opcode.CHUNK]), pos)
            if pos < 0 or pos + 9 > size:
                return None
            (length,) = struct.unpack_from("<Q", data, pos + 1)
            if pos + 9 + length <= size:
                try:
                    rec = next(StreamReader(io.BytesIO(data[pos:pos + 9 + length]), skip_magic=True,
                                            emit_chunks=True).records)
                    if isinstance(rec, Chunk) and rec.uncompressed_crc != 0:
                        breakup_chunk(rec, validate_crc=True)
                        return pos
                except Exception:  # noqa: BLE001 - not a chunk after all; try the next opcode byte
                    pass
            pos += 1


def _read_indexed_chunk(f: BinaryIO, start: int, index_length: int, size: int):
    """The records of the chunk a chunk index entry points at: ``(records, "", end)`` or ``(None, reason, end)``.

    The record's own length prefix is tried first and the index's ``chunk_length`` second
    (either field may be the damaged one); a chunk counts only if it decompresses and passes
    its CRC.
    """
    why = "the chunk index points outside the file"
    lengths = []
    if 0 <= start <= size - 9:
        own = struct.unpack("<Q", os.pread(f.fileno(), 9, start)[1:9])[0] + 9
        lengths.append(own)
    lengths.append(index_length)
    for length in dict.fromkeys(lengths):
        if not (0 <= start and 9 <= length <= size - start):
            continue
        raw = os.pread(f.fileno(), length, start)
        raw = raw[:1] + struct.pack("<Q", length - 9) + raw[9:]  # the length tried, whatever the prefix says
        try:
            record = next(StreamReader(io.BytesIO(raw), skip_magic=True, emit_chunks=True).records)
            if not isinstance(record, Chunk):
                raise McapError(f"no chunk record at byte {start}, where the chunk index puts one")
            return breakup_chunk(record, validate_crc=True), "", start + length
        except Exception as exc:  # noqa: BLE001 - bad bytes; the other length may still read
            why = _damage_reason(exc)
    end = start + index_length if 0 <= start and 0 < index_length <= size - start else size  # for the report only
    return None, why, end


def _has_footer(path, size: int) -> bool:
    """Whether the file ends in a footer record and the closing magic (it was closed, whatever its summary)."""
    if size < 8 + 29 + 8:
        return False
    with open(path, "rb") as f:
        f.seek(size - 8 - 29)
        tail = f.read(37)
    return tail[0] == Opcode.FOOTER and tail[29:] == b"\x89MCAP0\r\n"


def _summary_crc_ok(f: BinaryIO, size: int) -> bool:
    """Whether the summary section matches the footer's CRC (MCAP: a CRC32 of every byte from the summary's
    start up to the footer's ``summary_crc`` field); a writer that left it 0 computed none, which passes."""
    import zlib

    if size < 8 + 29:
        return False
    f.seek(size - 8 - 29)
    footer = f.read(29)  # opcode, length, summary_start, summary_offset_start, summary_crc
    if footer[0] != Opcode.FOOTER:
        return False
    summary_start, _, crc = struct.unpack("<QQI", footer[9:29])
    if crc == 0 or summary_start == 0:
        return True
    if not 0 < summary_start <= size - 8 - 4:
        return False
    f.seek(summary_start)
    return zlib.crc32(f.read(size - 8 - 4 - summary_start)) == crc


def _runs_past_end(f: BinaryIO, offset: int, size: int) -> bool:
    """True if the record at ``offset`` does not fit in the file: it ends early (a killed recorder).

    A record's length is what the writer meant, so a record running past the end is the
    one being written when the recorder died, not bad bytes (unless the bad bytes are in
    its length field: the chunk CRCs of an indexed file tell those apart).
    """
    if size - offset < 9:
        return True
    f.seek(offset + 1)
    (length,) = struct.unpack("<Q", f.read(8))
    return offset + 9 + length > size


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
    damage: str = ""  # the first damage found ("" if none was looked for or found)
    damaged_chunks: int = 0  # chunks failing their CRC or decompression (when checked)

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
            f"Complete:     {self._complete_text()}",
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

    def _complete_text(self) -> str:
        if self.damaged_chunks:
            return (f"no (DAMAGED: {self.damaged_chunks} of {self.chunk_count} chunks unreadable, the first: {self.damage}; "
                    f"`bag play` stops there, `bag recover` copies every chunk that reads)")
        if self.complete:
            return "yes"
        where = f"; {self.damage}" if self.damage else ""
        return f"no (no usable summary section; read up to the last complete chunk{where} — run `bag recover`)"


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
        self._summary_error: BaseException | None = None
        try:
            with open(self.path, "rb") as f:
                s = make_reader(f).get_summary()
                if s is not None and not _summary_crc_ok(f, self._size):
                    # its counts, channels and chunk offsets cannot be trusted: read the data linearly
                    raise McapError("it fails its CRC")
            self._complete = s is not None
            if s is not None and s.chunk_indexes and s.statistics is not None:
                self._summary = s  # indexed reading; otherwise a linear scan
        except Exception as exc:  # noqa: BLE001 - any summary that does not parse (struct.error too): read linearly
            self._summary_error = exc
        self._scan_chunks = 0
        self.scan_stop: tuple[int, str, bool] | None = None  # last scan: (offset, reason, truncated) if it stopped early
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

        Raises
        ------
        BagDamaged
            At the first damaged chunk or record, after every message before it (an
            early end of a file without summary is not damage: reading just stops).
        """
        wanted = set(topics) if topics is not None else None
        if self._summary is None:
            for rec in self._scan():
                if wanted is not None and rec.topic not in wanted:
                    continue
                if (start_ns is not None and rec.log_time_ns < start_ns) or (end_ns is not None and rec.log_time_ns >= end_ns):
                    continue
                yield rec
            if self.scan_stop is not None and not self.scan_stop[2]:
                raise BagDamaged(f"{self.path}: damaged at byte {self.scan_stop[0]}: {self.scan_stop[1]}")
            return
        yield from self._indexed_messages(wanted, start_ns, end_ns)

    def _indexed_messages(self, wanted: set[str] | None, start_ns: int | None, end_ns: int | None) -> Iterator[BagRecord]:
        """Messages through the summary's chunk index, every chunk CRC-checked."""
        with open(self.path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)  # else bad bytes come out as bad messages or a KeyError
            it = reader.iter_messages(topics=sorted(wanted) if wanted is not None else None, starting_at=start_ns,
                                      ending_before=end_ns, log_time_order=True)
            while True:
                try:
                    schema, channel, msg = next(it)
                except StopIteration:
                    return
                except Exception as exc:  # noqa: BLE001 - any reading error here is damage in the data
                    raise BagDamaged(self._describe_damage(exc)) from None
                yield BagRecord(channel.topic, schema.name if schema else "", msg.data, msg.log_time, msg.publish_time)

    def _describe_damage(self, exc: BaseException) -> str:
        """One line for a reading error of an indexed file: where the first bad chunk is, and why."""
        bad = self.check_chunks()
        if bad:
            offset, reason = bad[0]
            more = f" (and {len(bad) - 1} more chunk(s) after it)" if len(bad) > 1 else ""
            return f"{self.path}: damaged chunk at byte {offset}: {reason}{more}"
        return f"{self.path}: damaged data: {_damage_reason(exc)}"

    def check_chunks(self) -> list[tuple[int, str]]:
        """Every chunk listed in the summary that cannot be read: ``(byte offset, reason)``, in file order.

        Decompresses each chunk and checks its CRC (a chunk without a CRC is parsed
        instead); ``[]`` for a file without summary (its scan stops at the first damage).
        """
        if self._summary is None:
            return []
        bad = []
        with open(self.path, "rb") as f:
            for ci in sorted(self._summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
                reason = self._check_chunk(f, ci)
                if reason:
                    bad.append((ci.chunk_start_offset, reason))
        return bad

    def _check_chunk(self, f: BinaryIO, ci) -> str:
        """Why the chunk that ``ci`` indexes is unreadable, or "" if it is fine."""
        if not (0 <= ci.chunk_start_offset and 9 <= ci.chunk_length <= self._size - ci.chunk_start_offset):
            return f"the chunk index points outside the file ({ci.chunk_length} bytes at byte {ci.chunk_start_offset})"
        f.seek(ci.chunk_start_offset)
        raw = f.read(ci.chunk_length)  # bounded by the index, so a bad length field cannot ask for gigabytes
        if len(raw) < 9 or raw[0] != Opcode.CHUNK:
            return "no chunk record where the index points"
        try:
            chunk = Chunk.read(ReadDataStream(io.BytesIO(raw[9:])))
        except Exception as exc:  # noqa: BLE001 - a header that does not parse
            return f"a malformed chunk header ({type(exc).__name__}: {exc})"
        try:
            if chunk.uncompressed_crc:
                get_chunk_data_stream(chunk, validate_crc=True)  # the CRC covers every record in it
            else:
                for r in breakup_chunk(chunk):
                    if isinstance(r, Message) and r.channel_id not in self._summary.channels:
                        raise KeyError(r.channel_id)
        except (CRCValidationError, KeyError) as exc:
            return _damage_reason(exc)
        except Exception as exc:  # noqa: BLE001 - the decompressors raise their own types (lz4: RuntimeError)
            return f"a chunk does not decompress ({type(exc).__name__}: {exc})"
        return ""

    def _scan(self, resync: bool = False) -> Iterator[BagRecord]:
        """Linear read of every complete chunk (and loose message), stopping at the first damage.

        With ``resync`` (``recover``) damage does not end the read; each skipped stretch is in
        ``scan_skipped`` (start offset, resume offset, reason). A file with its summary section
        is read chunk by chunk at the offsets its chunk index gives, skipping any chunk that does
        not read or fails its CRC (bytes between chunks, such as message indexes, do not matter
        then). Without one, a chunk failing its CRC or decompression is skipped, and after bytes
        that do not parse (or an opcode MCAP does not define) the read resumes at the next chunk
        that parses and passes its CRC.
        """
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        chunks = 0
        self.scan_stop = None
        self.scan_skipped: list[tuple[int, int, str]] = []
        if resync and self._summary is not None and self._summary.chunk_indexes:
            schemas.update(self._summary.schemas)
            channels.update(self._summary.channels)
            with open(self.path, "rb") as f:
                for ci in sorted(self._summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
                    start = ci.chunk_start_offset
                    inner, why, end = _read_indexed_chunk(f, start, ci.chunk_length, self._size)
                    if inner is None:  # this chunk is lost; the others are not
                        self.scan_skipped.append((start, end, why))
                        continue
                    chunks += 1
                    self._scan_chunks = max(self._scan_chunks, chunks)
                    for r in inner:
                        rec = self._absorb(r, schemas, channels)
                        if rec is not None:
                            yield rec
            return
        known = {int(op) for op in Opcode}
        with open(self.path, "rb") as f:
            start = None  # None: the file's start (its magic); else the offset of a record to resume at
            while True:
                f.seek(0 if start is None else start)
                stream = StreamReader(f, skip_magic=start is not None, emit_chunks=True,
                                      record_size_limit=max(self._size, 1))
                records = stream.records
                while True:
                    offset = f.tell()  # the stream reads exactly each record: this is where the next one starts
                    try:
                        op = os.pread(f.fileno(), 1, offset) if resync and offset >= 8 else b""
                        if op and op[0] not in known:  # the stream would skip it as an unknown record: misaligned
                            raise McapError(f"opcode {op[0]:#04x} is not one MCAP defines")
                        record = next(records)
                    except StopIteration:
                        return
                    except Exception as exc:  # noqa: BLE001 - a record that does not parse
                        broken = (offset, exc)
                        break
                    try:
                        inner = breakup_chunk(record, validate_crc=True) if isinstance(record, Chunk) else [record]
                    except Exception as exc:  # noqa: BLE001 - a chunk whose bytes are bad; its length was fine
                        if not resync:
                            self.scan_stop = (offset, _damage_reason(exc), False)
                            return
                        self.scan_skipped.append((offset, f.tell(), _damage_reason(exc)))
                        continue
                    if isinstance(record, Chunk):
                        chunks += 1
                        self._scan_chunks = max(self._scan_chunks, chunks)
                    for r in inner:
                        if isinstance(r, Footer):
                            return
                        rec = self._absorb(r, schemas, channels)
                        if rec is not None:
                            yield rec
                offset, exc = broken
                early = _runs_past_end(f, offset, self._size)
                reason = "the file ends inside a record" if early else _damage_reason(exc)
                resume = _next_good_chunk(f, offset + 1, self._size) if resync else None
                if resume is None:  # nothing readable follows: the end of the readable part
                    self.scan_stop = (offset, reason, early)
                    return
                self.scan_skipped.append((offset, resume, _damage_reason(exc)))
                start = resume

    def _absorb(self, r, schemas: dict, channels: dict) -> BagRecord | None:
        """One record read from the data: a schema or channel is remembered, a message returned as a BagRecord."""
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
            if ch is not None:
                sc = schemas.get(ch.schema_id)
                return BagRecord(ch.topic, sc.name if sc else "", r.data, r.log_time, r.publish_time)
        return None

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

    def summary(self, check: bool = False) -> BagSummary:
        """Topics, types, counts, start/end and duration (scans a truncated file).

        Parameters
        ----------
        check : bool, default=False
            Also read every chunk of a complete file (decompression and CRC, see
            :meth:`check_chunks`); damage makes the summary not ``complete``. Without it,
            a complete file's figures come from its summary section alone.
        """
        if self._summary is not None:
            st = self._summary.statistics
            topics = {}
            for cid, ch in self._summary.channels.items():
                sc = self._summary.schemas.get(ch.schema_id)
                topics[ch.topic] = TopicSummary(ch.topic, sc.name if sc else "", st.channel_message_counts.get(cid, 0))
            comp = sorted({ci.compression or "none" for ci in self._summary.chunk_indexes})
            bad = self.check_chunks() if check else []
            damage = f"byte {bad[0][0]}: {bad[0][1]}" if bad else ""
            return BagSummary(str(self.path), self._size, st.message_count,
                              st.message_start_time if st.message_count else None,
                              st.message_end_time if st.message_count else None,
                              topics, st.chunk_count, ",".join(comp), not bad, damage, len(bad))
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
        damage = f"stopped at byte {self.scan_stop[0]} of {self._size}: {self.scan_stop[1]}" if self.scan_stop else ""
        if self._summary_error is not None and _has_footer(self.path, self._size):  # it has one, but it is bad
            damage = "; ".join(x for x in (f"its summary section is unusable: {self._summary_error}", damage) if x)
        return BagSummary(str(self.path), self._size, count, start, end, topics, self._scan_chunks, "", self._complete,
                          damage, 0 if self.scan_stop is None or self.scan_stop[2] else 1)


@dataclass
class RecoveryReport:
    """What :func:`recover_report` copied, and what it had to leave out."""

    src: str
    dst: str
    messages: int  # copied
    chunks: int  # complete chunks read
    stopped_at: int | None = None  # byte offset where the readable part ends; None: read to the end
    reason: str = ""  # why it ends there
    truncated: bool = False  # the file just ends early (a killed recorder), no bad bytes seen
    expected_messages: int | None = None  # the summary's counts, when the file has one
    expected_chunks: int | None = None
    file_size: int = 0
    skipped: list = field(default_factory=list)  # damaged stretches read past: (start, resume offset, reason)

    @property
    def damaged(self) -> bool:
        """Bad bytes cost messages (not just the early end of a killed recorder's file)."""
        return bool(self.skipped) or (self.stopped_at is not None and not self.truncated)

    def format(self) -> str:
        """``recovered N messages (C chunks) from SRC into DST``."""
        return f"recovered {self.messages} messages ({self.chunks} chunks) from {self.src} into {self.dst}"

    def left_out(self) -> str:
        """One line naming the file and what was not copied and why; "" if everything was."""
        parts = []
        if self.skipped:
            ranges = ", ".join(f"bytes {a}-{b}" for a, b, _ in self.skipped)
            reasons = "; ".join(dict.fromkeys(r for _, _, r in self.skipped))
            parts.append(f"damaged: skipped {len(self.skipped)} stretch(es) ({ranges}) and copied what follows: {reasons}")
        if self.stopped_at is not None:
            rest = f"{self.file_size - self.stopped_at} bytes from byte {self.stopped_at} on"
            parts.append(f"the file ends early (a partial last record): {rest} not copied" if self.truncated else
                         f"damaged at byte {self.stopped_at}: {self.reason}; skipped {rest}")
        if not parts:
            return ""
        if self.expected_messages is not None:
            parts.append(f"{self.expected_chunks - self.chunks} of {self.expected_chunks} chunks, "
                         f"{self.expected_messages - self.messages} of {self.expected_messages} messages "
                         f"not copied by its summary")
        return f"{self.src}: " + "; ".join(parts)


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
        Number of messages recovered: every chunk that reads and passes its CRC, up to
        the last complete one; damaged stretches are skipped and the copy goes on after
        them. :func:`recover_report` also says what was left out.
    """
    return recover_report(src, dst, compression).messages


def recover_report(src: str | Path, dst: str | Path, compression: str = "zstd") -> RecoveryReport:
    """As :func:`recover`, returning a :class:`RecoveryReport` (where and why the copy stopped)."""
    src, dst = Path(src), Path(dst)
    if src.resolve() == dst.resolve():
        raise BagError(f"{dst}: recover needs a new output file, not the input")
    reader = BagReader(src)
    n = 0
    tmp = dst.with_name(dst.name + ".part")
    try:
        with BagWriter(tmp, compression=compression, chunk_interval_s=None) as out:
            for rec in reader._scan(resync=True):  # linear, CRC-checked, past every damaged stretch
                out.write(rec.topic, (rec.type, reader.schemas.get(rec.type, "")), rec.data, rec.log_time_ns,
                          rec.publish_time_ns, qos=reader.qos_of(rec.topic))
                n += 1
        os.replace(tmp, dst)
    finally:
        if tmp.exists():
            tmp.unlink()
    report = RecoveryReport(str(src), str(dst), n, reader._scan_chunks, file_size=reader._size,
                            skipped=list(reader.scan_skipped))
    if reader.scan_stop is not None:
        report.stopped_at, report.reason, report.truncated = reader.scan_stop
    if reader._summary is not None and (report.stopped_at is not None or report.skipped):
        # an indexed file has its whole data section: stopping inside it is damage, not an early end
        report.truncated = False
        report.expected_messages = reader._summary.statistics.message_count
        report.expected_chunks = reader._summary.statistics.chunk_count
    return report
