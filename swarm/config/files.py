"""A config file's bytes and text: read once, bounded, UTF-8; one line for anything else."""

from __future__ import annotations

from pathlib import Path

from swarm.config.basics import ConfigError

__all__ = ["MAX_CONFIG_BYTES", "bytes_of", "text_of"]

MAX_CONFIG_BYTES = 16 << 20
"""A config is text of a few kB (100,000 robots from ``swarm gen`` take 7 MB): a larger file
is not one, and is not read further (``swarm check /dev/zero`` stops at once)."""


def bytes_of(p: Path) -> bytes:
    """The file's bytes, read once, at most :data:`MAX_CONFIG_BYTES`; ConfigError (one
    line) for anything else."""
    try:
        with p.open("rb") as f:
            data = f.read(MAX_CONFIG_BYTES + 1)
    except OSError as err:
        raise ConfigError([f"{p}: cannot read ({err.strerror})"]) from None
    if len(data) > MAX_CONFIG_BYTES:
        raise ConfigError([f"{p}: not a config: more than {MAX_CONFIG_BYTES >> 20} MiB"])
    return data


def text_of(p: Path, data: bytes) -> str:
    """The config's text: UTF-8, with or without a byte-order mark; ConfigError (one line)
    for anything else."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        utf16 = data[:2] in (b"\xff\xfe", b"\xfe\xff")
        raise ConfigError([f"{p}: not UTF-8 text{' (UTF-16? save it as UTF-8)' if utf16 else ''}"
                           f": byte {data[err.start]:#04x} at offset {err.start}"]) from None
