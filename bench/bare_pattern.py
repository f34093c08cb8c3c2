"""Bare-Zenoh baseline of the runtime's message pattern, with no control work.

Run by ``bench/bench_runtime.py`` as real OS processes, each a Zenoh *client* of a router
session the benchmark opens (loopback, multicast scouting off), exactly as ``swarm up`` does:

    python bench/bare_pattern.py world CONFIG --connect EP --run-id R [--replay poses.json]
    python bench/bare_pattern.py agent CONFIG --connect EP --run-id R --id I
    python bench/bare_pattern.py echo - --connect EP --run-id - --handoff indirect

(``echo`` is the benchmark's round-trip probe of one thread hand-over pattern.)

Variants that measure what a suggested change would buy (see ``main``): ``--direct``,
``--world-poses``, ``--world-batches``, ``--lowlatency``, ``--express`` (both roles),
``--stagger`` (realtime agents) and ``--listen`` (world).

The pattern per tick k, on the same keys as the runtime (``swarm/<run>/...``):

- world: ``world/clock`` (k), then ``robot/<i>/state`` (k) to every robot; in lockstep it
  waits for every ``robot/<i>/cmd`` (k) and goes on to k+1; in realtime it paces ticks at
  ``dt / time_scale`` wall seconds and drains whatever commands arrived.
- agent i: on state(k), moves its cell subscriptions (the runtime's ``CellTracker``: the 3×3
  blocks of this and last tick's cell), publishes ``pose/<cx>/<cy>/<i>`` (k), waits
  (lockstep) for pose(k) of exactly the peers the runtime waits for (``agents.cells.must_wait``
  on the peers' pose(k-1), start poses at k = 0), then publishes ``robot/<i>/cmd`` (k).
  In realtime it decimates to ``control_rate`` and answers at once with the latest peers.

What is *not* here: pydantic (payloads are stdlib JSON with the same fields, so sizes
match), numpy, the control law, events, status messages, the recorder. The world does not
integrate: with ``--replay`` it publishes the poses of a recorded runtime trajectory (JSON,
converted by the benchmark from the run's ``trajectory.npz``), so the
agents cross the same cells and wait for the same peers as in that run; without it the
robots stay at their start poses.

Threads are as in the runtime: Zenoh callbacks decode and store under one condition; the
main thread waits, publishes. ``swarm.keys`` and ``agents.cells`` are loaded without running
``swarm/__init__`` (which would import pydantic and numpy through ``swarm.config``), so the
baseline's memory is that of Python + zenoh + this file.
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
import tomllib
import types
from collections import defaultdict
from pathlib import Path

import zenoh

_ROOT = Path(__file__).resolve().parent.parent


def _load_without_package_init() -> tuple[types.ModuleType, types.ModuleType, types.ModuleType]:
    """``swarm.keys``, ``agents.cells`` and ``swarm.session`` without executing their
    packages' ``__init__`` (which would bring pydantic and numpy into the baseline)."""
    for pkg in ("swarm", "agents"):
        if pkg not in sys.modules:
            stub = types.ModuleType(pkg)
            stub.__path__ = [str(_ROOT / pkg)]  # type: ignore[attr-defined]
            sys.modules[pkg] = stub
    import agents.cells as cells
    import bus.session as session
    import swarm.keys as keys

    return keys, cells, session


KEYS, CELLS, SESSION = _load_without_package_init()


class _Cfg:
    """The few config fields the pattern needs, read with tomllib (no pydantic)."""

    def __init__(self, path: str) -> None:
        with open(path, "rb") as f:
            raw = tomllib.load(f)
        run = raw["run"]
        self.dt = float(run["dt"])
        self.steps = round(float(run["duration"]) / self.dt)
        self.mode = run.get("mode", "lockstep")
        self.R_s = float(raw["potential"]["R_s"])
        robot = raw["robot"]
        self.v_max = float(robot["wheel_radius"]) * float(robot["max_wheel_speed"])
        self.starts = {int(r["id"]): tuple(float(v) for v in r["start"]) for r in raw["robots"]}
        self.ids = sorted(self.starts)
        rt = raw.get("realtime", {})
        self.time_scale = float(rt.get("time_scale", 1.0))
        self.control_rate = float(rt.get("control_rate", 50.0))
        self.peer_timeout = float(rt.get("peer_timeout", 0.5))
        self.deadline = float(raw.get("lockstep", {}).get("deadline", 2.0))


LOWLATENCY = {"transport/unicast/lowlatency": True, "transport/unicast/qos/enabled": False}
"""--lowlatency: Zenoh's low-latency unicast transport (no batching queues; needs QoS off),
on every session of the run, as a config's ``[zenoh]`` table would set it for ``swarm up``."""


def _session(endpoint: str, router: bool = False, lowlatency: bool = False) -> zenoh.Session:
    """A client of ``endpoint``; or (``--listen``) a router listening on it."""
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps("router" if router else "client"))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5(f"{'listen' if router else 'connect'}/endpoints", json.dumps([endpoint]))
    if lowlatency:
        for k, v in LOWLATENCY.items():
            conf.insert_json5(k, json.dumps(v))
    return zenoh.open(conf)


EXPRESS = False
"""--express: publishers declared with ``express=True`` (Zenoh sends without batching)."""


BLOCK = False
"""Lockstep: tick-path publishers block rather than drop, as the runtime's ``Role.publisher``."""


def _pub(session: zenoh.Session, key: str) -> zenoh.Publisher:
    kw: dict = {"express": True} if EXPRESS else {}
    if BLOCK:
        kw["congestion_control"] = zenoh.CongestionControl.BLOCK
    return session.declare_publisher(key, **kw)


def _put(session: zenoh.Session, key: str, payload: bytes) -> None:
    kw: dict = {"express": True} if EXPRESS else {}
    if BLOCK:
        kw["congestion_control"] = zenoh.CongestionControl.BLOCK
    session.put(key, payload, **kw)


def _die_with_parent() -> None:
    """SIGTERM when the benchmark that started this process dies (Linux), as roles do."""
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


def _stop_event() -> threading.Event:
    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return stop


def _dumps(obj: dict) -> bytes:
    return json.dumps(obj, separators=(",", ":")).encode()


DIRECT = False
"""--direct: run callbacks on Zenoh's network thread (``Callback(indirect=False)``) instead
of zenoh-python's default, a Python thread per subscriber fed through a channel."""


STAGGER = False
"""--stagger (realtime): spread the agents' control ticks over the control period instead
of every agent computing on the same world tick."""


def _handler(fn):
    return zenoh.handlers.Callback(fn, indirect=False) if DIRECT else fn


# ----------------------------------------------------------------------------- world


def run_world(cfg: _Cfg, session: zenoh.Session, keys: object, replay: str | None,
              stop: threading.Event, world_poses: str = "") -> dict:
    ids = cfg.ids
    if replay:  # JSON [[[x, y, theta] per robot in id order] per tick], read before tick 0
        with open(replay) as f:
            poses = json.load(f)
    else:
        poses = [[list(cfg.starts[i]) for i in ids]]
    clock_pub = _pub(session, keys.clock)
    state_pubs = {i: _pub(session, keys.state(i)) for i in ids}
    size = KEYS.cell_size(cfg.R_s, cfg.v_max, cfg.dt)
    inbox: queue.SimpleQueue[tuple[int, int]] = queue.SimpleQueue()

    def on_cmd(sample: zenoh.Sample) -> None:
        m = json.loads(sample.payload.to_bytes())
        inbox.put((m["id"], m["tick"]))

    cmd_sub = session.declare_subscriber(keys.cmd("*"), _handler(on_cmd))

    # Start when every agent's liveliness token is there (as the runtime world does).
    token = session.liveliness().declare_token(keys.alive("world", 0))
    agents = {keys.alive("agent", i) for i in ids}
    if not SESSION.await_tokens(session, keys.alive_all("agent"), agents, float("inf"),
                                stop.is_set):
        return {"ticks": 0}

    live = list(ids)
    dt, missed = cfg.dt, 0
    wall_dt = dt / cfg.time_scale
    start = time.monotonic()
    k = 0
    for k in range(cfg.steps):
        if stop.is_set():
            break
        t = k * dt
        clock_pub.put(_dumps({"tick": k, "t": t, "live": live, "final": False}))
        row = poses[min(k, len(poses) - 1)]
        batches: dict[tuple[int, int], list[dict]] = defaultdict(list)
        for n, i in enumerate(ids):
            x, y, th = row[n]
            msg = {"id": i, "tick": k, "t": t, "x": x, "y": y, "theta": th}
            payload = _dumps(msg)
            if world_poses == "each":  # variant: the world publishes every pose, per robot
                _put(session, keys.pose(KEYS.cell_of(x, y, size), i), payload)
            elif world_poses == "batch":  # variant: one message per occupied cell
                batches[KEYS.cell_of(x, y, size)].append(msg)
            state_pubs[i].put(payload)
        for cell, msgs in sorted(batches.items()):
            _put(session, keys.pose(cell, "batch"), _dumps({"batch": msgs}))
        if cfg.mode == "lockstep":
            got: set[int] = set()
            until = time.monotonic() + cfg.deadline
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
    t = cfg.steps * dt
    clock_pub.put(_dumps({"tick": cfg.steps, "t": t, "live": live, "final": True}))
    time.sleep(0.2)  # let the final clock leave before the session closes
    cmd_sub.undeclare()
    token.undeclare()
    return {"ticks": k + 1, "missed": missed, "wall": time.monotonic() - start}


# ----------------------------------------------------------------------------- agent


class _Inbox:
    def __init__(self, me: int) -> None:
        self.me = me
        self.cond = threading.Condition()
        self.state: dict | None = None
        self.peers: dict[int, dict] = {}
        self.received: dict[int, int] = {}
        self.await_tick = -1
        self.awaiting: set[int] = set()

    def on_state(self, sample: zenoh.Sample) -> None:
        m = json.loads(sample.payload.to_bytes())
        with self.cond:
            self.state = m
            self.cond.notify()

    def on_pose(self, sample: zenoh.Sample) -> None:
        m = json.loads(sample.payload.to_bytes())
        msgs = m.get("batch", (m,))
        with self.cond:
            for m in msgs:
                j = m["id"]
                if j == self.me:
                    continue
                self.peers[j] = m
                self.received[j] = self.received.get(j, 0) + 1
                if m["tick"] >= self.await_tick and j in self.awaiting:
                    self.awaiting.discard(j)
                    if not self.awaiting:
                        self.cond.notify()


def run_agent(cfg: _Cfg, session: zenoh.Session, keys: object, me: int,
              stop: threading.Event, world_poses: str = "") -> dict:
    ib = _Inbox(me)
    size = KEYS.cell_size(cfg.R_s, cfg.v_max, cfg.dt)
    x0, y0 = cfg.starts[me][:2]
    tracker = CELLS.CellTracker(size, x0, y0)
    starts = {j: s[:2] for j, s in cfg.starts.items() if j != me}
    subs: dict = {}

    def resubscribe(wanted: set) -> None:
        for cell in sorted(wanted - subs.keys()):
            subs[cell] = session.declare_subscriber(keys.pose_cell(cell), _handler(ib.on_pose))
        for cell in sorted(subs.keys() - wanted):
            subs.pop(cell).undeclare()

    resubscribe(tracker.wanted())
    state_sub = session.declare_subscriber(keys.state(me), _handler(ib.on_state))
    cmd_pub = _pub(session, keys.cmd(me))
    pose_cell, pose_pub = None, None
    token = session.liveliness().declare_token(keys.alive("agent", me))
    lockstep = cfg.mode == "lockstep"
    period = 1.0 / cfg.control_rate
    last_t = -math.inf
    tick, ticks, missed, resubs = -1, 0, 0, 0
    while not stop.is_set():
        with ib.cond:
            while not stop.is_set() and (ib.state is None or ib.state["tick"] <= tick):
                ib.cond.wait(0.2)
            if stop.is_set():
                break
            st = ib.state
        tick, t = st["tick"], st["t"]
        if not lockstep:
            if STAGGER:  # variant: agent i computes on ticks k with (k + i) % every == 0
                every = max(1, round(period / cfg.dt))
                if (tick + me) % every:
                    continue
            elif t - last_t < period - cfg.dt / 2:
                continue
            last_t = t
        ticks += 1
        x, y = st["x"], st["y"]
        before = set(subs)
        resubscribe(tracker.move(x, y))
        resubs += set(subs) != before
        if world_poses:
            pass  # the world published pose(k) under our cell already
        else:
            if tracker.cell != pose_cell:
                if pose_pub is not None:
                    pose_pub.undeclare()
                pose_cell = tracker.cell
                pose_pub = _pub(session, keys.pose(pose_cell, me))
            pose_pub.put(_dumps({"id": me, "tick": tick, "t": t, "x": x, "y": y,
                                 "theta": st["theta"]}))
        with ib.cond:
            if lockstep:
                if tick == 0:
                    known = starts
                else:
                    known = {j: (p["x"], p["y"]) for j, p in ib.peers.items()
                             if p["tick"] >= tick - 1}
                need = CELLS.must_wait(x, y, known, cfg.R_s, cfg.v_max, cfg.dt)
                ib.await_tick = tick
                ib.awaiting = {j for j in need if j not in ib.peers or ib.peers[j]["tick"] < tick}
                until = time.monotonic() + cfg.deadline
                while ib.awaiting and not stop.is_set():
                    left = until - time.monotonic()
                    if left <= 0:
                        missed += 1
                        break
                    ib.cond.wait(min(left, 0.2))
                nbrs = sorted(j for j, p in ib.peers.items() if p["tick"] == tick)
            else:
                nbrs = sorted(j for j, p in ib.peers.items() if t - p["t"] <= cfg.peer_timeout)
        cmd_pub.put(_dumps({"id": me, "tick": tick, "t": t, "w_left": 0.0, "w_right": 0.0,
                            "u": 0.0, "omega": 0.0, "theta_d": 0.0, "neighbours": nbrs,
                            "collision": False}))
    with ib.cond:
        received = dict(ib.received)
    token.undeclare()
    state_sub.undeclare()
    return {"id": me, "ticks": ticks, "last_tick": tick, "received": received,
            "missed": missed, "resubscriptions": resubs}


# ----------------------------------------------------------------------------- echo


def run_echo(session: zenoh.Session, handoff: str, stop: threading.Event) -> dict:
    """Answer every ``bench/echo/ping`` on ``bench/echo/back``: one thread hand-over pattern.

    indirect: zenoh-python's default callback (a Python thread per subscriber), which
              stores and wakes the main thread through a Condition, as the roles do;
    direct:   the same, with ``Callback(indirect=False)`` (runs on Zenoh's network thread);
    channel:  a FifoChannel handler, one thread blocks in ``recv()`` and answers (no Condition);
    callback: the callback publishes the answer itself (no hand-over; DESIGN forbids it).
    """
    back = session.declare_publisher("bench/echo/back")
    n = 0
    if handoff == "callback":
        def on_ping(sample: zenoh.Sample) -> None:
            back.put(sample.payload.to_bytes())
        sub = session.declare_subscriber("bench/echo/ping", on_ping)
        token = session.liveliness().declare_token("bench/echo/alive")
        stop.wait()
    elif handoff == "channel":
        sub = session.declare_subscriber("bench/echo/ping", zenoh.handlers.FifoChannel(256))
        token = session.liveliness().declare_token("bench/echo/alive")

        def loop() -> None:  # blocks in recv(); a daemon thread, so a signal can still stop us
            while True:
                try:
                    sample = sub.recv()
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

        handler = zenoh.handlers.Callback(on_ping, indirect=False) if handoff == "direct" \
            else on_ping
        sub = session.declare_subscriber("bench/echo/ping", handler)
        token = session.liveliness().declare_token("bench/echo/alive")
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
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("role", choices=["world", "agent", "echo"])
    ap.add_argument("config", help="the run's config (echo: ignored, pass -)")
    ap.add_argument("--connect", required=True)
    ap.add_argument("--run-id", required=True)
    ap.add_argument("--id", type=int, default=0)
    ap.add_argument("--replay", help="world: publish these poses (JSON, ticks x robots x 3)")
    ap.add_argument("--direct", action="store_true",
                    help="variant: callbacks on Zenoh's network thread (indirect=False)")
    ap.add_argument("--world-poses", action="store_const", const="each", default="",
                    help="variant: the world publishes the pose keys, agents do not "
                         "(two router traversals per lockstep tick instead of three)")
    ap.add_argument("--world-batches", dest="world_poses", action="store_const",
                    const="batch", help="variant: as --world-poses, but one message per "
                                        "occupied cell (key pose/<cx>/<cy>/batch)")
    ap.add_argument("--handoff", default="indirect",
                    choices=["indirect", "direct", "channel", "callback"], help="echo only")
    ap.add_argument("--lowlatency", action="store_true",
                    help="variant: Zenoh's lowlatency transport (the router must match)")
    ap.add_argument("--express", action="store_true",
                    help="variant: publishers with express=True")
    ap.add_argument("--stagger", action="store_true",
                    help="variant (realtime): agents compute on different world ticks")
    ap.add_argument("--listen", action="store_true",
                    help="world: be the router, listening on the --connect endpoint "
                         "(variant: every message one TCP hop shorter to/from the world)")
    args = ap.parse_args(argv)
    global DIRECT, STAGGER, EXPRESS
    DIRECT, STAGGER, EXPRESS = args.direct, args.stagger, args.express
    _die_with_parent()
    stop = _stop_event()
    if args.role == "echo":
        session = _session(args.connect, lowlatency=args.lowlatency)
        try:
            out = run_echo(session, args.handoff, stop)
        finally:
            session.close()
        print("RESULT " + json.dumps(out | {"role": "echo", "pid": os.getpid()}), flush=True)
        return 0
    cfg = _Cfg(args.config)
    global BLOCK
    BLOCK = cfg.mode == "lockstep"
    keys = KEYS.Keys(args.run_id)
    session = _session(args.connect, router=args.listen and args.role == "world",
                       lowlatency=args.lowlatency)
    try:
        if args.role == "world":
            out = run_world(cfg, session, keys, args.replay, stop, args.world_poses)
        else:
            out = run_agent(cfg, session, keys, args.id, stop, args.world_poses)
    finally:
        session.close()
    out["role"], out["pid"] = args.role, os.getpid()
    print("RESULT " + json.dumps(out), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
