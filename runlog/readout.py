"""What reading a log gives (:func:`runlog.logfile.read_log`): the readout of a possibly
unfinished log, its messages, each damaged part it skipped; the one-line :class:`LogError`,
and what the mcap library raises on a file that is not a whole MCAP."""

from __future__ import annotations

import struct
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import zstandard
from mcap.exceptions import McapError
from mcap.records import Attachment, Channel, Schema

from swarm.wire.codec import decode_any

__all__ = ["READ_ERRORS", "Damage", "LogError", "LogMessage", "LogReadout"]


class LogError(Exception):
    """A log that cannot be written or read; the message is one line for the user."""


# What a truncated tail or a damaged record can raise while the streaming reader decodes it
# (the library's CRCValidationError is a ValueError).
READ_ERRORS = (McapError, struct.error, EOFError, ValueError, zstandard.ZstdError)


@dataclass(frozen=True)
class LogMessage:
    topic: str
    schema_name: str
    log_time: int
    publish_time: int
    sequence: int
    data: bytes

    def json(self) -> Any:
        """The message as plain values (:func:`swarm.wire.codec.decode_any`)."""
        return decode_any(self.data)


@dataclass
class Damage:
    """One damaged part of a log, skipped by the reader."""

    what: str
    """What was wrong, e.g. "damaged chunk (...)", "message on unknown channel 13824"."""
    offset: int
    """Where in the file (bytes)."""
    messages: int = 0
    """How many messages it held (from the chunk's message index), where known."""
    channels: dict[str, int] = field(default_factory=dict)
    """Topic -> messages lost, where the index names them."""
    start_time: int | None = None
    end_time: int | None = None
    """The log times (ns) of the messages lost, where known."""
    repeated: int = 0
    """Messages skipped as copies of messages read before (a repeated chunk): not lost."""

    def describe(self) -> str:
        span = ("" if self.start_time is None or self.end_time is None
                else f", log time {self.start_time / 1e9:.3f} to {self.end_time / 1e9:.3f} s")
        lost = f": {self.messages:,} messages lost" if self.messages else ""
        if self.repeated:
            lost = f": {self.repeated:,} messages repeated, read once"
        chans = ("" if not self.channels else " (" + ", ".join(
            f"{t} {n:,}" for t, n in sorted(self.channels.items())) + ")")
        return f"{self.what} at byte {self.offset:,}{lost}{span}{chans}"


@dataclass
class LogReadout:
    """What a (possibly unfinished) log holds, read from its start."""

    path: Path
    size: int
    library: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: list[Attachment] = field(default_factory=list)
    counts: Counter[str] = field(default_factory=Counter)
    messages: list[LogMessage] = field(default_factory=list)
    """The messages of the topics asked for, in file order."""
    first_time: int | None = None
    last_time: int | None = None
    data_end: bool = False
    footer: bool = False
    """The footer was read: the writer finished the file."""
    summary: bool = False
    """A summary section (schemas, channels, statistics, indexes) was read before the footer."""
    damage: list[Damage] = field(default_factory=list)
    """What the reader found damaged and skipped, in file order."""
    truncated: str | None = None
    """Why reading stopped before a footer (a writer killed mid-run), else None."""
    readable_bytes: int = 0
    """Bytes up to the end of the last complete record."""

    @property
    def finished(self) -> bool:
        """Finished by its writer and undamaged: nothing of it was lost."""
        return self.footer and not self.damage

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    @property
    def lost_messages(self) -> int:
        """Messages known to be in damaged parts."""
        return sum(d.messages for d in self.damage)

    def require_undamaged(self) -> None:
        """Raise the one-line :class:`LogError` of a damaged log (a truncated tail is not
        damage: what is before it is whole)."""
        if self.damage:
            more = f" (and {len(self.damage) - 1} more)" if len(self.damage) > 1 else ""
            raise LogError(f"{self.path}: damaged: {self.damage[0].describe()}{more}; "
                           "`swarm log recover` salvages the rest into a new file")

    def topic_schema(self) -> dict[str, str]:
        out = {}
        for ch in self.channels.values():
            sch = self.schemas.get(ch.schema_id)
            out[ch.topic] = sch.name if sch is not None else ""
        return out

    def attachment(self, name: str) -> bytes | None:
        return next((a.data for a in self.attachments if a.name == name), None)
