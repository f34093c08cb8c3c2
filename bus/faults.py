"""Faults declared in the config, injected in the seam: drop, delay, partition.

Each :class:`~bus.role.Role` holds one :class:`Faults` for the faults that concern it. Time is
the run's sim time as the role knows it (the latest ``t`` it sent or received), so a fault
hits the same ticks in every run of a config. Drops draw from a generator seeded by the run's
seed, the fault's index and the role, so a lockstep run drops the same messages every time.
No kernel support is needed (this machine's kernel has no netem).

- ``drop``: a publication of the target of one of the fault's key kinds is not sent, with
  probability ``fraction``;
- ``delay``: each publication of the target (of the fault's key kinds) leaves ``ms`` late
  (the role's loop waits);
- ``partition``: an agent does not take in a message from a robot on another side (its pose,
  for the neighbours; the world and the leader are on every side).

A fault acts while at <= t < at + duration, and one that lasts to the run's end acts at
its final tick (t = run.duration) too. A fault's start and end are reported as ``fault``
events by the role it acts in (kill and
pause are the launcher's, and it reports them). The ``[realism]`` network terms are such
faults too, over the whole run (:meth:`swarm.config.model.Config.seam_faults`), reported as
``fault realism …``.
"""

from __future__ import annotations

import random
import threading
import time
from dataclasses import dataclass, field

from swarm.config.model import Config, FaultConfig, FaultKind
from swarm.wire.keys import Key, Kind

__all__ = ["Faults"]

_SEAM = (FaultKind.DROP, FaultKind.DELAY, FaultKind.PARTITION)


@dataclass
class _Active:
    label: str
    """How its events name it: its index in ``[[faults]]``, or ``realism``."""
    fault: FaultConfig
    rng: random.Random
    started: bool = False
    ended: bool = False
    dropped: int = 0


@dataclass
class Faults:
    """The seam's faults of one role instance (``name``, ``rid``)."""

    cfg: Config
    name: str
    rid: int
    now: float = 0.0
    """The latest sim time this role has seen."""
    _faults: list[_Active] = field(default_factory=list)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def __post_init__(self) -> None:
        me = (self.name, self.rid)
        declared = len(self.cfg.faults)
        for k, f in enumerate(self.cfg.seam_faults()):
            mine = (f.kind is FaultKind.PARTITION and self.name == "agent"
                    and any(self.rid in g for g in f.groups)) or (
                    f.kind in _SEAM and f.member() == me)
            if mine:
                seed = f"{self.cfg.run.seed}/{k}/{self.name}/{self.rid}"  # by its sha512
                label = str(k) if k < declared else "realism"
                self._faults.append(_Active(label, f, random.Random(seed)))

    def __bool__(self) -> bool:
        return bool(self._faults)

    def saw(self, t: float) -> None:
        """The role sent or received a message of sim time ``t``."""
        with self._lock:
            self.now = max(self.now, t)

    def _on(self, a: _Active) -> bool:
        f = a.fault
        return f.at <= self.now and (self.now < f.until or f.until >= self.cfg.run.duration)

    def on_publish(self, kind: Kind | None) -> bool:
        """Before a publication of ``kind``: hold it (delay); False to drop it."""
        delay = 0.0
        send = True
        with self._lock:
            for a in self._faults:
                if not self._on(a):
                    continue
                f = a.fault
                if f.keys is not None and (kind is None or kind.value not in f.keys):
                    continue
                if f.kind is FaultKind.DELAY and f.ms is not None:
                    delay += f.ms / 1000.0
                elif (f.kind is FaultKind.DROP and kind is not None
                      and a.rng.random() < f.fraction):
                    a.dropped += 1
                    send = False
        if delay and send:
            time.sleep(delay)  # the injected delay itself, not a synchronisation
        return send

    def blocks(self, key: Key | None) -> bool:
        """A message on ``key`` does not cross the partition to this agent."""
        if key is None or key.id is None or key.kind not in (Kind.POSE, Kind.STATUS):
            return False
        with self._lock:
            for a in self._faults:
                if a.fault.kind is FaultKind.PARTITION and self._on(a):
                    side = next(g for g in a.fault.groups if self.rid in g)
                    if key.id not in side:
                        a.dropped += 1
                        return True
        return False

    def transitions(self) -> list[str]:
        """Faults that started or ended since the last call, as event details."""
        out: list[str] = []
        with self._lock:
            for a in self._faults:
                f = a.fault
                if not a.started and self.now >= f.until:
                    a.started = a.ended = True  # over before this role began (a restart)
                    continue
                if not a.started and self.now >= f.at:
                    a.started = True
                    out.append(f"fault {a.label} {f.kind.value} starts: {_describe(f)}")
                if a.started and not a.ended and self.now >= f.until:
                    a.ended = True
                    dropped = "" if f.kind is FaultKind.DELAY else f" ({a.dropped} dropped)"
                    out.append(f"fault {a.label} {f.kind.value} ends{dropped}")
        return out


def _describe(f: FaultConfig) -> str:
    if f.kind is FaultKind.DROP:
        what = f"{f.fraction:g} of {','.join(f.keys or ['all'])} of {f.target}"
    elif f.kind is FaultKind.DELAY:
        what = f"{f.ms or 0:g} ms on {','.join(f.keys or ['all'])} of {f.target}"
    else:
        what = " | ".join(",".join(map(str, g)) for g in f.groups)
    return f"{what}, t = {f.at:g} to {f.until:g} s"
