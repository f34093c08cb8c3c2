"""A log back into the project's own types: its Config, a Trajectory, per-tick inputs.

The Trajectory is rebuilt from the wire messages alone (``robot/<i>/state``,
``robot/<i>/cmd``, ``leader/<l>/ref``), so ``swarm log info`` prints the same summary as the
run that wrote the log. The applied (u, ω) are recomputed from the logged wheel speeds the way
the world applies them (saturation, then eq. (2)).
"""

from __future__ import annotations

import tomllib
from collections import defaultdict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np

from swarm.codec import decode
from swarm.config import Config, ConfigError, parse_config
from swarm.keys import model_for
from swarm.messages import LeaderRef, Message, MessageError, Pose, RobotState, WheelCommand
from swarm.trajectory import Trajectory

from .logfile import LogError, LogMessage, LogReadout

__all__ = [
    "TickInputs",
    "TrajectoryBuilder",
    "by_tick",
    "config_of",
    "logged_messages",
    "trajectory_from",
    "trajectory_of",
    "wire_messages",
]


def config_of(log: LogReadout) -> Config:
    """The run's config, from the verbatim TOML attachment."""
    text = log.attachment("config.toml")
    if text is None:
        raise LogError(f"{log.path}: no config.toml attachment (not written by swarm recorder?)")
    try:
        return parse_config(tomllib.loads(text.decode("utf-8")))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise LogError(f"{log.path}: config.toml attachment: {err}") from None
    except ConfigError as err:
        raise LogError(f"{log.path}: config.toml attachment: {err.problems[0]}") from None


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


@dataclass
class TickInputs:
    """Everything logged for one tick k."""

    states: dict[int, RobotState] = field(default_factory=dict)
    poses: dict[int, Pose] = field(default_factory=dict)
    refs: dict[int, LeaderRef] = field(default_factory=dict)
    """By leader id."""
    cmds: dict[int, WheelCommand] = field(default_factory=dict)


def by_tick(messages: Iterable[Message]) -> tuple[dict[int, TickInputs], list[WheelCommand]]:
    """The messages grouped by tick, and every WheelCommand in the order given."""
    ticks: dict[int, TickInputs] = defaultdict(TickInputs)
    cmds: list[WheelCommand] = []
    for msg in messages:
        if isinstance(msg, RobotState):
            ticks[msg.tick].states[msg.id] = msg
        elif isinstance(msg, Pose):
            ticks[msg.tick].poses[msg.id] = msg
        elif isinstance(msg, LeaderRef):
            ticks[msg.tick].refs[msg.id] = msg
        elif isinstance(msg, WheelCommand):
            ticks[msg.tick].cmds[msg.id] = msg
            cmds.append(msg)
    return dict(ticks), cmds


def logged_messages(log: LogReadout) -> Iterator[Message]:
    return (msg for _, msg in wire_messages(log))


def trajectory_of(log: LogReadout, cfg: Config) -> Trajectory:
    """The Trajectory the log's states, commands and leader references describe."""
    return trajectory_from(logged_messages(log), cfg, str(log.path))


def trajectory_from(messages: Iterable[Message], cfg: Config, source: str) -> Trajectory:
    """The Trajectory that states, commands and leader references describe (for a log, for
    what the launcher heard without a recorder, for what the recorder recorded)."""
    b = TrajectoryBuilder()
    for msg in messages:
        b.add(msg)
    return b.build(cfg, source)


class TrajectoryBuilder:
    """What a Trajectory is assembled from, kept compact as the messages come: per tick, each
    robot's state, command and each leader's reference (the latest of each). The recorder
    fills one as it records, so the run's trajectory needs no reading back of its log."""

    def __init__(self) -> None:
        self.states: dict[int, dict[int, tuple[float, float, float, float]]] = defaultdict(dict)
        """tick -> robot -> (t, x, y, θ)."""
        self.cmds: dict[int, dict[int, tuple[float, float]]] = defaultdict(dict)
        self.refs: dict[int, dict[int, tuple[float, float, float]]] = defaultdict(dict)

    def add(self, msg: Message) -> None:
        if isinstance(msg, RobotState):
            self.states[msg.tick][msg.id] = (msg.t, msg.x, msg.y, msg.theta)
        elif isinstance(msg, WheelCommand):
            self.cmds[msg.tick][msg.id] = (msg.w_left, msg.w_right)
        elif isinstance(msg, LeaderRef):
            self.refs[msg.tick][msg.id] = (msg.x, msg.y, msg.theta)

    def build(self, cfg: Config, source: str) -> Trajectory:
        """Samples are the ticks with a state of some robot (a last tick with fewer states
        than the one before was cut short, and is dropped); a robot or leader missing at some
        tick keeps its last pose (the world stops publishing a robot it has lost)."""
        states = self.states
        robot_ids = sorted({i for tk in states.values() for i in tk})
        if not robot_ids:
            raise LogError(f"{source}: no robot/<i>/state messages")
        ks = sorted(k for k, tk in states.items() if tk)
        if len(ks) > 1 and len(states[ks[-1]]) < len(states[ks[-2]]):
            ks.pop()  # the last tick was cut short (the writer stopped mid-tick)
        lvs = sorted((lv for lv in cfg.leaders if any(lv.id in self.refs.get(k, ()) for k in ks)),
                     key=lambda lv: lv.id)
        n, m, kk = len(robot_ids), len(lvs), len(ks)
        poses = np.full((kk, n, 3), np.nan)
        leaders = np.full((kk, m, 3), np.nan)
        wl = np.full((max(kk - 1, 0), n), np.nan)
        wr = np.full_like(wl, np.nan)
        t = np.empty(kk)
        for row, k in enumerate(ks):
            tk, cmds, refs = states[k], self.cmds.get(k, {}), self.refs.get(k, {})
            t[row] = next(iter(tk.values()))[0]
            for col, i in enumerate(robot_ids):
                s = tk.get(i)
                if s is not None:
                    poses[row, col] = s[1:]
                c = cmds.get(i)
                if c is not None and row < kk - 1:
                    wl[row, col], wr[row, col] = c
            for col, lv in enumerate(lvs):
                r = refs.get(lv.id)
                if r is not None:
                    leaders[row, col] = r
        return Trajectory.from_samples(cfg, t, robot_ids, poses, wl, wr,
                                       [lv.id for lv in lvs], leaders.reshape(kk, m, 3))
