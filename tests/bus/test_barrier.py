"""The tick barrier: a loop blocked in ``wait`` is woken by the callback that ticks off the
last awaited id (or by its sender's loss), and by nothing earlier; a stale tick counts for
nothing; the deadline ends the wait as a miss."""

from __future__ import annotations

import threading
import time

from bus.barrier import TickBarrier


def _waiter(b: TickBarrier, seconds: float, out: list[bool]) -> threading.Thread:
    def run() -> None:
        with b.cond:
            out.append(b.wait(seconds, lambda: False))

    t = threading.Thread(target=run)
    t.start()
    return t


def test_the_last_awaited_message_of_the_tick_wakes_the_loop() -> None:
    b, out = TickBarrier(), []
    with b.cond:
        b.expect(7, {1, 2, 3})
    t = _waiter(b, 30.0, out)
    with b.cond:
        b.arrived(1, 7)
        b.arrived(2, 6)  # an old tick's message: still awaited
        b.arrived(9, 7)  # not awaited: changes nothing
        assert b.awaiting == {2, 3} and not b.complete()
    with b.cond:
        b.arrived(2, 7)
        b.gone(3)  # its sender is gone: the tick completes without it
    t.join(10)
    assert not t.is_alive() and out == [True]


def test_the_deadline_ends_the_wait_as_a_miss() -> None:
    b, out = TickBarrier(), []
    with b.cond:
        b.expect(0, {1})
    t0 = time.monotonic()
    _waiter(b, 0.3, out).join(10)
    assert out == [False] and time.monotonic() - t0 >= 0.3
    assert b.awaiting == {1}


def test_a_stop_ends_the_wait_without_a_miss() -> None:
    b, stop = TickBarrier(), threading.Event()
    with b.cond:
        b.expect(0, {1})
        stop.set()
        assert b.wait(30.0, stop.is_set) is True
