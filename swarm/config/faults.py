"""The config's ``[[faults]]``: what goes wrong in a run, when, reproducibly.

Process faults (kill, pause) are the launcher's (:mod:`launcher.faults`); network faults
(drop, delay, partition) are injected in every role's seam (:mod:`bus.faults`), where the
``[realism]`` network terms become such faults too (``Config.seam_faults``).
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import StrEnum
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from swarm.config.realism import NET_KINDS, kind_among
from swarm.wire.keys import ROLES, Kind
from swarm.wire.messages import LIMIT

__all__ = ["FaultConfig", "FaultKind", "fault_problems"]


class FaultKind(StrEnum):
    """What a fault does, and who injects it (the launcher, or the roles' seam)."""

    KILL = "kill"
    """SIGKILL the target's process (by its launcher)."""
    PAUSE = "pause"
    """SIGSTOP the target's process for ``duration``, then SIGCONT (by its launcher)."""
    DROP = "drop"
    """Drop ``fraction`` of the target's publications of ``keys`` (in its Role seam)."""
    DELAY = "delay"
    """Hold each of the target's publications ``ms`` milliseconds (in its Role seam)."""
    PARTITION = "partition"
    """No message between robots of different ``groups`` (in every agent's Role seam)."""


class FaultConfig(BaseModel):
    """One fault injected into a run, at a sim time, reproducibly (drops draw from a
    generator seeded by ``run.seed`` and the fault's index)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    at: Annotated[float, Field(ge=0, allow_inf_nan=False, strict=True)]
    """Sim seconds."""
    kind: FaultKind
    target: str = ""
    """``ROLE:ID``, e.g. ``agent:3`` (kill, pause, drop, delay)."""
    duration: Annotated[float, Field(gt=0, allow_inf_nan=False, strict=True)] | None = None
    """Sim seconds (pause, drop, delay, partition)."""
    fraction: Annotated[float, Field(gt=0, le=1, allow_inf_nan=False, strict=True)] = 1.0
    """drop: the share of publications dropped."""
    keys: list[Annotated[Kind, kind_among((*NET_KINDS, Kind.EVENT))]] | None = None
    """drop, delay: the kinds of key dropped or held (default: all of them)."""
    ms: Annotated[float, Field(gt=0, le=LIMIT, allow_inf_nan=False, strict=True)] | None = None
    """delay: milliseconds."""
    groups: list[list[int]] = []
    """partition: robot ids per side."""

    @property
    def until(self) -> float:
        """When it ends (sim seconds): ``at`` for a kill, else ``at + duration``."""
        return self.at + (self.duration or 0.0)

    def member(self) -> tuple[str, int] | None:
        """The target as (role, id), None if it is not of that form."""
        role, _, rid = self.target.partition(":")
        return (role, int(rid)) if role and rid.isdigit() else None


def fault_problems(faults: Sequence[FaultConfig], ids: set[int], duration: float) -> list[str]:
    """What each fault kind needs, and that its targets are in the run (of robots ``ids``,
    ``duration`` sim seconds long): one line per problem, by the fault's index."""
    problems: list[str] = []
    for k, f in enumerate(faults):
        where = f"faults[{k}]"
        needs_target = f.kind is not FaultKind.PARTITION
        if needs_target:
            m = f.member()
            if m is None:
                problems.append(f"{where}.target: {f.target!r} is not ROLE:ID (e.g. agent:3)")
            elif m[0] == "agent" and m[1] not in ids:
                problems.append(f"{where}.target: robot {m[1]} is not in the config")
            elif m[0] not in ROLES:
                problems.append(f"{where}.target: unknown role {m[0]!r}")
        if f.kind is not FaultKind.KILL and f.duration is None:
            problems.append(f"{where}.duration: a {f.kind.value} fault needs one")
        if f.kind is FaultKind.DELAY and f.ms is None:
            problems.append(f"{where}.ms: a delay fault needs one")
        if f.kind is FaultKind.PARTITION:
            seen = [i for g in f.groups for i in g]
            if len(f.groups) < 2 or len(seen) != len(set(seen)):
                problems.append(f"{where}.groups: needs two or more disjoint groups of robots")
            problems += [f"{where}.groups: robot {i} is not in the config"
                         for i in sorted(set(seen) - ids)]
        if f.at > duration:
            problems.append(f"{where}.at: {f.at:g} is after the run's end ({duration:g})")
    return problems
