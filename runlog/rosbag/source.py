"""The finished log the rosbag export reads: its summary first (config, metadata,
attachments, the message count, the ROS 2 topics the recorder kept verbatim), without reading
a message; then its messages in file order, one chunk at a time, every chunk's CRC checked."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from mcap.reader import NonSeekingReader, make_reader
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import MCAP0_MAGIC

from swarm.config.model import Config

from ..logfile import LogError
from ..readback import config_of
from ..readout import READ_ERRORS, LogReadout

__all__ = ["log_messages", "log_summary"]


def _unfinished(src: Path) -> LogError:
    return LogError(f"{src}: not finished (no summary and footer: its recorder did not end "
                    "it); `swarm log recover` writes a finished copy to export")


def log_summary(src: Path) -> tuple[Config, LogReadout, int, frozenset[str]]:
    """The log's config, metadata and attachments, and its message count, from its summary
    (a finished log's index: nothing of its messages is read)."""
    try:
        with open(src, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                raise _unfinished(src)
            head = LogReadout(path=src, size=os.fstat(f.fileno()).st_size,
                              attachments=list(reader.iter_attachments()),
                              metadata={m.name: dict(m.metadata)
                                        for m in reader.iter_metadata()})
    except OSError as err:
        raise LogError(f"{src}: cannot read ({err.strerror})") from None
    except READ_ERRORS as err:
        with open(src, "rb") as f:
            if f.read(len(MCAP0_MAGIC)) != MCAP0_MAGIC:
                raise LogError(f"{src}: not an MCAP file ({err})") from None
        raise _unfinished(src) from None
    verbatim = frozenset(ch.topic for ch in summary.channels.values()
                         if ch.message_encoding == MessageEncoding.CDR
                         and ch.schema_id in summary.schemas
                         and summary.schemas[ch.schema_id].encoding == SchemaEncoding.ROS2)
    return config_of(head), head, summary.statistics.message_count, verbatim


def log_messages(src: Path) -> Iterator[tuple[Any, Any, Any]]:
    """(schema, channel, message) in file order, one chunk in memory at a time, every
    chunk's CRC checked."""
    with open(src, "rb") as f:
        yield from NonSeekingReader(f, validate_crcs=True).iter_messages(log_time_order=False)
