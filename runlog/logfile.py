"""Writing and reading the MCAP file, with the ``mcap`` library.

Writing: one :class:`LogWriter` registers a schema per name and a channel per topic on first
use; :meth:`LogWriter.flush` closes the chunk in progress, so a writer killed with SIGKILL
leaves a file readable up to its last flush.

Reading: :func:`read_log` streams the records with the library's non-seeking
:class:`~mcap.stream_reader.StreamReader`, which does not need the summary or the footer, and
stops quietly at a truncated tail: everything before it is returned, with ``finished`` false
and the reason in ``truncated``. It is also every tool's integrity check: each chunk's CRC,
the data section's and the summary's CRCs, and the summary's message count are checked; a
damaged chunk or a message on an unknown channel is skipped and described in ``damage``
(which channels and which time range were lost), the rest is read. So are a chunk that
repeats an earlier one byte for byte (its messages read once), bytes after the footer (a
file appended to the log), and a footer naming a summary that is not there. A damaged log is
never ``finished``; a finished log without a summary section says so (``summary``).
"""

from __future__ import annotations

import contextlib
import os
import zlib
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import IO

from mcap.reader import make_reader
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    Schema,
    Statistics,
)
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

import swarm
from swarm.wire.codec import MESSAGE_ENCODING, SCHEMA_ENCODING

from .metadata import MetadataRecord
from .readout import READ_ERRORS, Damage, LogError, LogMessage, LogReadout

__all__ = ["RUN_LOG", "Damage", "LogError", "LogMessage", "LogReadout", "LogWriter", "log_file",
           "read_log", "read_metadata"]

LIBRARY = f"swarm-recorder/{swarm.__version__}"


def _why(err: OSError) -> str:
    return err.strerror or str(err)


class LogWriter:
    """An MCAP file being written: channels in the codec's message encoding with schemas in
    its schema encoding (:mod:`swarm.wire.codec`), zstd chunks."""

    def __init__(self, path: str | Path, *, chunk_size: int = 1 << 20,
                 whole: bool = False) -> None:
        """``whole``: write into a temporary file beside ``path``, renamed to it once finished
        and removed otherwise, so ``path`` is a finished log or nothing (a full disk)."""
        self.path = Path(path)
        self._file = self.path.with_name(f".{self.path.name}.partial") if whole else self.path
        try:
            if self.path.parent != Path(""):
                self.path.parent.mkdir(parents=True, exist_ok=True)
            self._stream: IO[bytes] = open(self._file, "wb")  # noqa: SIM115 (closed in close())
        except OSError as err:
            raise self._cannot_write(err) from None
        self._mcap = Writer(self._stream, chunk_size=chunk_size,
                            compression=CompressionType.ZSTD)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.messages = 0
        self.finished = False
        self._guard(lambda: self._mcap.start(profile="", library=LIBRARY))

    def _guard(self, op: Callable[[], object]) -> None:
        try:
            op()
        except OSError as err:
            raise self._cannot_write(err) from None

    def _cannot_write(self, err: OSError) -> LogError:
        return LogError(f"{self.path}: cannot write ({_why(err)})")

    def channel(self, topic: str, schema_name: str, schema: bytes | None, *,
                encoding: str = MESSAGE_ENCODING, schema_encoding: str = SCHEMA_ENCODING) -> int:
        """The channel id of ``topic``, registering it (and its schema) on first use; in the
        codec's encodings unless told (the ROS 2 messages kept as they came: CDR, ros2msg)."""
        cid = self._channels.get(topic)
        if cid is not None:
            return cid
        sid = 0
        if schema is not None:
            sid = self._schemas.get(schema_name, 0)
            if not sid:
                sid = self._mcap.register_schema(schema_name, schema_encoding, schema)
                self._schemas[schema_name] = sid
        cid = self._mcap.register_channel(topic, encoding, sid)
        self._channels[topic] = cid
        return cid

    def write(self, channel_id: int, log_time: int, data: bytes, publish_time: int) -> None:
        self.messages += 1
        try:  # not through _guard: this is the writer loop's hottest call, no closure
            self._mcap.add_message(channel_id, log_time, data, publish_time,
                                   self.messages & 0xFFFFFFFF)
        except OSError as err:
            raise self._cannot_write(err) from None

    def metadata(self, name: str, data: Mapping[str, str] | MetadataRecord) -> None:
        """One metadata record (:mod:`runlog.metadata`: its name and keys): flat strings."""
        self._guard(lambda: self._mcap.add_metadata(name, {k: str(v) for k, v in data.items()}))

    def attachment(self, name: str, media_type: str, data: bytes, log_time: int = 0) -> None:
        self._guard(lambda: self._mcap.add_attachment(log_time, log_time, name, media_type, data))

    def flush(self) -> None:
        """Close the chunk in progress and hand everything to the OS."""

        def op() -> None:
            self._mcap.flush()
            self._stream.flush()

        self._guard(op)

    def finish(self) -> None:
        """Write the summary and the footer, and close the file."""

        def op() -> None:
            self._mcap.finish()
            self._stream.flush()
            os.fsync(self._stream.fileno())

        try:
            self._guard(op)
            if self._file != self.path:
                self._guard(lambda: os.replace(self._file, self.path))
            self.finished = True
        finally:
            self.close()

    def close(self) -> None:
        """Close without finishing (after a write error); a ``whole`` writer's file goes."""
        # An error closing is the error that got us here, reported already.
        with contextlib.suppress(OSError):
            self._stream.close()
        if self._file != self.path and not self.finished:
            with contextlib.suppress(OSError):
                self._file.unlink()


def _reason(err: Exception) -> str:
    return f"{type(err).__name__}: {err}" if str(err) else type(err).__name__


def _messages_in(chunk: Chunk) -> int:
    """How many messages a (repeated) chunk holds; 0 if it does not decode."""
    try:
        return sum(isinstance(r, Message) for r in breakup_chunk(chunk, validate_crc=True))
    except READ_ERRORS:
        return 0


def _crc(stream: IO[bytes], begin: int, end: int) -> int:
    """CRC-32 of the file's bytes [begin, end), the reading position kept."""
    here = stream.tell()
    stream.seek(begin)
    crc, left = 0, end - begin
    while left > 0:
        block = stream.read(min(left, 1 << 20))
        if not block:
            break
        crc = zlib.crc32(block, crc)
        left -= len(block)
    stream.seek(here)
    return crc


RUN_LOG = "log.mcap"
"""A run directory's log (``swarm up`` writes ``runs/<config>-<run id>/log.mcap``)."""


def log_file(path: str | Path) -> Path:
    """The log ``path`` names: the file itself, or a run directory's :data:`RUN_LOG`, so a
    run directory is accepted wherever a log is. LogError for a directory without one."""
    p = Path(path)
    if not p.is_dir():
        return p
    if (p / RUN_LOG).is_file():
        return p / RUN_LOG
    raise LogError(f"{p}: a directory with no {RUN_LOG} (a run directory of swarm up "
                   "--no-record has a trajectory.npz only)")


def read_log(
    path: str | Path, *, keep: Callable[[str], bool] | Iterable[str] | None = None
) -> LogReadout:
    """Read every record of a log from its start; keep the messages whose topic ``keep`` wants.

    ``keep`` is a predicate on topic names, a collection of topics, or None for every message.
    A file whose tail is truncated is read up to its last complete record.
    """
    p = log_file(path)
    if callable(keep):
        wanted: Callable[[str], bool] = keep
    elif keep is None:
        def wanted(topic: str) -> bool:
            return True
    else:
        topics = frozenset(keep)

        def wanted(topic: str) -> bool:
            return topic in topics
    try:
        stream = open(p, "rb")  # noqa: SIM115
    except OSError as err:
        raise LogError(f"{p}: cannot read ({_why(err)})") from None
    with stream:
        out = LogReadout(path=p, size=os.fstat(stream.fileno()).st_size)
        reader = StreamReader(stream, emit_chunks=True, record_size_limit=out.size + 1)
        topic_of: dict[int, str] = {}
        schema_of: dict[int, str] = {}
        bad_chunk: Damage | None = None  # the message indexes after it say what it held
        statistics: Statistics | None = None
        chunk_at: dict[tuple[int, int, int, int, int], int] = {}  # a chunk's identity -> offset
        start = 0  # where the record being read starts

        def take(rec: object, at: int) -> None:
            if isinstance(rec, Message):
                topic = topic_of.get(rec.channel_id)
                if topic is None:
                    out.damage.append(Damage(f"message on unknown channel {rec.channel_id}",
                                             at, 1, {}, rec.log_time, rec.log_time))
                    return
                out.counts[topic] += 1
                if out.first_time is None or rec.log_time < out.first_time:
                    out.first_time = rec.log_time
                if out.last_time is None or rec.log_time > out.last_time:
                    out.last_time = rec.log_time
                if wanted(topic):
                    out.messages.append(LogMessage(topic, schema_of[rec.channel_id],
                                                   rec.log_time, rec.publish_time,
                                                   rec.sequence, rec.data))
            elif isinstance(rec, Schema):
                out.schemas.setdefault(rec.id, rec)
            elif isinstance(rec, Channel) and rec.id not in out.channels:
                out.channels[rec.id] = rec
                topic_of[rec.id] = rec.topic
                sch = out.schemas.get(rec.schema_id)
                schema_of[rec.id] = sch.name if sch is not None else ""

        try:
            for rec in reader.records:
                at, start = start, stream.tell()
                out.readable_bytes = start
                if out.data_end and not isinstance(rec, Footer):
                    out.summary = True
                if isinstance(rec, Chunk):
                    bad_chunk = None
                    ident = (rec.uncompressed_crc, rec.uncompressed_size, rec.message_start_time,
                             rec.message_end_time, len(rec.data))
                    if (first := chunk_at.setdefault(ident, at)) != at:
                        out.damage.append(Damage(
                            f"a repeat of the chunk at byte {first:,}", at,
                            repeated=_messages_in(rec), start_time=rec.message_start_time,
                            end_time=rec.message_end_time))
                        continue
                    try:
                        inner = breakup_chunk(rec, validate_crc=True)
                    except READ_ERRORS as err:
                        bad_chunk = Damage(f"damaged chunk ({_reason(err)})", at,
                                           start_time=rec.message_start_time,
                                           end_time=rec.message_end_time)
                        out.damage.append(bad_chunk)
                        continue
                    for r in inner:
                        take(r, at)
                    continue
                if isinstance(rec, MessageIndex):
                    if bad_chunk is not None:
                        n = len(rec.records)
                        bad_chunk.messages += n
                        topic = topic_of.get(rec.channel_id, f"channel {rec.channel_id}")
                        bad_chunk.channels[topic] = bad_chunk.channels.get(topic, 0) + n
                    continue
                bad_chunk = None
                take(rec, at)
                if isinstance(rec, Metadata):
                    out.metadata[rec.name] = dict(rec.metadata)
                elif isinstance(rec, Attachment):
                    out.attachments.append(rec)
                elif isinstance(rec, Header):
                    out.library = rec.library
                elif isinstance(rec, Statistics):
                    statistics = rec
                elif isinstance(rec, DataEnd):
                    out.data_end = True
                    if rec.data_section_crc and rec.data_section_crc != _crc(stream, 0, at):
                        out.damage.append(Damage("data section CRC mismatch", at))
                elif isinstance(rec, Footer):
                    out.footer = True
                    if rec.summary_start and not out.summary:
                        out.damage.append(Damage(
                            "the footer names a summary section at byte "
                            f"{rec.summary_start:,}, but there is none", at))
                    # the CRC covers the summary up to the footer's summary_offset_start
                    elif rec.summary_crc and rec.summary_start and rec.summary_crc != _crc(
                            stream, rec.summary_start, at + 1 + 8 + 8 + 8):
                        out.damage.append(Damage("summary CRC mismatch", rec.summary_start))
        except READ_ERRORS as err:
            if out.readable_bytes == 0 and not out.library:
                raise LogError(f"{p}: not an MCAP file ({err})") from None
            out.truncated = _reason(err)
        if not out.footer and out.truncated is None:
            out.truncated = "no footer"
        if out.footer and (extra := out.size - stream.tell()) > 0:
            out.damage.append(Damage(f"{extra:,} bytes after the footer (not part of the log: "
                                     "something appended to it?)", stream.tell()))
        if statistics is not None and statistics.message_count != out.message_count \
                and not out.damage:
            out.damage.append(Damage(
                f"the summary counts {statistics.message_count:,} messages, the file holds "
                f"{out.message_count:,}", 0))
    return out


def read_metadata(path: str | Path, name: str) -> dict[str, str] | None:
    """One metadata record of a finished log, through its summary's index (without reading
    the messages); None if the log has none of that name or no readable summary."""
    try:
        with open(log_file(path), "rb") as f:
            for rec in make_reader(f).iter_metadata():
                if rec.name == name:
                    return dict(rec.metadata)
    except (OSError, LogError, *READ_ERRORS):
        return None
    return None
