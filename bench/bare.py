"""Bare-Zenoh baseline of the runtime's message pattern, with no control work.

Started by :mod:`bench.harness` as real OS processes, each a Zenoh *client* of a router
session the benchmark opens (loopback, multicast scouting off), as ``swarm up`` does:

    python -m bench.bare world PLAN --connect EP --run-id R [--replay poses.json]
    python -m bench.bare agent PLAN --connect EP --run-id R --id I
    python -m bench.bare echo - --connect EP --run-id - --handoff indirect

``PLAN`` is the run's :class:`bench.plan.BarePlan` (JSON, from the run's validated config).
``echo`` is the benchmark's round-trip probe of one thread hand-over pattern.

Variants that measure what a suggested change would buy (:class:`Variant`): ``--direct``,
``--world-poses``, ``--world-batches``, ``--lowlatency``, ``--express`` (both roles),
``--stagger`` (realtime agents), ``--listen`` (world) and ``--priority`` (both: the
runtime's ``SCHED_FIFO``, :mod:`bus.priority`).

The pattern per tick k, on the same keys as the runtime (``swarm/<run>/...``):

- world: ``world/clock`` (k), then ``robot/<i>/state`` (k) to every robot; in lockstep it
  waits for every ``robot/<i>/cmd`` (k) and goes on to k+1; in realtime it paces ticks at
  ``dt / time_scale`` wall seconds and drains whatever commands arrived.
- agent i: on state(k), moves its cell subscriptions (the runtime's ``CellTracker``: the 3×3
  blocks of this and last tick's cell), publishes ``pose/<cx>/<cy>/<i>`` (k), waits
  (lockstep) for pose(k) of exactly the peers the runtime waits for (``swarm.wire.cells.must_wait``
  on the peers' pose(k-1), start poses at k = 0), then publishes ``robot/<i>/cmd`` (k).
  In realtime it decimates to ``control_rate`` and answers at once with the latest peers.

What is *not* here: typed messages (payloads are the codec's encoding of dicts with the same
fields, so sizes match, decoded unchecked: ``swarm.wire.codec.encode`` and ``decode_any``),
pydantic, numpy, the control law, events,
status messages, the recorder. The world does not integrate: with ``--replay`` it publishes
the poses of a recorded runtime trajectory (JSON, converted by the benchmark from the run's
``trajectory.npz``), so the agents cross the same cells and wait for the same peers as in
that run; without it the robots stay at their start poses.

Threads are as in the runtime: Zenoh callbacks decode and store under one condition; the
main thread waits, publishes. This is the bare-Zenoh baseline, so it calls Zenoh itself
(the variants need options :class:`bus.link.Link` does not offer); it takes the token wait
from ``Link.await_tokens``, the keys from ``swarm.wire.keys``, the cell geometry from
``swarm.wire.cells``, the payloads' encoding from ``swarm.wire.codec`` and its command line, death
signal and stop from ``bus.process``, as the roles do; none of them loads pydantic or numpy
(the ``swarm`` package's ``__init__`` imports nothing), so the baseline's memory is that of
Python + zenoh + msgspec + this file.
"""

from __future__ import annotations

import argparse
import math
import os
import queue
import signal
import sys
import threading
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zenoh

from bench.plan import ECHO_ALIVE, ECHO_BACK, ECHO_PING, HANDOFFS, LOWLATENCY, BarePlan
from bus.link import Link
from bus.priority import realtime_priority
from bus.process import add_role_arguments, die_with_parent, stop_on_signals
from bus.session import open_session, zenoh_config
from swarm.wire.cells import CellTracker, cell_of, must_wait
from swarm.wire.codec import decode_any, encode
from swarm.wire.keys import Keys

__all__ = ["Variant", "main"]

Json = dict[str, Any]
OnSample = Callable[[zenoh.Sample], None]


@dataclass(frozen=True)
class Variant:
    """How this process deviates from the runtime's pattern (all off: the pattern itself)."""

    direct: bool = False
    """Callbacks on Zenoh's network thread (``Callback(indirect=False)``) instead of
    zenoh-python's default, a Python thread per subscriber fed through a channel."""
    express: bool = False
    """Publishers declared with ``express=True`` (Zenoh sends without batching)."""
    block: bool = False
    """Tick-path publishers block rather than drop (lockstep, as ``Role.publisher``)."""
    stagger: bool = False
    """Realtime: spread the agents' control ticks over the control period."""
    world_poses: str = ""
    """"each": the world publishes every pose key, agents do not; "batch": one message per
    occupied cell (key ``pose/<cx>/<cy>/batch``)."""


class Net:
    """The session with the variant's publishing and callback options applied."""

    def __init__(self, session: zenoh.Session, variant: Variant) -> None:
        self.session, self.variant = session, variant
        self._kw: Json = {}
        if variant.express:
            self._kw["express"] = True
        if variant.block:
            self._kw["congestion_control"] = zenoh.CongestionControl.BLOCK

    def publisher(self, key: str) -> zenoh.Publisher:
        return self.session.declare_publisher(key, **self._kw)

    def put(self, key: str, payload: bytes) -> None:
        self.session.put(key, payload, **self._kw)

    def subscribe(self, key: str, fn: OnSample) -> zenoh.Subscriber[None]:
        if self.variant.direct:
            return self.session.declare_subscriber(key, zenoh.handlers.Callback(
                fn, indirect=False))
        return self.session.declare_subscriber(key, fn)

    def token(self, key: str) -> zenoh.LivelinessToken:
        return self.session.liveliness().declare_token(key)


# ----------------------------------------------------------------------------- world


def run_world(plan: BarePlan, net: Net, keys: Keys, replay: str | None,
              stop: threading.Event) -> Json:
    ids = plan.ids
    poses: list[list[list[float]]]
    if replay:  # JSON [[[x, y, theta] per robot in id order] per tick], read before tick 0
        poses = decode_any(Path(replay).read_bytes())
    else:
        poses = [[list(plan.starts[i]) for i in ids]]
    clock_pub = net.publisher(keys.clock)
    state_pubs = {i: net.publisher(keys.state(i)) for i in ids}
    inbox: queue.SimpleQueue[tuple[int, int]] = queue.SimpleQueue()

    def on_cmd(sample: zenoh.Sample) -> None:
        m = decode_any(sample.payload.to_bytes())
        inbox.put((m["id"], m["tick"]))

    cmd_sub = net.subscribe(keys.cmd("*"), on_cmd)

    # Start when every agent's liveliness token is there (as the runtime world does).
    token = net.token(keys.alive("world", 0))
    agents = {keys.alive("agent", i) for i in ids}
    if not Link(net.session).await_tokens(keys.alive_all("agent"), agents.issubset,
                                          float("inf"), stop.is_set):
        return {"ticks": 0}

    live = list(ids)
    dt, missed = plan.dt, 0
    wall_dt = dt / plan.time_scale
    world_poses = net.variant.world_poses
    start = time.monotonic()
    k = 0
    for k in range(plan.steps):
        if stop.is_set():
            break
        t = k * dt
        clock_pub.put(encode({"tick": k, "t": t, "live": live, "final": False}))
        row = poses[min(k, len(poses) - 1)]
        batches: dict[tuple[int, int], list[Json]] = defaultdict(list)
        for n, i in enumerate(ids):
            x, y, th = row[n]
            msg = {"id": i, "tick": k, "t": t, "x": x, "y": y, "theta": th}
            payload = encode(msg)
            if world_poses == "each":
                net.put(keys.pose(cell_of(x, y, plan.cell_size), i), payload)
            elif world_poses == "batch":
                batches[cell_of(x, y, plan.cell_size)].append(msg)
            state_pubs[i].put(payload)
        for cell, msgs in sorted(batches.items()):
            net.put(keys.pose(cell, "batch"), encode({"batch": msgs}))
        if plan.lockstep:
            got: set[int] = set()
            until = time.monotonic() + plan.deadline
            while len(got) < len(live) and not stop.is_set():
                try:
                    rid, tick = inbox.get(timeout=max(0.0, min(until - time.monotonic(), 0.2)))
                except queue.Empty:
                    if time.monotonic() >= until:
                        missed += len(live) - len(got)
                        break
                    continue
                if tick == k:
                    got.add(rid)
        else:
            while True:
                try:
                    inbox.get_nowait()
                except queue.Empty:
                    break
            wait = start + (k + 1) * wall_dt - time.monotonic()
            if wait > 0:
                time.sleep(wait)
    clock_pub.put(encode({"tick": plan.steps, "t": plan.steps * dt, "live": live,
                          "final": True}))
    time.sleep(0.2)  # let the final clock leave before the session closes
    cmd_sub.undeclare()
    token.undeclare()
    return {"ticks": k + 1, "missed": missed, "wall": time.monotonic() - start}


# ----------------------------------------------------------------------------- agent


class _Inbox:
    def __init__(self, me: int) -> None:
        self.me = me
        self.cond = threading.Condition()
        self.state: Json | None = None
        self.peers: dict[int, Json] = {}
        self.received: dict[int, int] = {}
        self.await_tick = -1
        self.awaiting: set[int] = set()

    def on_state(self, sample: zenoh.Sample) -> None:
        m = decode_any(sample.payload.to_bytes())
        with self.cond:
            self.state = m
            self.cond.notify()

    def on_pose(self, sample: zenoh.Sample) -> None:
        m = decode_any(sample.payload.to_bytes())
        msgs = m.get("batch", (m,))
        with self.cond:
            for p in msgs:
                j = p["id"]
                if j == self.me:
                    continue
                self.peers[j] = p
                self.received[j] = self.received.get(j, 0) + 1
                if p["tick"] >= self.await_tick and j in self.awaiting:
                    self.awaiting.discard(j)
                    if not self.awaiting:
                        self.cond.notify()


def run_agent(plan: BarePlan, net: Net, keys: Keys, me: int, stop: threading.Event) -> Json:
    ib = _Inbox(me)
    x0, y0 = plan.starts[me][:2]
    tracker = CellTracker(plan.cell_size, x0, y0)
    starts = {j: (s[0], s[1]) for j, s in plan.starts.items() if j != me}
    subs: dict[tuple[int, int], zenoh.Subscriber[None]] = {}

    def resubscribe(wanted: frozenset[tuple[int, int]]) -> None:
        if wanted == subs.keys():
            return
        for cell in sorted(wanted - subs.keys()):
            subs[cell] = net.subscribe(keys.pose_cell(cell), ib.on_pose)
        for cell in sorted(subs.keys() - wanted):
            subs.pop(cell).undeclare()

    resubscribe(tracker.wanted())
    state_sub = net.subscribe(keys.state(me), ib.on_state)
    cmd_pub = net.publisher(keys.cmd(me))
    pose_cell: tuple[int, int] | None = None
    pose_pub: zenoh.Publisher | None = None
    token = net.token(keys.alive("agent", me))
    period = 1.0 / plan.control_rate
    every = max(1, round(period / plan.dt))
    last_t = -math.inf
    tick, ticks, missed, resubs = -1, 0, 0, 0
    while not stop.is_set():
        with ib.cond:
            while not stop.is_set() and (ib.state is None or ib.state["tick"] <= tick):
                ib.cond.wait(0.2)
            if stop.is_set() or ib.state is None:
                break
            st = ib.state
        tick, t = st["tick"], st["t"]
        if not plan.lockstep:
            if net.variant.stagger:  # agent i computes on ticks k with (k + i) % every == 0
                if (tick + me) % every:
                    continue
            elif t - last_t < period - plan.dt / 2:
                continue
            last_t = t
        ticks += 1
        x, y = st["x"], st["y"]
        before = set(subs)
        resubscribe(tracker.move(x, y))
        resubs += set(subs) != before
        if not net.variant.world_poses:  # else the world published pose(k) already
            if tracker.cell != pose_cell or pose_pub is None:
                if pose_pub is not None:
                    pose_pub.undeclare()
                pose_cell = tracker.cell
                pose_pub = net.publisher(keys.pose(pose_cell, me))
            pose_pub.put(encode({"id": me, "tick": tick, "t": t, "x": x, "y": y,
                                 "theta": st["theta"]}))
        with ib.cond:
            if plan.lockstep:
                known = starts if tick == 0 else {
                    j: (p["x"], p["y"]) for j, p in ib.peers.items() if p["tick"] >= tick - 1}
                need = must_wait(x, y, known, plan.R_s, plan.v_max, plan.dt)
                ib.await_tick = tick
                ib.awaiting = {j for j in need if j not in ib.peers or ib.peers[j]["tick"] < tick}
                until = time.monotonic() + plan.deadline
                while ib.awaiting and not stop.is_set():
                    left = until - time.monotonic()
                    if left <= 0:
                        missed += 1
                        break
                    ib.cond.wait(min(left, 0.2))
                nbrs = sorted(j for j, p in ib.peers.items() if p["tick"] == tick)
            else:
                nbrs = sorted(j for j, p in ib.peers.items() if t - p["t"] <= plan.peer_timeout)
        cmd_pub.put(encode({"id": me, "tick": tick, "t": t, "w_left": 0.0, "w_right": 0.0,
                            "u": 0.0, "omega": 0.0, "theta_d": 0.0, "neighbours": nbrs,
                            "collision": False}))
    with ib.cond:
        received = dict(ib.received)
    token.undeclare()
    state_sub.undeclare()
    return {"id": me, "ticks": ticks, "last_tick": tick, "received": received,
            "missed": missed, "resubscriptions": resubs}


# ----------------------------------------------------------------------------- echo

def run_echo(session: zenoh.Session, handoff: str, stop: threading.Event) -> Json:
    """Answer every ``bench/echo/ping`` on ``bench/echo/back``: one thread hand-over pattern.

    indirect: zenoh-python's default callback (a Python thread per subscriber), which
              stores and wakes the main thread through a Condition, as the roles do;
    direct:   the same, with ``Callback(indirect=False)`` (runs on Zenoh's network thread);
    channel:  a FifoChannel handler, one thread blocks in ``recv()`` and answers (no Condition);
    callback: the callback publishes the answer itself (no hand-over; DESIGN forbids it).
    """
    back = session.declare_publisher(ECHO_BACK)
    n = 0
    sub: zenoh.Subscriber[Any]
    if handoff == "callback":
        def echo(sample: zenoh.Sample) -> None:
            back.put(sample.payload.to_bytes())

        sub = session.declare_subscriber(ECHO_PING, echo)
        token = session.liveliness().declare_token(ECHO_ALIVE)
        stop.wait()
    elif handoff == "channel":
        channel = session.declare_subscriber(ECHO_PING, zenoh.handlers.FifoChannel(256))
        sub = channel
        token = session.liveliness().declare_token(ECHO_ALIVE)

        def loop() -> None:  # blocks in recv(); a daemon thread, so a signal can still stop us
            while True:
                try:
                    sample = channel.recv()
                except zenoh.ZError:
                    return
                back.put(sample.payload.to_bytes())

        threading.Thread(target=loop, daemon=True).start()
        stop.wait()
    else:
        cond = threading.Condition()
        box: list[bytes] = []

        def on_ping(sample: zenoh.Sample) -> None:
            with cond:
                box.append(sample.payload.to_bytes())
                cond.notify()

        if handoff == "direct":
            sub = session.declare_subscriber(ECHO_PING, zenoh.handlers.Callback(
                on_ping, indirect=False))
        else:
            sub = session.declare_subscriber(ECHO_PING, on_ping)
        token = session.liveliness().declare_token(ECHO_ALIVE)
        while not stop.is_set():
            with cond:
                while not box and not stop.is_set():
                    cond.wait(0.2)
                if stop.is_set():
                    break
                b = box.pop()
            back.put(b)
            n += 1
    token.undeclare()
    sub.undeclare()
    return {"echoed": n}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.bare",
                                 description=(__doc__ or "").split("\n", 1)[0])
    ap.add_argument("role", choices=["world", "agent", "echo"])
    add_role_arguments(ap, first="plan", first_help="the run's BarePlan JSON (echo: ignored, "
                       "pass -)", death_signal=signal.SIGTERM)
    ap.add_argument("--replay", help="world: publish these poses (JSON, ticks x robots x 3)")
    ap.add_argument("--direct", action="store_true",
                    help="variant: callbacks on Zenoh's network thread (indirect=False)")
    ap.add_argument("--world-poses", action="store_const", const="each", default="",
                    help="variant: the world publishes the pose keys, agents do not "
                         "(two router traversals per lockstep tick instead of three)")
    ap.add_argument("--world-batches", dest="world_poses", action="store_const",
                    const="batch", help="variant: as --world-poses, but one message per "
                                        "occupied cell (key pose/<cx>/<cy>/batch)")
    ap.add_argument("--handoff", default="indirect", choices=HANDOFFS, help="echo only")
    ap.add_argument("--lowlatency", action="store_true",
                    help="variant: Zenoh's lowlatency transport (the router must match)")
    ap.add_argument("--express", action="store_true",
                    help="variant: publishers with express=True")
    ap.add_argument("--stagger", action="store_true",
                    help="variant (realtime): agents compute on different world ticks")
    ap.add_argument("--listen", action="store_true",
                    help="world: be the router, listening on the --connect endpoint "
                         "(variant: every message one TCP hop shorter to/from the world)")
    ap.add_argument("--peers", action="store_true",
                    help="agent: a Zenoh peer (listening on loopback, meeting the other peers "
                         "through the router's gossip), so poses go agent to agent, one hop")
    ap.add_argument("--priority", type=int, default=0, metavar="P",
                    help="variant: run under SCHED_FIFO at P, as the runtime's tick path does "
                         "in realtime ([realtime] priority)")
    args = ap.parse_args(argv)
    if (note := realtime_priority(args.priority)) is not None:
        print(f"note: {note}", file=sys.stderr, flush=True)
    die_with_parent(os.getppid() if args.parent_pid is None else args.parent_pid,
                    args.death_signal)  # SIGTERM when the benchmark dies, as roles get theirs
    stop = stop_on_signals(threading.Event())
    overrides = dict(LOWLATENCY) if args.lowlatency else {}
    router = args.listen and args.role == "world"
    mode = "router" if router else "client"
    if args.peers and args.role == "agent":
        mode = "peer"
        overrides["listen/endpoints"] = ["tcp/127.0.0.1:0"]
    session = open_session(zenoh_config(mode=mode, endpoint=args.connect, overrides=overrides))
    try:
        if args.role == "echo":
            out = run_echo(session, args.handoff, stop)
        else:
            plan = BarePlan.load(args.plan)
            variant = Variant(direct=args.direct, express=args.express, block=plan.lockstep,
                              stagger=args.stagger, world_poses=args.world_poses)
            net, keys = Net(session, variant), Keys(args.run_id)
            if args.role == "world":
                out = run_world(plan, net, keys, args.replay, stop)
            else:
                out = run_agent(plan, net, keys, args.id, stop)
    finally:
        session.close()
    print("RESULT " + encode(out | {"role": args.role, "pid": os.getpid()}).decode(), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
