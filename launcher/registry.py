"""The role registry: one table from which ``swarm up`` derives what to start and how.

Each :class:`RoleSpec` says how to run one role (``python -m <module>``, whose ``main``
takes the arguments of :mod:`bus.args`, plus the role's own, which the spec builds itself:
:attr:`RoleSpec.arguments`), which instances a run has, the signal a role gets when its
launcher dies, and what its ending means. The launcher starts the roles in table order (the
clock last: it waits for every other member before tick 0), expects one liveliness token per
instance, and judges every exit by its spec.

Adding a role — a hardware bridge that replaces the world, say — is one package whose
``python -m`` entry calls :func:`bus.args.role_main`, plus one entry here (or in the
``roles`` a caller of :func:`launcher.up.up` passes).
"""

from __future__ import annotations

import signal
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from swarm.config.argtypes import format_members
from swarm.config.model import Config
from swarm.config.ros2 import PlantKind
from swarm.wire.keys import Member

__all__ = ["ROLES", "Launching", "RoleSpec", "clock_arguments", "role_named"]


@dataclass(frozen=True)
class Launching:
    """What a launcher tells its roles beyond the command line every role takes: the run's
    files, its live view's port, whom the clock waits for."""

    log: Path
    """The run's log (the recorder's ``--output``)."""
    trajectory: Path
    """The run's ``trajectory.npz``, saved by the one role that keeps the run: the recorder
    when the run records, else the clock."""
    recording: bool
    """The run has a recorder (anywhere): it keeps the run, not the clock."""
    awaited: tuple[Member, ...] = ()
    """The members the clock waits for before tick 0, beside the agents (the config's)."""
    startup_timeout: float = 60.0
    live_port: int | None = None


def _no_arguments(run: Launching) -> list[str]:
    return []


def clock_arguments(run: Launching) -> list[str]:
    """A clock's (the world's, a stand-in's): whom to await and for how long, and the run's
    trajectory when nothing records (it keeps what it published and heard)."""
    keeps = [] if run.recording else ["--trajectory", str(run.trajectory)]
    return ["--await", format_members(run.awaited),
            "--startup-timeout", str(run.startup_timeout), *keeps]


def _recorder_arguments(run: Launching) -> list[str]:
    return ["--output", str(run.log), "--trajectory", str(run.trajectory)]


def _live_arguments(run: Launching) -> list[str]:
    return ["--port", str(run.live_port)]


def _single(cfg: Config) -> list[int]:
    return [0]


def _sim_world(cfg: Config) -> list[int]:
    return [] if cfg.robot_ids_on(PlantKind.ROS2) else [0]


def _ros2_world(cfg: Config) -> list[int]:
    """A world with some robot over ROS 2 (the others, if any, simulated beside them)."""
    return [0] if cfg.robot_ids_on(PlantKind.ROS2) else []


@dataclass(frozen=True)
class RoleSpec:
    """One role of the registry: how to start it, how many, how it dies, what its end means."""

    name: str
    """The role's name in its keys (``alive/<name>/<id>``, ``event/<name>/<id>``)."""
    module: str
    """``python -m <module> CONFIG --connect ... --run-id ... --id N`` runs one instance."""
    ids: Callable[[Config], list[int]] = _single
    """The instances a run of this config has (none: the role is not started)."""
    death_signal: signal.Signals = signal.SIGKILL
    """What the kernel sends it when the launcher dies (``PR_SET_PDEATHSIG``)."""
    clock: bool = False
    """It drives the run (the world or a stand-in): started last, told every other member
    to wait for; on one host its session is the run's router; its ending is the end of the
    run."""
    exits_at_end: bool = False
    """It ends by itself, with 0, once the run is over (the recorder on the final clock)."""
    vital: bool = False
    """Its failure stops the run (a run whose log is lost is not worth going on with)."""
    recorder: bool = False
    """It writes the run's log: started only when recording."""
    live: bool = False
    """The live view: started only with ``swarm up --live PORT``."""
    restartable: bool = False
    """``[launch] restart = "on-failure"`` applies to it: it rejoins the run when restarted."""
    arguments: Callable[[Launching], list[str]] = _no_arguments
    """Its own arguments, from what the launcher tells it, beside the role command line
    (:class:`bus.cmdline.RoleArgs`) every role takes."""
    rights: str | None = None
    """The access profile it gets on the run's router (``bus.access.PROFILES``); default its
    name. A stand-in for the world states the world's (``rights="world"``)."""

    @property
    def profile(self) -> str:
        """Its access profile on the run's router (``bus.access.PROFILES``)."""
        return self.rights or self.name


ROLES: tuple[RoleSpec, ...] = (
    RoleSpec("recorder", "recorder", death_signal=signal.SIGTERM, exits_at_end=True,
             vital=True, recorder=True, arguments=_recorder_arguments),
    RoleSpec("live", "recorder.live", death_signal=signal.SIGTERM, exits_at_end=True,
             live=True, rights="recorder", arguments=_live_arguments),
    # Vital: without its references the followers would no longer run the config's
    # experiment (and a lockstep run would no longer equal `swarm sim`). Until the launcher
    # has stopped the run, they hold the last reference, never waiting for a gone leader.
    RoleSpec("leader", "leader", ids=lambda cfg: [0] if cfg.leaders else [], vital=True),
    RoleSpec("agent", "agents", ids=lambda cfg: list(cfg.robot_ids), restartable=True),
    RoleSpec("world", "simworld", clock=True, rights="world", ids=_sim_world,
             arguments=clock_arguments),
    # Driving ROS 2 robots, the world's death signal is SIGTERM: its puts never block in
    # realtime, so it still sends every robot zero velocity (simworld.plants.ros2).
    RoleSpec("world", "simworld", clock=True, rights="world", ids=_ros2_world,
             death_signal=signal.SIGTERM, arguments=clock_arguments),
)
"""The roles of a run, in start order."""


def role_named(name: str, roles: Sequence[RoleSpec] = ROLES) -> RoleSpec | None:
    """The first spec of that name (``swarm world ...`` runs it), or None."""
    return next((r for r in roles if r.name == name), None)
