"""A log back into the project's own types: its Config and a Trajectory.

The Trajectory is rebuilt from the wire messages alone (``robot/<i>/state``,
``robot/<i>/cmd``, ``leader/<l>/ref``), so ``swarm log info`` prints the same summary as the
run that wrote the log. The applied (u, ω) are recomputed from the logged wheel speeds the way
the world applies them (saturation, then eq. (2)).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

from swarm.config.model import Config, ConfigError, parse_config
from swarm.config.overrides import OverrideError, apply_overrides, parse_override
from swarm.law.controller import Controller, ControllerError, load_controller
from swarm.sim.trajectory import NoStates, Trajectory, TrajectoryBuilder
from swarm.wire.codec import decode
from swarm.wire.keys import model_for
from swarm.wire.messages import Message, MessageError

from .logfile import LogError, LogMessage, LogReadout
from .metadata import OVERRIDES, controller_in

__all__ = [
    "config_of",
    "controller_of",
    "logged_messages",
    "overrides_in",
    "trajectory_from",
    "trajectory_of",
    "wire_messages",
]


def config_of(log: LogReadout) -> Config:
    """The run's config, from the verbatim TOML attachment and the overrides set on it."""
    text = log.attachment("config.toml")
    if text is None:
        raise LogError(f"{log.path}: no config.toml attachment (not written by swarm recorder?)")
    try:
        doc = tomllib.loads(text.decode("utf-8"))
        return parse_config(apply_overrides(doc, [parse_override(o) for o in overrides_in(log)]))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise LogError(f"{log.path}: config.toml attachment: {err}") from None
    except ConfigError as err:
        raise LogError(f"{log.path}: config.toml attachment: {err.problems[0]}") from None
    except OverrideError as err:
        raise LogError(f"{log.path}: {OVERRIDES}: {err}") from None


def overrides_in(log: LogReadout) -> list[str]:
    """The ``--set PATH=VALUE`` texts the run set on top of its config file, in order."""
    record = log.metadata.get(OVERRIDES, {})
    return [record[k] for k in sorted(record, key=int)]


def controller_of(log: LogReadout, cfg: Config) -> Controller | None:
    """The user controller the run of ``log`` ran (None: the paper's law), loaded from the
    source its ``swarm.controller`` metadata names; LogError (one line) if that source is gone
    or is not the one that ran (another SHA-256)."""
    if cfg.controller is None:
        return None
    meta = controller_in(log.metadata)
    c = cfg.controller
    where = f"{log.path}: controller {c.function}"
    if c.is_file:
        if not meta.get("path"):
            raise LogError(f"{where}: the log does not say where its source was")
        c = c.model_copy(update={"function": f"{meta['path']}:{c.name}"})
    try:
        c = c.located(Path.cwd())
    except ValueError as err:
        raise LogError(f"{where}: {err}") from None
    if c.source.sha256 != meta.get("sha256"):
        raise LogError(f"{where}: {c.source.path} is not the source that ran (SHA-256 "
                       f"{c.source.sha256[:16]}..., the log's {meta.get('sha256', '?')[:16]}...)")
    try:
        controller = load_controller(c)
    except ControllerError as err:
        raise LogError(f"{where}: {err}") from None
    if controller is not None:
        controller.name = cfg.controller.function  # as the run named it, faults included
        controller.budget = math.inf  # recomputed as the function answers, however slowly
    return controller


def wire_messages(log: LogReadout) -> Iterator[tuple[LogMessage, Message]]:
    """The kept wire messages that decode as their key's model, in file order."""
    for m in log.messages:
        model = model_for(m.topic)
        if model is None:
            continue
        try:
            yield m, decode(model, m.data, m.topic)
        except MessageError:
            continue


def logged_messages(log: LogReadout) -> Iterator[Message]:
    return (msg for _, msg in wire_messages(log))


def trajectory_of(log: LogReadout, cfg: Config) -> Trajectory:
    """The Trajectory the log's states, commands and leader references describe."""
    return trajectory_from(logged_messages(log), cfg, str(log.path), overrides_in(log))


def trajectory_from(messages: Iterable[Message], cfg: Config, source: str,
                    overrides: Sequence[str] = ()) -> Trajectory:
    """The Trajectory that states, commands and leader references describe (a log's)."""
    b = TrajectoryBuilder()
    for msg in messages:
        b.add(msg)
    try:
        return b.build(cfg, overrides)
    except NoStates:
        raise LogError(f"{source}: no robot/<i>/state messages") from None
