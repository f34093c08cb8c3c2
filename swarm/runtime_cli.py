"""`swarm up`, `swarm world|agent|leader` (being written)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def register_runtime_commands(add: Callable[..., Any]) -> None:
    """Adds the runtime subcommands to the `swarm` parser."""
