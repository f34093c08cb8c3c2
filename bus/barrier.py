"""The tick barrier: what a role's loop waits on for one tick while its callbacks store.

In lockstep the agent waits for its peers' poses of tick k and the world for every live
robot's command of tick k; the bench's bare agent waits as the agent does. Each keeps its
inbox under one condition: the callbacks only store and tick off the ids they were waiting
for, and wake the loop when the last one arrives (or its sender is gone); the loop waits
until then, a stop, or the tick's deadline. No Zenoh: the bare baseline shares it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable

__all__ = ["TickBarrier"]


class TickBarrier:
    """The ids whose message of the awaited tick has not come yet, under the one condition
    the inbox's callbacks store under. The caller holds :attr:`cond` for every method."""

    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.await_tick = -1
        self.awaiting: set[int] = set()
        """The ids still awaited for :attr:`await_tick`."""

    def complete(self) -> bool:
        """Nothing more to wait for (an inbox that waits for more, a reference, extends it)."""
        return not self.awaiting

    def expect(self, tick: int, ids: Iterable[int]) -> None:
        """Wait from now on for the message of ``tick`` (or later) from each of ``ids``."""
        self.await_tick, self.awaiting = tick, set(ids)

    def arrived(self, i: int, tick: int) -> None:
        """``i``'s message of ``tick`` came: ticked off if awaited, the loop woken if that
        completes the tick."""
        if tick >= self.await_tick and i in self.awaiting:
            self.awaiting.discard(i)
            if self.complete():
                self.cond.notify()

    def gone(self, i: int) -> None:
        """``i`` will send nothing (its liveliness token went): no longer waited for."""
        self.awaiting.discard(i)
        if self.complete():
            self.cond.notify()

    def wait(self, seconds: float, stop: Callable[[], bool]) -> bool:
        """Block until :meth:`complete`, ``stop()``, or ``seconds`` have passed; False only
        when the deadline passed first."""
        until = time.monotonic() + seconds
        while not self.complete() and not stop():
            left = until - time.monotonic()
            if left <= 0:
                return False
            self.cond.wait(min(left, 0.2))
        return True
