"""`swarm recorder`, `swarm log ...`, `swarm replay` (being written)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def register_log_commands(add: Callable[..., Any]) -> None:
    """Adds the log subcommands to the `swarm` parser."""
