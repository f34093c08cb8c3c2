"""Opening Zenoh sessions the way every role and test does.

Single host (the default): the run's clock (the world) opens a *router* session listening on
a loopback port; every other role is a *client* of it, with multicast scouting off, so two
runs or two tests never hear each other and every message is routed — in order — by that one
router, and the tick path's state and commands are one hop each. Several hosts: a standalone
router (``swarm router``) instead. The config's ``[zenoh]`` table (json5 keys, e.g.
``"connect/endpoints"``) or a Zenoh config file is applied on top, unchanged.
"""

from __future__ import annotations

import json
import re
import socket
from pathlib import Path
from typing import Any

import zenoh

__all__ = ["SessionError", "connect_retry", "free_port", "open_session", "read_settings",
           "zenoh_config", "zenoh_table_problems"]


class SessionError(Exception):
    """Zenoh could not be configured or reached."""


def _zenoh_says(err: Exception) -> str:
    """Zenoh's message on one line, without the Rust source location it ends with
    (" at /…/x.rs:62.")."""
    return " ".join(re.sub(r"\s+at \S+\.rs:\d+\.?", "", str(err)).split())


def zenoh_table_problems(table: dict[str, Any]) -> list[str]:
    """One line per key of a config's ``[zenoh]`` table that Zenoh refuses (an unknown key,
    a value of the wrong type, ``mode = "banana"``), found by applying the table to a Zenoh
    config as every session will: at ``swarm check``, not when the roles start."""
    problems = []
    for key, value in table.items():
        try:
            zenoh.Config().insert_json5(key, json.dumps(value))
        except (zenoh.ZError, ValueError, TypeError) as err:
            said = re.search(r'msg: "(.*?)", location', str(err))
            problems.append(f"zenoh.{key}: {said.group(1) if said else _zenoh_says(err)}")
    return problems


def free_port() -> int:
    """A TCP port on 127.0.0.1 nobody listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def connect_retry(seconds: float) -> dict[str, Any]:
    """A client's settings to keep trying to reach its router for ``seconds`` (every 20 ms at
    first): roles started beside the process that opens the router wait for it to listen."""
    if seconds <= 0:
        return {}
    return {"connect/timeout_ms": round(seconds * 1000),
            "connect/retry": {"period_init_ms": 20, "period_max_ms": 200,
                              "period_increase_factor": 2}}


def read_settings(path: str | Path) -> dict[str, Any]:
    """Zenoh settings (json5 key -> value) from a JSON file, e.g. a router's access rules."""
    try:
        settings = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise SessionError(f"{path}: cannot read Zenoh settings ({err})") from None
    if not isinstance(settings, dict):
        raise SessionError(f"{path}: Zenoh settings must be a JSON object")
    return settings


def zenoh_config(
    *,
    mode: str,
    endpoint: str,
    overrides: dict[str, Any] | None = None,
    config_file: str | Path | None = None,
) -> zenoh.Config:
    """A router listening on ``endpoint``, or a client connecting to it."""
    try:
        conf = zenoh.Config.from_file(str(config_file)) if config_file else zenoh.Config()
        conf.insert_json5("mode", json.dumps(mode))
        conf.insert_json5("scouting/multicast/enabled", "false")
        side = "listen" if mode == "router" else "connect"
        conf.insert_json5(f"{side}/endpoints", json.dumps([endpoint]))
        for key, value in (overrides or {}).items():
            conf.insert_json5(key, json.dumps(value))
    except (zenoh.ZError, ValueError, OSError) as err:
        raise SessionError(f"zenoh config: {_zenoh_says(err)}") from None
    return conf


def open_session(conf: zenoh.Config) -> zenoh.Session:
    """A Zenoh session; SessionError with Zenoh's reason when it cannot open."""
    try:
        return zenoh.open(conf)
    except zenoh.ZError as err:
        raise SessionError(f"cannot open a Zenoh session: {_zenoh_says(err)}") from None
