"""What every subcommand shares: loading a config and reporting its problems, one per line."""

from __future__ import annotations

import sys

from swarm.config import Config, ConfigError, load_config

__all__ = ["config_or_report"]


def config_or_report(path: str) -> Config | None:
    """The validated config, or None after printing each problem as one `error:` line."""
    try:
        return load_config(path)
    except ConfigError as err:
        for line in err.problems:
            print(f"error: {line}", file=sys.stderr)
        return None
