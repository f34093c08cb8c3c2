"""Bare-Zenoh baseline of the runtime's message pattern, with no control work.

Started by :mod:`bench.harness` as real OS processes, each a Zenoh client of a router
session the benchmark opens (or, ``--listen``, of the bare world's), as ``swarm up`` does::

    python -m bench.bare world PLAN --connect EP --run-id R [--replay poses.json]
    python -m bench.bare agent PLAN --connect EP --run-id R --id I
    python -m bench.bare echo - --connect EP --run-id - --handoff indirect

``PLAN`` is the run's :class:`BarePlan` (JSON, derived from the validated config by the
harness); ``echo`` is :mod:`bench.micro`'s round-trip probe of one thread hand-over.

The pattern per tick k is the runtime's, on its keys: the world puts the clock and every
state, in lockstep waits for every command; each agent moves its cell subscriptions, puts its
pose, in lockstep waits for exactly the peers the runtime waits for (``must_wait``), then
puts its command (realtime: decimated to ``control_rate``). ``--replay`` publishes a
recorded run's poses, so the agents cross the same cells. Callbacks store under one
condition; the main thread waits and publishes.

It is the yardstick the runtime's cost is measured against, so nothing that costs per
message or per tick in the runtime runs here: no ``Role``, no ``Link`` on the tick path (its
variants need Zenoh options ``Link`` lacks), no pydantic, no numpy, no law, no events, no
recorder; payloads are plain dicts of the messages' fields, decoded unchecked. It shares only
what fixes the pattern: the keys, the cells, the codec, the session settings, the token wait
and the role command line (``bus.cmdline``, ``bus.process``). None of them loads pydantic or
numpy (a test checks it).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import queue
import signal
import sys
import threading
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import zenoh

from bus.barrier import TickBarrier
from bus.cmdline import RoleArgs
from bus.link import Link
from bus.priority import realtime_priority
from bus.process import die_with_parent, stop_on_signals
from bus.session import open_session, zenoh_config
from swarm.wire.cells import CellTracker, cell_of, must_wait
from swarm.wire.codec import decode_any, encode
from swarm.wire.keys import Keys

__all__ = ["ECHO_ALIVE", "ECHO_BACK", "ECHO_PING", "HANDOFFS", "LOWLATENCY", "BarePlan", "main"]

Json = dict[str, Any]
OnSample = Callable[[zenoh.Sample], None]
LOWLATENCY: dict[str, Any] = {"transport/unicast/lowlatency": True,
                              "transport/unicast/qos/enabled": False}
"""Zenoh's low-latency unicast transport (needs QoS off): for ``swarm up`` a config's
``[zenoh]`` table, here ``--lowlatency``; every session of a run must agree."""
ECHO_PING, ECHO_BACK, ECHO_ALIVE = "bench/echo/ping", "bench/echo/back", "bench/echo/alive"
HANDOFFS = ("indirect", "direct", "channel", "callback")
"""How the echo hands a received message to the code that answers (:func:`run_echo`)."""


@dataclass(frozen=True)
class BarePlan:
    """What a bare process knows of its run, read with the standard library alone."""

    ids: list[int]
    starts: dict[int, tuple[float, float, float]]
    dt: float
    steps: int
    lockstep: bool
    R_s: float
    v_max: float  # the largest linear speed the wheel limit allows (cfg.robot.max_speed)
    cell_size: float  # swarm.wire.cells.cell_size(R_s, v_max, dt)
    deadline: float
    time_scale: float
    control_rate: float
    peer_timeout: float

    def dump(self, path: Path) -> Path:
        """Write the plan as JSON to ``path`` (what the bare processes load); ``path``."""
        path.write_text(json.dumps(asdict(self)))
        return path

    @classmethod
    def load(cls, path: str | Path) -> BarePlan:
        """The plan :meth:`dump` wrote."""
        raw = json.loads(Path(path).read_text())
        starts = {int(i): (float(s[0]), float(s[1]), float(s[2]))
                  for i, s in raw.pop("starts").items()}
        return cls(starts=starts, **raw)


class Net:
    """The session with the variant's publishing and callback options applied."""

    def __init__(self, session: zenoh.Session, args: argparse.Namespace, block: bool) -> None:
        self.session, self.args = session, args
        self._kw: Json = {"express": True} if args.express else {}
        if block:  # tick-path publishers block rather than drop in lockstep, as the roles'
            self._kw["congestion_control"] = zenoh.CongestionControl.BLOCK

    def publisher(self, key: str) -> zenoh.Publisher:
        """A publisher on ``key`` with this variant's options."""
        return self.session.declare_publisher(key, **self._kw)

    def put(self, key: str, payload: bytes) -> None:
        """One put on ``key`` with this variant's options (no declared publisher)."""
        self.session.put(key, payload, **self._kw)

    def subscribe(self, key: str, fn: OnSample) -> zenoh.Subscriber[None]:
        """A subscriber on ``key``; ``--direct``: its callback on Zenoh's own thread."""
        if self.args.direct:
            return self.session.declare_subscriber(key, zenoh.handlers.Callback(
                fn, indirect=False))
        return self.session.declare_subscriber(key, fn)

    def token(self, key: str) -> zenoh.LivelinessToken:
        """A liveliness token on ``key``."""
        return self.session.liveliness().declare_token(key)


def run_world(plan: BarePlan, net: Net, keys: Keys, stop: threading.Event) -> Json:
    """The bare world's loop: clock and states each tick, in lockstep waiting for every command;
    its figures."""
    ids, replay = plan.ids, net.args.replay
    # JSON [[[x, y, theta] per robot in id order] per tick], read before tick 0
    poses = decode_any(Path(replay).read_bytes()) if replay else [[list(plan.starts[i])
                                                                    for i in ids]]
    clock_pub = net.publisher(keys.clock)
    state_pubs = {i: net.publisher(keys.state(i)) for i in ids}
    inbox: queue.SimpleQueue[tuple[int, int]] = queue.SimpleQueue()

    def on_cmd(sample: zenoh.Sample) -> None:
        m = decode_any(sample.payload.to_bytes())
        inbox.put((m["id"], m["tick"]))

    cmd_sub = net.subscribe(keys.cmd("*"), on_cmd)
    token = net.token(keys.alive("world", 0))  # start once every agent's token is up, as the
    agents = {keys.alive("agent", i) for i in ids}  # runtime's world does
    if not Link(net.session).await_tokens(keys.alive_all("agent"), agents.issubset,
                                          float("inf"), stop.is_set):
        return {"ticks": 0}
    live, dt, missed, k = list(ids), plan.dt, 0, 0
    world_poses, start = net.args.world_poses, time.monotonic()
    for k in range(plan.steps):
        if stop.is_set():
            break
        t = k * dt
        clock_pub.put(encode({"tick": k, "t": t, "live": live, "final": False}))
        batches: dict[tuple[int, int], list[Json]] = defaultdict(list)
        for (x, y, th), i in zip(poses[min(k, len(poses) - 1)], ids, strict=True):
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
            while not inbox.empty():
                inbox.get_nowait()
            if (wait := start + (k + 1) * dt / plan.time_scale - time.monotonic()) > 0:
                time.sleep(wait)
    clock_pub.put(encode({"tick": plan.steps, "t": plan.steps * dt, "live": live,
                          "final": True}))
    time.sleep(0.2)  # let the final clock leave before the session closes
    cmd_sub.undeclare()
    token.undeclare()
    return {"ticks": k + 1, "missed": missed, "wall": time.monotonic() - start}


class _Inbox(TickBarrier):
    def __init__(self, me: int) -> None:
        super().__init__()
        self.me = me
        self.state: Json | None = None
        self.peers: dict[int, Json] = {}
        self.received: dict[int, int] = {}

    def on_state(self, sample: zenoh.Sample) -> None:
        m = decode_any(sample.payload.to_bytes())
        with self.cond:
            self.state = m
            self.cond.notify()

    def on_pose(self, sample: zenoh.Sample) -> None:
        m = decode_any(sample.payload.to_bytes())
        with self.cond:
            for p in m.get("batch", (m,)):
                if (j := p["id"]) == self.me:
                    continue
                self.peers[j] = p
                self.received[j] = self.received.get(j, 0) + 1
                self.arrived(j, p["tick"])


def run_agent(plan: BarePlan, net: Net, keys: Keys, me: int, stop: threading.Event) -> Json:
    """Bare agent ``me``'s loop: on each state its pose under its cell, in lockstep the wait for
    the peers the runtime waits for, then its command; its figures."""
    ib = _Inbox(me)
    tracker = CellTracker(plan.cell_size, *plan.starts[me][:2])
    starts = {j: (s[0], s[1]) for j, s in plan.starts.items() if j != me}
    subs: dict[tuple[int, int], zenoh.Subscriber[None]] = {}

    def resubscribe(wanted: frozenset[tuple[int, int]]) -> None:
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
    last_t, tick, ticks, missed, resubs = -math.inf, -1, 0, 0, 0
    while not stop.is_set():
        with ib.cond:
            while not stop.is_set() and (ib.state is None or ib.state["tick"] <= tick):
                ib.cond.wait(0.2)
            if stop.is_set() or ib.state is None:
                break
            st = ib.state
        tick, t = st["tick"], st["t"]
        if not plan.lockstep:
            if net.args.stagger:  # agent i computes on ticks k with (k + i) % every == 0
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
        if not net.args.world_poses:  # else the world published pose(k) already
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
                ib.expect(tick, (j for j in need
                                 if j not in ib.peers or ib.peers[j]["tick"] < tick))
                if not ib.wait(plan.deadline, stop.is_set):
                    missed += 1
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


def run_echo(session: zenoh.Session, handoff: str, stop: threading.Event) -> Json:
    """Answer every ping on ``bench/echo/back``, by one thread hand-over pattern:

    indirect: zenoh-python's default callback (a Python thread per subscriber), which
              stores and wakes the main thread through a Condition, as the roles do;
    direct:   the same, with ``Callback(indirect=False)`` (runs on Zenoh's network thread);
    channel:  a FifoChannel handler, one thread blocks in ``recv()`` and answers;
    callback: the callback publishes the answer itself (no hand-over; DESIGN forbids it).
    """
    back, n = session.declare_publisher(ECHO_BACK), 0
    cond, box = threading.Condition(), list[bytes]()

    def on_ping(sample: zenoh.Sample) -> None:
        with cond:
            box.append(sample.payload.to_bytes())
            cond.notify()

    handler: Any = {"callback": lambda s: back.put(s.payload.to_bytes()),
                    "channel": zenoh.handlers.FifoChannel(256),
                    "direct": zenoh.handlers.Callback(on_ping, indirect=False)
                    }.get(handoff, on_ping)
    sub = session.declare_subscriber(ECHO_PING, handler)
    token = session.liveliness().declare_token(ECHO_ALIVE)
    if handoff == "channel":
        def loop() -> None:  # blocks in recv(): a daemon thread, so a signal still stops us
            while True:
                try:
                    back.put(sub.recv().payload.to_bytes())
                except zenoh.ZError:
                    return

        threading.Thread(target=loop, daemon=True).start()
    while handoff in ("indirect", "direct") and not stop.is_set():
        with cond:
            while not box and not stop.is_set():
                cond.wait(0.2)
            if stop.is_set():
                break
            b = box.pop()
        back.put(b)
        n += 1
    stop.wait()
    token.undeclare()
    sub.undeclare()
    return {"echoed": n}


def main(argv: list[str] | None = None) -> int:
    """``python -m bench.bare ROLE ...``: one bare process; prints its ``RESULT`` line."""
    ap = argparse.ArgumentParser(prog="python -m bench.bare",
                                 description=(__doc__ or "").split("\n", 1)[0])
    ap.add_argument("role", choices=["world", "agent", "echo"])
    RoleArgs.add_arguments(ap, first="plan", first_help="the run's BarePlan JSON (echo: -)",
                           death_signal=signal.SIGTERM)
    ap.add_argument("--replay", help="world: publish these poses (JSON, ticks x robots x 3)")
    ap.add_argument("--handoff", default="indirect", choices=HANDOFFS, help="echo only")
    ap.add_argument("--priority", type=int, default=0, metavar="P",
                    help="variant: SCHED_FIFO at P, as the runtime's realtime tick path")
    variants = {  # each a suggested change, to measure what it would buy
        "--direct": "callbacks on Zenoh's network thread (indirect=False)",
        "--lowlatency": "Zenoh's lowlatency transport (the router must match)",
        "--express": "publishers with express=True",
        "--stagger": "realtime: the agents compute on different world ticks",
        "--listen": "world: be the router, on the --connect endpoint (one hop shorter)",
        "--peers": "agent: a Zenoh peer on loopback, so poses go agent to agent, one hop"}
    for flag, what in variants.items():
        ap.add_argument(flag, action="store_true", help="variant: " + what)
    ap.add_argument("--world-poses", action="store_const", const="each", default="",
                    help="variant: the world publishes the pose keys, agents do not")
    ap.add_argument("--world-batches", dest="world_poses", action="store_const",
                    const="batch", help="variant: as --world-poses, one message per cell")
    args = ap.parse_args(argv)
    if (note := realtime_priority(args.priority)) is not None:
        print(f"note: {note}", file=sys.stderr, flush=True)
    die_with_parent(os.getppid() if args.parent_pid is None else args.parent_pid,
                    args.death_signal)
    stop = stop_on_signals(threading.Event())
    overrides = dict(LOWLATENCY) if args.lowlatency else {}
    mode = "router" if args.listen and args.role == "world" else "client"
    if args.peers and args.role == "agent":
        mode = "peer"
        overrides["listen/endpoints"] = ["tcp/127.0.0.1:0"]
    session = open_session(zenoh_config(mode=mode, endpoint=args.connect, overrides=overrides))
    if mode == "router":
        print(f"bare world: router on {args.connect}", flush=True)
    try:
        if args.role == "echo":
            out = run_echo(session, args.handoff, stop)
        else:
            plan, keys = BarePlan.load(args.plan), Keys(args.run_id)
            net = Net(session, args, block=plan.lockstep)
            out = (run_world(plan, net, keys, stop) if args.role == "world"
                   else run_agent(plan, net, keys, args.id, stop))
    finally:
        session.close()
    print("RESULT " + encode(out | {"role": args.role, "pid": os.getpid()}).decode(), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
