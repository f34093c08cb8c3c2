"""Runtime benchmark: real ``swarm up`` runs, each beside a bare-Zenoh baseline of the same run.

    /work/venv/bin/python bench/bench_runtime.py [--quick] [--only SECTIONS] [--no-profile]

Sections (``--only micro,lockstep,realtime,density,profile``; memory and CPU are sampled
during the runs):

1. **lockstep** — ticks/s for N = 3, 12, 50 robot processes (``swarm gen`` configs at the
   project's density, ``--spacing`` 200 cm as in ``configs/swarm50.toml``). Timed by the
   ``swarm/<run>/world/clock`` messages an observer (a Zenoh client session this script
   opens on the launcher's router) hears, using the HLC stamp the router puts on every
   sample it routes (so the observer's own scheduling does not enter); steady-state rate
   over ticks [5 %, end), median / p99 tick interval; median of ``repeats`` interleaved
   runs. Also the wall rate from the "all N roles live" line to the final clock. Baseline:
   ``bench/bare_pattern.py`` (world and agent roles as OS processes, clients of a router
   session this script opens; same keys, the runtime's CellTracker / must_wait, replaying
   the runtime run's trajectory so the same peers are heard; no control law, no pydantic).
   CPU ms per tick per role (and per thread group: python main, python callback threads,
   zenoh rx / tx / ...) from /proc between 15 % and 85 % of the run; the load of *other*
   processes on the machine in that window is reported too (others share these 2 cores).
   Variants of the baseline measure what a suggested change buys (VARIANTS), and one
   variant of the runtime itself: Zenoh's lowlatency transport via the config's [zenoh].
2. **realtime** — N = 12, ``mode = "realtime"``, ``control_rate = 50``: the observer hears
   ``robot/*/state`` and ``robot/*/cmd`` and pairs state(i, k) with cmd(i, k)
   (``WheelCommand.tick`` is the tick of the state it answers); latency = router stamp of
   the cmd - router stamp of the state. Bias: leaves out the world -> router hop and the
   router -> world delivery (two loopback hops); the same pairs timed at the observer's
   callbacks are reported too.
3. **density** — N = 3, 12, 25, 50 at a constant ``--density-spacing`` (400 cm, so that at
   N = 50 the swarm is wider than one 3×3 block of cells): pose messages received per
   agent per tick (``AgentStatus.received`` summed over peers, / ticks) against the mean
   neighbour count (peers within R_s, from the run's trajectory), the mean number of peers
   in the agent's 3×3 block of cells, and N - 1.
4. **memory** — psutil RSS / USS / PSS of every child of the launcher by role, sampled
   mid-run, beside the bare processes; and a fresh interpreter's RSS after each import set.
5. **profile** — an N = 3 lockstep run with ``py-spy record --nonblocking --gil`` on the
   world, agent 1 and the launcher at once, then stopped; the same for the baseline. Plus
   a "tick anatomy" run whose observer also hears state, pose and cmd (router stamps).
0. **micro** — per-call costs (pydantic vs json, the control law, the world step, a put, a
   router -> process -> router round trip per hand-over pattern, a Condition ping-pong).

Writes ``bench/results/runtime.json`` (and the py-spy raw profiles beside it). The machine
has 2 cores: every run is bounded (a few seconds of sim time at dt = 0.01; the profiled run
is stopped after its recording) and every process started here is stopped by its pid.
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import json
import math
import os
import re
import secrets
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import threading
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np
import psutil
import zenoh

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"
PY = sys.executable
SWARM = str(Path(PY).with_name("swarm"))
PYSPY = shutil.which("py-spy", path=str(Path(PY).parent)) or shutil.which("py-spy")
BARE = str(HERE / "bare_pattern.py")

sys.path.insert(0, str(ROOT))
from swarm.session import zenoh_config  # noqa: E402

from swarm.generate import generate_config  # noqa: E402
from swarm.keys import Keys, cell_size  # noqa: E402

# ----------------------------------------------------------------------------- helpers


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


LOWLATENCY = {"transport/unicast/lowlatency": True, "transport/unicast/qos/enabled": False}
"""Zenoh's low-latency unicast transport: a pure config change (a config's ``[zenoh]`` table
reaches the launcher's router and every role), measured as a variant."""


_NS_BASE = int(time.time()) * 10**9  # Zenoh's NTP64 counts from the UNIX epoch


def ntp_s(ns: int) -> float:
    """A router stamp (NTP64 as integer ns since the epoch) as s since this script started."""
    return (ns - _NS_BASE) / 1e9


def pct(values: list[float] | np.ndarray, q: float) -> float | None:
    a = np.asarray(values, dtype=float)
    return float(np.percentile(a, q)) if a.size else None


def write_config(path: Path, n: int, *, spacing: float, duration: float, seed: int,
                 realtime: dict[str, float] | None = None,
                 zenoh_table: dict[str, Any] | None = None) -> Path:
    text = generate_config(n, seed=seed, spacing=spacing, groups=1, gap=0.0,
                           duration=duration, leader=False,
                           argv=f"{n} --seed {seed} --spacing {spacing:g} "
                                f"--duration {duration:g} (bench_runtime)")
    if realtime is not None:
        text = text.replace('mode = "lockstep"', 'mode = "realtime"')
        text += "\n[realtime]\n" + "".join(f"{k} = {v}\n" for k, v in realtime.items())
    if zenoh_table:
        text += "\n[zenoh]\n" + "".join(f"{json.dumps(k)} = {json.dumps(v)}\n"
                                         for k, v in zenoh_table.items())
    path.write_text(text)
    return path


def role_of(proc: psutil.Process) -> str:
    try:
        cmd = proc.cmdline()
    except psutil.Error:
        return "?"
    for r in ("agent", "world", "leader", "recorder"):
        if r in cmd:
            return r
    return "other"


def sample_memory(pids: dict[int, str]) -> list[dict[str, Any]]:
    out = []
    for pid, role in pids.items():
        try:
            p = psutil.Process(pid)
            m = p.memory_full_info()
            out.append({"pid": pid, "role": role, "rss_mb": m.rss / 2**20,
                        "uss_mb": m.uss / 2**20, "pss_mb": m.pss / 2**20,
                        "threads": p.num_threads()})
        except psutil.Error:
            pass
    return out


def memory_by_role(samples: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    by: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for s in samples:
        by[s["role"]].append(s)
    return {role: {"n": len(v),
                   "rss_mb_mean": statistics.fmean(s["rss_mb"] for s in v),
                   "rss_mb_max": max(s["rss_mb"] for s in v),
                   "uss_mb_mean": statistics.fmean(s["uss_mb"] for s in v),
                   "uss_mb_max": max(s["uss_mb"] for s in v),
                   "pss_mb_mean": statistics.fmean(s["pss_mb"] for s in v),
                   "threads": max(s["threads"] for s in v)}
            for role, v in sorted(by.items())}


class Observer:
    """A Zenoh client session whose callbacks only timestamp and store raw payloads."""

    def __init__(self, endpoint: str, keys: Keys, topics: set[str],
                 extra: dict[str, Any] | None = None) -> None:
        self.session = zenoh.open(zenoh_config(mode="client", endpoint=endpoint, overrides=extra))
        # (arrival perf_counter s, key, payload, router HLC timestamp in ns, or None)
        self.buf: dict[str, list[tuple[float, str, bytes, int | None]]] = {t: [] for t in topics}
        self.last_tick = -1
        self.final = threading.Event()
        exprs = {"clock": keys.clock, "state": keys.state("*"), "cmd": keys.cmd("*"),
                 "pose": keys.all_poses, "status": f"{keys.root}/status/agent/*"}
        self._subs = []
        for t in topics:
            self._subs.append(self.session.declare_subscriber(exprs[t], self._store(t)))

    def _store(self, topic: str):
        buf = self.buf[topic]
        clock = topic == "clock"
        now = time.perf_counter

        def cb(sample: zenoh.Sample) -> None:
            t = now()
            b = sample.payload.to_bytes()
            ts = sample.timestamp
            buf.append((t, str(sample.key_expr), b,
                        None if ts is None else ts.get_time_as_ntp64().as_nanos()))
            if clock:  # the one parse done in a callback: a ~40-byte message per tick
                m = json.loads(b)
                self.last_tick = max(self.last_tick, m["tick"])
                if m.get("final"):
                    self.final.set()
        return cb

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()
        self.session.close()

    def parsed(self, topic: str, stamp: str = "arrival") -> list[tuple[float, str, dict[str, Any]]]:
        """(time, key, message); time = observer arrival, or the router's HLC stamp ("router").

        Zenoh routers timestamp every sample they route that has none (the default
        ``timestamping/enabled`` for routers), so "router" is when the run's router took the
        message in: free of the observer's own scheduling delays. Both clocks are in s.
        """
        if stamp == "router":
            return [(ntp_s(ts), k, json.loads(b)) for _, k, b, ts in self.buf[topic]
                    if ts is not None]
        return [(t, k, json.loads(b)) for t, k, b, _ in self.buf[topic]]

    def has_router_stamps(self, topic: str) -> bool:
        return bool(self.buf[topic]) and all(x[3] is not None for x in self.buf[topic])


def clock_stats(obs: Observer, steps: int, warm: float = 0.05) -> dict[str, Any]:
    """Tick rate from the clock messages, timed by the router's stamps when present."""
    out = _clock_stats(obs, steps, warm, "arrival")
    if obs.has_router_stamps("clock"):
        r = _clock_stats(obs, steps, warm, "router")
        out = r | {"stamp": "router", "ticks_per_s_observer_arrival": out.get("ticks_per_s"),
                   "final_clock_t": out.get("final_clock_t")}
    else:
        out["stamp"] = "observer arrival"
    return out


def _clock_stats(obs: Observer, steps: int, warm: float, stamp: str) -> dict[str, Any]:
    ticks: dict[int, float] = {}
    final_t = None
    for t, _, m in obs.parsed("clock", stamp):
        if m.get("final"):
            final_t = t
            continue
        ticks.setdefault(m["tick"], t)
    if len(ticks) < 3:
        return {"ticks_seen": len(ticks)}
    ks = sorted(ticks)
    k0 = next((k for k in ks if k >= max(1, int(warm * steps))), ks[0])
    window = [k for k in ks if k >= k0]
    t0, t1 = ticks[window[0]], ticks[window[-1]]
    gaps = [(ticks[b] - ticks[a]) / (b - a) for a, b in itertools.pairwise(window)]
    return {
        "ticks_seen": len(ticks), "first_tick": ks[0], "last_tick": ks[-1],
        "window": [window[0], window[-1]],
        "ticks_per_s": (window[-1] - window[0]) / (t1 - t0) if t1 > t0 else None,
        "tick_ms_p50": 1e3 * pct(gaps, 50), "tick_ms_p99": 1e3 * pct(gaps, 99),
        "tick_ms_max": 1e3 * max(gaps),
        "first_clock_t": ticks[ks[0]], "final_clock_t": final_t,
    }


def _reader(stream, lines: list[tuple[float, str]], endpoint_box: list[str],
            got: threading.Event) -> None:
    for raw in iter(stream.readline, b""):
        line = raw.decode(errors="replace").rstrip()
        lines.append((time.perf_counter(), line))
        m = re.search(r" on (tcp/[0-9.]+:\d+)", line)
        if m and not endpoint_box:
            endpoint_box.append(m.group(1))
            got.set()
    got.set()


def _stop_pids(procs: list[subprocess.Popen], sig_steps=((signal.SIGINT, 5.0),
               (signal.SIGTERM, 3.0), (signal.SIGKILL, 2.0))) -> None:
    """Stop the given processes (only those), by pid, escalating."""
    for sig, timeout in sig_steps:
        todo = [p for p in procs if p.poll() is None]
        if not todo:
            return
        for p in todo:
            with contextlib.suppress(ProcessLookupError):
                os.kill(p.pid, sig)
        until = time.monotonic() + timeout
        for p in todo:
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(timeout=max(0.0, until - time.monotonic()))


def _thread_group(pid: int, tid: int, comm: str, main_comm: str) -> str:
    if tid == pid:
        return "python main"
    if comm == main_comm:  # threads started by Python keep the process's name
        return "python threads (zenoh callbacks)"
    return "zenoh " + comm.rstrip("0123456789").rstrip("-")  # rx, tx, net, acc, app


def cpu_snapshot(pids: dict[int, str]) -> dict[str, Any]:
    """CPU seconds (user + sys) of each process and of each of its thread groups."""
    procs: dict[int, dict[str, Any]] = {}
    for pid, role in pids.items():
        try:
            p = psutil.Process(pid)
            ct = p.cpu_times()
            groups: dict[str, float] = defaultdict(float)
            main_comm = Path(f"/proc/{pid}/comm").read_text().strip()
            for th in p.threads():
                try:
                    comm = Path(f"/proc/{pid}/task/{th.id}/comm").read_text().strip()
                except OSError:
                    comm = "?"
                groups[_thread_group(pid, th.id, comm, main_comm)] += th.user_time + th.system_time
            procs[pid] = {"role": role, "cpu": ct.user + ct.system, "sys": ct.system,
                          "threads": dict(groups)}
        except (psutil.Error, OSError):
            pass
    st = psutil.cpu_times()
    busy = st.user + st.nice + st.system + getattr(st, "irq", 0) + getattr(st, "softirq", 0) \
        + getattr(st, "steal", 0)
    return {"t": time.perf_counter(), "procs": procs, "system_busy": busy}


def cpu_per_tick(a: dict[str, Any], b: dict[str, Any], ticks: int) -> dict[str, Any]:
    """CPU ms per tick by role (and by thread group), between two snapshots."""
    if ticks <= 0:
        return {}
    roles: dict[str, float] = defaultdict(float)
    nproc: Counter[str] = Counter()
    groups: dict[str, dict[str, float]] = defaultdict(lambda: defaultdict(float))
    ours = sys_t = 0.0
    for pid, pb in b["procs"].items():
        pa = a["procs"].get(pid)
        if pa is None:
            continue
        d = pb["cpu"] - pa["cpu"]
        ours += d
        sys_t += pb["sys"] - pa["sys"]
        roles[pb["role"]] += d
        nproc[pb["role"]] += 1
        for g, v in pb["threads"].items():
            groups[pb["role"]][g] += v - pa["threads"].get(g, 0.0)
    wall = b["t"] - a["t"]
    busy = b["system_busy"] - a["system_busy"]
    ncpu = os.cpu_count() or 1
    return {
        "ticks": ticks, "wall_s": wall,
        "per_role_ms_per_tick": {r: 1e3 * v / ticks for r, v in sorted(roles.items())},
        "per_process_ms_per_tick": {r: 1e3 * v / ticks / nproc[r] for r, v in
                                    sorted(roles.items())},
        "threads_ms_per_tick_per_process": {
            r: {g: round(1e3 * v / ticks / nproc[r], 4) for g, v in
                sorted(gs.items(), key=lambda kv: -kv[1])} for r, gs in sorted(groups.items())},
        "ours_ms_per_tick": 1e3 * ours / ticks,
        "ours_sys_fraction": sys_t / ours if ours > 0 else None,
        "cores_busy_ours": ours / wall if wall > 0 else None,
        "cores_busy_foreign": (busy - ours) / wall if wall > 0 else None,
        "cores": ncpu,
    }


class Hooks:
    """Things done while a run is going: CPU snapshots, a memory sample, py-spy recordings."""

    def __init__(self, mem_at: float | None = 0.5, profile_at: float | None = None,
                 profile: Any = None, cpu_at: tuple[float, float] | None = (0.15, 0.85)) -> None:
        self.mem_at, self.profile_at, self.profile = mem_at, profile_at, profile
        self.cpu_at = cpu_at
        self.cpu_marks: list[tuple[int, dict[str, Any]]] = []
        self.memory: list[dict[str, Any]] = []
        self.profiled: dict[str, Any] = {}
        self.stop_after_profile = False

    @property
    def done(self) -> bool:
        """True when the run may be stopped early (it was only started to be profiled)."""
        return self.stop_after_profile and bool(self.profiled)

    def poll(self, progress: float, tick: int, pids: dict[int, str],
             extra: dict[int, str]) -> None:
        """``pids``: the roles; ``extra``: other processes to account (launcher, this one)."""
        every = pids | extra
        if self.cpu_at is not None and len(self.cpu_marks) < 2 and len(pids) >= 2 \
                and progress >= self.cpu_at[len(self.cpu_marks)]:
            self.cpu_marks.append((tick, cpu_snapshot(every)))
        if self.mem_at is not None and not self.memory and progress >= self.mem_at:
            self.memory = sample_memory(every)
        if (self.profile is not None and self.profile_at is not None and not self.profiled
                and progress >= self.profile_at):
            self.profiled = self.profile(pids, extra) or {"done": True}

    def cpu(self) -> dict[str, Any]:
        if len(self.cpu_marks) < 2:
            return {}
        (k0, a), (k1, b) = self.cpu_marks
        return cpu_per_tick(a, b, k1 - k0)


# ----------------------------------------------------------------------------- runs

QUIET = {"max_wait": 60.0, "threshold": 0.3, "log": []}


def wait_quiet() -> float:
    """Wait (up to QUIET["max_wait"] s) until other work on the machine uses < threshold cores.

    Others may run tests on the same 2 cores; a run started meanwhile measures them too.
    Returns the load seen in the last 1 s window (cores); each run also reports the foreign
    load during its own window (``cores_busy_foreign``).
    """
    ncpu = os.cpu_count() or 1
    until = time.monotonic() + QUIET["max_wait"]
    while True:
        busy = psutil.cpu_percent(interval=0.5) / 100 * ncpu
        if busy < QUIET["threshold"] or time.monotonic() > until:
            QUIET["log"].append(round(busy, 2))
            return busy


def run_swarm_up(cfg: Path, out: Path, steps: int, topics: set[str], hooks: Hooks,
                 timeout: float, zenoh_extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """One real ``swarm up --no-record`` run, watched by an observer session."""
    run_id = "bench" + secrets.token_hex(3)
    keys = Keys(run_id)
    if out.exists():
        shutil.rmtree(out)
    quiet = wait_quiet()
    cmd = [SWARM, "up", str(cfg), "--no-record", "--out", str(out), "--run-id", run_id,
           "--no-progress"]
    t_start = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            stdin=subprocess.DEVNULL, cwd=ROOT)
    lines: list[tuple[float, str]] = []
    box: list[str] = []
    got = threading.Event()
    rd = threading.Thread(target=_reader, args=(proc.stdout, lines, box, got), daemon=True)
    rd.start()
    obs = None
    try:
        got.wait(30)
        if not box:
            raise RuntimeError("swarm up printed no endpoint: " + " | ".join(x for _, x in lines))
        obs = Observer(box[0], keys, topics | {"clock"}, zenoh_extra)
        pids: dict[int, str] = {}
        until = time.monotonic() + timeout
        while proc.poll() is None:
            if time.monotonic() > until:
                lines.append((time.perf_counter(), "BENCH: timeout, stopping the launcher"))
                break
            time.sleep(0.05)
            if not pids or len(pids) < 2:
                with contextlib.suppress(psutil.Error):
                    pids = {c.pid: role_of(c) for c in
                            psutil.Process(proc.pid).children(recursive=True)}
            hooks.poll(max(0, obs.last_tick) / steps, obs.last_tick, pids,
                       {proc.pid: "launcher (router)", os.getpid(): "bench (observer)"})
            if hooks.done:
                break
    finally:
        _stop_pids([proc])
        rd.join(5)
        if obs is not None:
            time.sleep(0.1)
            obs.close()
    live_t = next((t for t, x in lines if re.match(r"all \d+ roles live", x)), None)
    res: dict[str, Any] = {"config": str(cfg), "run_id": run_id, "rc": proc.returncode,
                           "foreign_cores_before": quiet,
                           "stdout": [x for _, x in lines], "observer": obs,
                           "startup_s": (live_t - t_start) if live_t else None,
                           "trajectory": str(out / "trajectory.npz")}
    cs = clock_stats(obs, steps)
    res["clock"] = cs
    if live_t and cs.get("final_clock_t"):
        res["wall_ticks_per_s"] = steps / (cs["final_clock_t"] - live_t)
    res["memory"] = hooks.memory
    res["profile"] = hooks.profiled
    res["cpu"] = hooks.cpu()
    events = next((x for x in res["stdout"] if x.startswith("events:")), "")
    res["events"] = events
    return res


def _wait_port(endpoint: str, timeout: float = 20.0) -> bool:
    host, port = endpoint.split("/", 1)[1].rsplit(":", 1)
    until = time.monotonic() + timeout
    while time.monotonic() < until:
        try:
            with socket.create_connection((host, int(port)), timeout=0.2):
                return True
        except OSError:
            time.sleep(0.05)
    return False


def run_bare(cfg: Path, n: int, steps: int, replay: Path | None, topics: set[str],
             hooks: Hooks, timeout: float, flags: tuple[str, ...] = ()) -> dict[str, Any]:
    """The baseline: bare_pattern.py world + n agents, clients of a router opened here.

    With ``--listen`` in ``flags`` (a variant) the world process is the router instead, and
    this script opens no router; the observer is then a client of the world.
    """
    run_id = "bare" + secrets.token_hex(3)
    keys = Keys(run_id)
    quiet = wait_quiet()
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    world_router = "--listen" in flags
    zx = LOWLATENCY if "--lowlatency" in flags else None
    router = router_clock = obs = None
    base = [PY, BARE]
    tail = [str(cfg), "--connect", endpoint, "--run-id", run_id,
            *(x for x in flags if x != "--listen")]
    agents: list[subprocess.Popen] = []
    world = None
    timed_out = False
    ids = sorted(int(m) for m in re.findall(r"^id = (\d+)$", cfg.read_text(), re.M))
    wargs = base + ["world", *tail] + (["--replay", str(replay)] if replay else []) \
        + (["--listen"] if world_router else [])
    try:
        if world_router:
            world = subprocess.Popen(wargs, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, cwd=ROOT)
            if not _wait_port(endpoint):
                raise RuntimeError("bare world router did not listen")
        else:
            router = zenoh.open(zenoh_config(mode="router", endpoint=endpoint, overrides=zx))
            # The launcher's router session also subscribes to the clock; so does this one.
            router_clock = router.declare_subscriber(keys.clock, lambda s: None)
        obs = Observer(endpoint, keys, topics | {"clock"}, zx)
        for i in ids:
            agents.append(subprocess.Popen([*base, "agent", *tail, "--id", str(i)],
                                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                           stdin=subprocess.DEVNULL, cwd=ROOT))
        if world is None:
            world = subprocess.Popen(wargs, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, cwd=ROOT)
        pids = {p.pid: "agent" for p in agents} | {world.pid: "world"}
        me = "bench (observer)" if world_router else "bench (router + observer)"
        until = time.monotonic() + timeout
        while world.poll() is None:
            if time.monotonic() > until:
                timed_out = True
                break
            time.sleep(0.05)
            hooks.poll(max(0, obs.last_tick) / steps, obs.last_tick, pids, {os.getpid(): me})
            if hooks.done:
                break
    finally:
        procs = agents + ([world] if world is not None else [])
        _stop_pids(procs)
    results = []
    for p in procs:
        text = p.stdout.read().decode(errors="replace") if p.stdout else ""
        for line in text.splitlines():
            if line.startswith("RESULT "):
                results.append(json.loads(line[7:]))
        if p.returncode not in (0, None) and not any(r["pid"] == p.pid for r in results):
            results.append({"pid": p.pid, "error": text[-2000:], "rc": p.returncode})
    time.sleep(0.1)
    if obs is not None:
        obs.close()
    if router is not None:
        router_clock.undeclare()
        router.close()
    res: dict[str, Any] = {"config": str(cfg), "run_id": run_id, "observer": obs,
                           "results": results, "timed_out": timed_out,
                           "foreign_cores_before": quiet}
    res["clock"] = clock_stats(obs, steps)
    res["memory"] = hooks.memory
    res["profile"] = hooks.profiled
    res["cpu"] = hooks.cpu()
    return res


# ----------------------------------------------------------------------------- analyses


def trajectory_replay(npz: str, steps: int, dest: Path) -> Path:
    with np.load(npz, allow_pickle=False) as z:
        poses = z["poses"][:steps]
    dest.write_text(json.dumps(np.nan_to_num(poses).round(6).tolist()))
    return dest


def neighbourhood(npz: str, steps: int, R_s: float, size: float) -> dict[str, float]:
    """Mean, over agents and ticks, of peers within R_s and of peers in the 3×3 block."""
    with np.load(npz, allow_pickle=False) as z:
        xy = z["poses"][:steps, :, :2]
    n = xy.shape[1]
    d = np.linalg.norm(xy[:, :, None, :] - xy[:, None, :, :], axis=-1)
    off = ~np.eye(n, dtype=bool)
    nb = ((d < R_s) & off).sum(axis=2)
    c = np.floor(xy / size).astype(int)
    dc = np.abs(c[:, :, None, :] - c[:, None, :, :]).max(axis=-1)
    blk = ((dc <= 1) & off).sum(axis=2)
    return {"neighbours_mean": float(np.nanmean(nb)), "neighbours_max": int(nb.max()),
            "block_peers_mean": float(blk.mean()), "block_peers_max": int(blk.max())}


def received_per_tick_runtime(obs: Observer) -> dict[str, Any]:
    last: dict[int, dict[str, Any]] = {}
    for _, _, m in obs.parsed("status"):
        if m["id"] not in last or m["tick"] >= last[m["id"]]["tick"]:
            last[m["id"]] = m
    per = [sum(m["received"].values()) / (m["tick"] + 1) for m in last.values()]
    return {"agents_reporting": len(last),
            "received_per_tick_mean": statistics.fmean(per) if per else None,
            "received_per_tick_max": max(per) if per else None,
            "status_neighbours_mean": statistics.fmean(len(m["neighbours"]) for m in
                                                       last.values()) if last else None,
            "missed_deadlines": sum(m["missed_deadlines"] for m in last.values())}


def received_per_tick_bare(res: dict[str, Any]) -> dict[str, Any]:
    ag = [r for r in res["results"] if r.get("role") == "agent" and r.get("ticks")]
    per = [sum(r["received"].values()) / r["ticks"] for r in ag]
    return {"agents_reporting": len(ag),
            "received_per_tick_mean": statistics.fmean(per) if per else None,
            "missed": sum(r.get("missed", 0) for r in ag)}


def latency(obs: Observer, lo: int = 10, hi: int | None = None) -> dict[str, Any]:
    """state(i, k) -> cmd(i, k), by router stamps (primary) and by observer arrival."""
    out: dict[str, Any] = {}
    for stamp in ("router", "arrival"):
        state = {(m["id"], m["tick"]): t for t, _, m in obs.parsed("state", stamp)}
        lat: list[float] = []
        per_tick: dict[int, list[float]] = defaultdict(list)
        for t, _, m in obs.parsed("cmd", stamp):
            ts = state.get((m["id"], m["tick"]))
            if ts is not None and lo <= m["tick"] and (hi is None or m["tick"] < hi):
                lat.append(1e3 * (t - ts))
                per_tick[m["tick"]].append(1e3 * (t - ts))
        first = [min(v) for v in per_tick.values()]
        tag = "" if stamp == "router" else "_arrival"
        out |= {f"pairs{tag}": len(lat), f"p50_ms{tag}": pct(lat, 50),
                f"p90_ms{tag}": pct(lat, 90), f"p99_ms{tag}": pct(lat, 99),
                f"max_ms{tag}": max(lat) if lat else None,
                f"first_of_tick_p50_ms{tag}": pct(first, 50),
                f"first_of_tick_p99_ms{tag}": pct(first, 99)}
    return out


def anatomy(obs: Observer, steps: int) -> dict[str, Any]:
    """Split each tick: clock(k) → states(k) → poses(k) → cmds(k) → clock(k+1).

    Times are the router's stamps (when each message entered the router), so a part such as
    "last cmd -> next clock" is router→world delivery + the world's work + world→router.
    """
    first: dict[tuple[str, int], float] = {}
    last: dict[tuple[str, int], float] = {}
    stamp = "router" if obs.has_router_stamps("state") else "arrival"
    for topic in ("clock", "state", "pose", "cmd"):
        for t, _, m in obs.parsed(topic, stamp):
            if m.get("final"):
                continue
            k = (topic, m["tick"])
            first[k] = min(first.get(k, t), t)
            last[k] = max(last.get(k, t), t)
    parts: dict[str, list[float]] = defaultdict(list)
    for k in range(max(1, steps // 20), steps - 1):
        try:
            c0, c1 = first[("clock", k)], first[("clock", k + 1)]
            s0, s1 = first[("state", k)], last[("state", k)]
            p0, p1 = first[("pose", k)], last[("pose", k)]
            m0, m1 = first[("cmd", k)], last[("cmd", k)]
        except KeyError:
            continue
        parts["clock -> last state (world publishes)"].append(s1 - c0)
        parts["first state -> first pose (agent wakes, publishes)"].append(p0 - s0)
        parts["first pose -> last pose"].append(p1 - p0)
        parts["last pose -> first cmd (peer wait + control)"].append(m0 - p1)
        parts["first cmd -> last cmd"].append(m1 - m0)
        parts["last cmd -> next clock (world wakes, steps)"].append(c1 - m1)
        parts["whole tick"].append(c1 - c0)
    return {name: {"p50_us": 1e6 * pct(v, 50), "mean_us": 1e6 * statistics.fmean(v)}
            for name, v in parts.items() if v}


# ----------------------------------------------------------------------------- profile


def pyspy_start(pid: int, seconds: float, dest: Path, rate: int, gil: bool,
                native: bool = False) -> subprocess.Popen | None:
    if PYSPY is None:
        return None
    cmd = [PYSPY, "record", "-p", str(pid), "-d", str(int(seconds)), "-r", str(rate),
           "--nonblocking", "-f", "raw", "-o", str(dest)]
    if gil:
        cmd.append("--gil")
    if native:
        cmd.append("--native")
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _short(frame: str) -> str:
    # "func (path/to/file.py:123)" -> "func (file.py:123)"
    m = re.match(r"(.*) \((.*?)(?::(\d+))?\)$", frame)
    if not m:
        return frame
    fn, path, line = m.groups()
    path = re.sub(r".*/site-packages/", "", path)
    path = re.sub(r".*/work/main/", "", path)
    path = re.sub(r".*/lib/python3\.\d+/", "", path)
    return f"{fn} ({path}{':' + line if line else ''})"


def summarize_raw(path: Path, seconds: float, rate: int, top: int = 14) -> dict[str, Any]:
    selfc: Counter[str] = Counter()
    incl: Counter[str] = Counter()
    threads: Counter[str] = Counter()
    total = 0
    for line in path.read_text().splitlines():
        stack, _, count = line.rpartition(" ")
        if not stack or not count.isdigit():
            continue
        c = int(count)
        frames = stack.split(";")
        total += c
        threads[frames[0]] += c
        # strip the line number for inclusive counting, keep function+file
        seen = set()
        for f in frames[1:]:
            key = re.sub(r":\d+\)$", ")", _short(f))
            if key not in seen:
                incl[key] += c
                seen.add(key)
        selfc[_short(frames[-1])] += c
    possible = seconds * rate
    return {
        "samples": total, "busy_fraction_of_one_core": total / possible if possible else None,
        "threads": {k: v for k, v in threads.most_common(6)},
        "self": [(k, v, round(100 * v / total, 1)) for k, v in selfc.most_common(top)],
        "inclusive": [(k, v, round(100 * v / total, 1)) for k, v in incl.most_common(top + 10)],
    }


def make_profiler(seconds: float, outdir: Path, tag: str, rate: int = 250,
                  gil: bool = True):
    """py-spy on the world, the lowest-id agent and the launcher, all at once."""
    def profile(pids: dict[int, str], extra: dict[int, str]) -> dict[str, Any]:
        if PYSPY is None:
            return {"error": "py-spy not installed (pip install py-spy into the venv)"}
        targets = []
        world = next((p for p, r in pids.items() if r == "world"), None)
        agent = next((p for p, r in sorted(pids.items()) if r == "agent"), None)
        launcher = next((p for p, r in extra.items() if r.startswith("launcher")), None)
        for name, pid in (("world", world), ("agent", agent), ("launcher", launcher)):
            if pid:
                targets.append((name, pid, outdir / f"pyspy_{tag}_{name}.txt"))
        running = [(n, pid, d, pyspy_start(pid, seconds, d, rate, gil)) for n, pid, d in targets]
        out: dict[str, Any] = {"mode": "--gil" if gil else "all threads", "rate": rate,
                               "seconds": seconds}
        for name, _, dest, proc in running:
            try:
                _, err = proc.communicate(timeout=seconds + 30)
            except subprocess.TimeoutExpired:
                proc.kill()
                _, err = proc.communicate()
            if dest.exists():
                out[name] = summarize_raw(dest, seconds, rate) | {"file": str(dest)}
            else:
                out[name] = {"error": err.decode(errors="replace")[-400:]}
        return out
    return profile


# ----------------------------------------------------------------------------- micro


def micro() -> dict[str, Any]:
    """Per-message costs, in this process, to read the profile against (µs per call)."""
    import timeit

    from agents.control import robot_command, wheel_command
    from simworld.physics import step_robots

    from agents.cells import must_wait
    from swarm.config import parse_config
    from swarm.messages import Pose, RobotState, WheelCommand, decode

    tmp = RESULTS / "micro.toml"
    write_config(tmp, 50, spacing=200, duration=1, seed=5)
    text = tmp.read_text()
    try:
        import tomllib
        cfg = parse_config(tomllib.loads(text))
    except Exception:  # parse_config's signature may differ; load_config then
        from swarm.config import load_config
        cfg = load_config(tmp)

    def us(fn, n: int = 3000) -> float:
        best = min(timeit.repeat(fn, number=n, repeat=3))
        return 1e6 * best / n

    st = RobotState(id=3, tick=1234, t=12.34, x=123.456789, y=-98.7654321, theta=1.2345678)
    sb = st.encode()
    wc = WheelCommand(id=3, tick=1234, t=12.34, w_left=1.2345, w_right=-2.345, u=12.3,
                      omega=0.45, theta_d=1.1, neighbours=[1, 2, 4, 5])
    wb = wc.encode()
    d = json.loads(sb)
    out: dict[str, float] = {
        "pydantic decode RobotState (decode())": us(lambda: decode(RobotState, sb, "k")),
        "pydantic encode Pose(...).encode()": us(lambda: Pose(id=3, tick=1, t=0.1, x=1.0,
                                                               y=2.0, theta=0.3).encode()),
        "pydantic encode WheelCommand": us(lambda: WheelCommand(
            id=3, tick=1, t=0.1, w_left=1.0, w_right=2.0, u=0.3, omega=0.1, theta_d=0.2,
            neighbours=[1, 2, 4]).encode()),
        "pydantic decode WheelCommand": us(lambda: decode(WheelCommand, wb, "k")),
        "json.loads RobotState bytes": us(lambda: json.loads(sb)),
        "json.dumps same dict": us(lambda: json.dumps(d).encode()),
    }
    rng = np.random.default_rng(0)
    for k in (2, 20):
        peers = rng.uniform(-400, 400, size=(k, 2))
        out[f"robot_command + wheel_command, {k} peers"] = us(
            lambda p=peers: wheel_command(*robot_command((0.0, 0.0, 0.3), p, None, cfg)[:2],
                                          cfg), 1000)
    known = {j: (float(x), float(y)) for j, (x, y) in enumerate(rng.uniform(-600, 600, (20, 2)))}
    out["must_wait, 20 known peers"] = us(lambda: must_wait(0.0, 0.0, known, 500.0, 70.0,
                                                             0.01))
    for n in (3, 50):
        poses = rng.uniform(0, 500, (n, 3))
        w = rng.uniform(-20, 20, (n, 2))
        out[f"world step_robots, N={n}"] = us(lambda p=poses, w=w: step_robots(
            p, w[:, 0], w[:, 1], cfg), 1000)

    # A Zenoh put with no subscriber; then a round trip router (here) -> echo client (its own
    # process) -> router, for each way a received message can reach the code that answers.
    ep = f"tcp/127.0.0.1:{free_port()}"
    router = zenoh.open(zenoh_config(mode="router", endpoint=ep))
    try:
        pub = router.declare_publisher("bench/micro/x")
        out["zenoh put, 100 B, no subscriber"] = us(lambda: pub.put(sb), 3000)
        got = threading.Event()
        back = router.declare_subscriber("bench/echo/back", lambda s: got.set())
        ping = router.declare_publisher("bench/echo/ping")
        for handoff in ("indirect", "direct", "channel", "callback"):
            alive = router.liveliness().declare_subscriber("bench/echo/alive",
                                                           zenoh.handlers.FifoChannel(16),
                                                           history=True)
            child = subprocess.Popen([PY, BARE, "echo", "-", "--connect", ep, "--run-id", "-",
                                      "--handoff", handoff], stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, cwd=ROOT)
            try:
                until = time.monotonic() + 20
                while alive.try_recv() is None and time.monotonic() < until:
                    time.sleep(0.02)  # until the echo's subscriber is declared
                time.sleep(0.3)
                rtts, lost = [], 0
                for _ in range(2000):
                    got.clear()
                    t0 = time.perf_counter()
                    ping.put(sb)
                    if got.wait(0.5):
                        rtts.append(time.perf_counter() - t0)
                    else:
                        lost += 1
                        if lost > 20:
                            break
                out[f"round trip router->echo process->router, {handoff} hand-over, p50"] = \
                    1e6 * pct(rtts, 50) if rtts else float("nan")
            finally:
                alive.undeclare()
                _stop_pids([child])
                child.communicate()
        back.undeclare()
    finally:
        router.close()

    # A thread hand-over via threading.Condition, the hop every callback → loop costs.
    cond2 = threading.Condition()
    state = {"v": 0, "ack": 0}
    lat: list[float] = []

    def waiter() -> None:
        for i in range(1, 3001):
            with cond2:
                while state["v"] < i:
                    cond2.wait()
                state["ack"] = i
                cond2.notify_all()

    th = threading.Thread(target=waiter)
    th.start()
    for i in range(1, 3001):
        t0 = time.perf_counter()
        with cond2:
            state["v"] = i
            cond2.notify_all()
            while state["ack"] < i:
                cond2.wait()
        lat.append(time.perf_counter() - t0)
    th.join()
    out["threading.Condition ping-pong (2 hand-overs), p50"] = 1e6 * pct(lat, 50)
    return {k: round(v, 2) for k, v in out.items()}


def import_memory() -> dict[str, dict[str, float]]:
    """RSS / USS (MB) of a fresh interpreter after each import set, as an agent starts."""
    sets = {
        "python + psutil": "",
        "+ zenoh": "import zenoh",
        "+ zenoh, numpy": "import zenoh, numpy",
        "+ zenoh, pydantic": "import zenoh, pydantic",
        "+ zenoh, swarm.messages (pydantic, numpy via swarm.config)":
            "import zenoh, swarm.messages",
        "agent role imports (agents.agent)": "import zenoh, agents.agent",
        "+ an open client session (no router)": "import zenoh, agents.agent; "
            "c = zenoh.Config(); c.insert_json5('mode', '\"peer\"'); "
            "c.insert_json5('scouting/multicast/enabled', 'false'); s = zenoh.open(c)",
    }
    out = {}
    for name, code in sets.items():
        prog = (f"import psutil\n{code}\nm = psutil.Process().memory_full_info()\n"
                "print(m.rss / 2**20, m.uss / 2**20)")
        p = subprocess.run([PY, "-c", prog], capture_output=True, text=True, cwd=ROOT,
                           timeout=60)
        try:
            rss, uss = (float(x) for x in p.stdout.split())
            out[name] = {"rss_mb": round(rss, 1), "uss_mb": round(uss, 1)}
        except ValueError:
            out[name] = {"error": p.stderr[-300:]}
    return out


# ----------------------------------------------------------------------------- sections


def _median_run(runs: list[dict[str, Any]]) -> dict[str, Any]:
    ok = [r for r in runs if r["clock"].get("ticks_per_s")]
    if not ok:
        return runs[0]
    ok.sort(key=lambda r: r["clock"]["ticks_per_s"])
    return ok[(len(ok) - 1) // 2]


def _tick_summary(runs: list[dict[str, Any]]) -> dict[str, Any]:
    rep = _median_run(runs)
    c = rep["clock"]
    cpu = rep.get("cpu") or {}
    return {"ticks_per_s": c.get("ticks_per_s"),
            "ticks_per_s_runs": [r["clock"].get("ticks_per_s") for r in runs],
            "tick_ms_p50": c.get("tick_ms_p50"), "tick_ms_p99": c.get("tick_ms_p99"),
            "ticks_seen": c.get("ticks_seen"), "stamp": c.get("stamp"),
            "cpu_ms_per_tick": cpu.get("per_process_ms_per_tick"),
            "cpu_ms_per_tick_all_processes": cpu.get("ours_ms_per_tick"),
            "cpu_sys_fraction": cpu.get("ours_sys_fraction"),
            "cpu_threads_ms_per_tick": cpu.get("threads_ms_per_tick_per_process"),
            "cores_busy_ours": cpu.get("cores_busy_ours"),
            "cores_busy_foreign": cpu.get("cores_busy_foreign"),
            "cores_busy_foreign_runs": [(r.get("cpu") or {}).get("cores_busy_foreign")
                                        for r in runs]}


VARIANTS = {"direct callbacks": ("--direct",),
            "world publishes poses": ("--world-poses",),
            "world poses, 1 msg per cell": ("--world-batches",),
            "world is the router": ("--listen",),
            "world router + cell batches": ("--listen", "--world-batches"),
            "express publishers": ("--express",),
            "lowlatency transport": ("--lowlatency",),
            "lowlatency + world router + cell batches": ("--lowlatency", "--listen",
                                                         "--world-batches")}


def lockstep_pair(n: int, spacing: float, duration: float, seed: int, work: Path,
                  tag: str, mem: bool = True, timeout: float = 400, repeats: int = 1,
                  variants: tuple[str, ...] = ()) -> dict[str, Any]:
    """swarm up and the bare baseline, interleaved ``repeats`` times; median ticks/s."""
    cfg = write_config(work / f"{tag}_n{n}.toml", n, spacing=spacing, duration=duration,
                       seed=seed)
    steps = round(duration / 0.01)
    rts, bares = [], []
    replay = None
    for rep in range(repeats):
        m = 0.5 if (mem and rep == 0) else None
        rt = run_swarm_up(cfg, work / f"{tag}_n{n}_up{rep}", steps, {"status"},
                          Hooks(mem_at=m), timeout)
        rts.append(rt)
        if replay is None:
            replay = trajectory_replay(rt["trajectory"], steps, work / f"{tag}_n{n}_poses.json")
        bares.append(run_bare(cfg, n, steps, replay, set(), Hooks(mem_at=m), timeout))
    rt, bare = rts[0], bares[0]
    size = cell_size(500.0, 3.5 * 20.0, 0.01)
    row: dict[str, Any] = {
        "N": n, "spacing_cm": spacing, "steps": steps, "duration_s": duration,
        "repeats": repeats,
        "runtime": _tick_summary(rts) | {
            "wall_ticks_per_s": _median_run(rts).get("wall_ticks_per_s"),
            "startup_s": rt["startup_s"], "rc": [r["rc"] for r in rts],
            "events": rt["events"]},
        "baseline": _tick_summary(bares) | {"timed_out": any(b["timed_out"] for b in bares)},
        "memory_runtime": memory_by_role(rt["memory"]),
        "memory_baseline": memory_by_role(bare["memory"]),
    }
    a, b = row["runtime"]["ticks_per_s"], row["baseline"]["ticks_per_s"]
    row["tick_time_ratio_runtime_over_baseline"] = (b / a) if a and b else None
    row["received"] = {"runtime": received_per_tick_runtime(rt["observer"]),
                       "baseline": received_per_tick_bare(bare)}
    try:
        row["neighbourhood"] = neighbourhood(rt["trajectory"], steps, 500.0, size)
    except (OSError, KeyError, ValueError) as err:
        row["neighbourhood"] = {"error": str(err)}
    if any(r["rc"] != 0 for r in rts):
        row["runtime"]["stdout_tail"] = next(r for r in rts if r["rc"] != 0)["stdout"][-8:]
    errs = [r for x in bares for r in x["results"] if "error" in r]
    if errs:
        row["baseline"]["errors"] = errs[:3]
    if variants:
        # The one variant of the runtime itself: the same config plus a [zenoh] table.
        cfg_ll = write_config(work / f"{tag}_n{n}_lowlatency.toml", n, spacing=spacing,
                              duration=duration, seed=seed, zenoh_table=LOWLATENCY)
        v = run_swarm_up(cfg_ll, work / f"{tag}_n{n}_up_ll", steps, set(), Hooks(None),
                         timeout, LOWLATENCY)
        row["runtime_variants"] = {"lowlatency transport ([zenoh] table)": _tick_summary([v])
                                   | {"rc": v["rc"]}}
        row["variants"] = {}
        for name in variants:
            v = run_bare(cfg, n, steps, replay, set(), Hooks(mem_at=None), timeout,
                         VARIANTS[name])
            row["variants"][name] = _tick_summary([v])
    return row


def realtime_pair(n: int, spacing: float, duration: float, seed: int, work: Path,
                  timeout: float = 200) -> dict[str, Any]:
    rtc = {"control_rate": 50.0}
    cfg = write_config(work / f"rt_n{n}.toml", n, spacing=spacing, duration=duration,
                       seed=seed, realtime=rtc)
    steps = round(duration / 0.01)
    # Memory is sampled at 97 % (reading smaps takes the observer's GIL), after the ticks
    # whose latency counts.
    rt = run_swarm_up(cfg, work / f"rt_n{n}_up", steps, {"state", "cmd"}, Hooks(0.97),
                      timeout)
    bare = run_bare(cfg, n, steps, None, {"state", "cmd"}, Hooks(0.97), timeout)
    cfg_ll = write_config(work / f"rt_n{n}_lowlatency.toml", n, spacing=spacing,
                          duration=duration, seed=seed, realtime=rtc, zenoh_table=LOWLATENCY)
    v = run_swarm_up(cfg_ll, work / f"rt_n{n}_up_ll", steps, {"state", "cmd"}, Hooks(None),
                     timeout, LOWLATENCY)
    runtime_variants = {"lowlatency transport ([zenoh] table)":
                        latency(v["observer"], 10, int(0.95 * steps))}
    variants = {}
    for name, flags in (("staggered control ticks", ("--stagger",)),
                        ("world is the router", ("--listen",)),
                        ("lowlatency transport", ("--lowlatency",)),
                        ("staggered + lowlatency", ("--stagger", "--lowlatency"))):
        v = run_bare(cfg, n, steps, None, {"state", "cmd"}, Hooks(None), timeout, flags)
        variants[name] = latency(v["observer"], 10, int(0.95 * steps))
    return {
        "variants": variants, "runtime_variants": runtime_variants,
        "N": n, "control_rate_hz": 50.0, "dt": 0.01, "duration_s": duration,
        "method": "observer client session on the run's router hears robot/*/state and "
                  "robot/*/cmd; latency = router stamp of cmd(i,k) - router stamp of "
                  "state(i,k) (Zenoh routers HLC-stamp what they route), i.e. router-in to "
                  "router-in: router->agent delivery + agent + agent->router. Bias: low by "
                  "the world->router hop and the router->world delivery + world callback "
                  "(2 loopback hops, ~50-70 us each by the micro round trip); no observer "
                  "jitter. '_arrival' figures: same pairs timed at the observer's callbacks",
        "runtime": latency(rt["observer"], 10, int(0.95 * steps)) | {"world_ticks_per_s":
                                              rt["clock"].get("ticks_per_s"),
                                              "events": rt["events"], "rc": rt["rc"]},
        "baseline": latency(bare["observer"], 10, int(0.95 * steps)) | {"world_ticks_per_s":
                                                 bare["clock"].get("ticks_per_s")},
        "memory_runtime": memory_by_role(rt["memory"]),
        "memory_baseline": memory_by_role(bare["memory"]),
    }


def _gil_us_per_tick(prof: dict[str, Any], tps: float | None) -> None:
    for v in prof.values():
        if isinstance(v, dict) and v.get("busy_fraction_of_one_core") is not None and tps:
            v["gil_us_per_tick"] = 1e6 * v["busy_fraction_of_one_core"] / tps


def profile_section(seconds: float, work: Path, seed: int) -> dict[str, Any]:
    """py-spy --gil on world, agent 1 and launcher of an N = 3 run, then stop the run."""
    n, duration = 3, 300.0  # long enough never to end first: the run is stopped (SIGINT)
    steps = round(duration / 0.01)
    cfg = write_config(work / "prof_n3.toml", n, spacing=200, duration=duration, seed=seed)
    out: dict[str, Any] = {"method": f"py-spy record --nonblocking --gil -r 250, {seconds:g} s, "
                                     "world + agent 1 + launcher at once, from tick ~300; "
                                     "busy = samples holding the GIL / (s x rate)"}
    hooks = Hooks(mem_at=None, cpu_at=None, profile_at=300 / steps,
                  profile=make_profiler(seconds, RESULTS, "runtime"))
    hooks.stop_after_profile = True
    rt = run_swarm_up(cfg, work / "prof_up", steps, set(), hooks, seconds + 60)
    out["runtime"] = rt["profile"]
    out["runtime_ticks_per_s_while_profiled"] = rt["clock"].get("ticks_per_s")
    _gil_us_per_tick(out["runtime"], rt["clock"].get("ticks_per_s"))
    hooks = Hooks(mem_at=None, cpu_at=None, profile_at=300 / steps,
                  profile=make_profiler(seconds, RESULTS, "baseline"))
    hooks.stop_after_profile = True
    bare = run_bare(cfg, n, steps, None, set(), hooks, seconds + 60)
    out["baseline"] = bare["profile"]
    out["baseline_ticks_per_s_while_profiled"] = bare["clock"].get("ticks_per_s")
    _gil_us_per_tick(out["baseline"], bare["clock"].get("ticks_per_s"))
    # Tick anatomy: an observer that hears every message of the tick, timed by router stamps.
    ad = 3.0
    steps_a = round(ad / 0.01)
    cfg_a = write_config(work / "anat_n3.toml", n, spacing=200, duration=ad, seed=seed)
    rt = run_swarm_up(cfg_a, work / "anat_up", steps_a, {"state", "pose", "cmd"},
                      Hooks(None, cpu_at=None), 300)
    out["anatomy_runtime"] = anatomy(rt["observer"], steps_a)
    replay = trajectory_replay(rt["trajectory"], steps_a, work / "anat_poses.json")
    for name, flags in (("anatomy_baseline", ()), ("anatomy_baseline_direct", ("--direct",))):
        bare = run_bare(cfg_a, n, steps_a, replay, {"state", "pose", "cmd"},
                        Hooks(None, cpu_at=None), 300, flags)
        out[name] = anatomy(bare["observer"], steps_a)
    return out


# ----------------------------------------------------------------------------- report


def f(v: Any, nd: int = 1) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def print_report(r: dict[str, Any]) -> None:
    if "micro" in r:
        print("\n== micro: per-call cost in one process (µs) ==")
        for k, v in r["micro"].items():
            print(f"  {v:9.2f}  {k}")
    for sec, title in (("lockstep", "1. lockstep ticks/s (world/clock, router stamps)"),
                       ("density", "3b. lockstep ticks/s at the sparse density")):
        if sec not in r:
            continue
        print(f"\n== {title} ==")
        print(f"{'N':>3} {'spacing':>7} {'ticks':>5} {'rep':>3} | {'runtime t/s':>11} "
              f"{'p50 ms':>7} {'p99 ms':>7} | {'bare t/s':>8} {'p50 ms':>7} {'p99 ms':>7} | "
              f"{'ratio':>5} | target")
        for row in r[sec]:
            a, b = row["runtime"], row["baseline"]
            tgt = ""
            if sec == "lockstep" and row["N"] == 3:
                ok = (a["ticks_per_s"] or 0) >= 1000 and (
                    row["tick_time_ratio_runtime_over_baseline"] or 99) <= 1.5
                tgt = f">=1000 & <=1.5x: {'MET' if ok else 'MISSED'}"
            elif sec == "lockstep" and row["N"] == 50:
                tgt = f">=100: {'MET' if (a['ticks_per_s'] or 0) >= 100 else 'MISSED'}"
            print(f"{row['N']:>3} {row['spacing_cm']:>7g} {row['steps']:>5} "
                  f"{row.get('repeats', 1):>3} | "
                  f"{f(a['ticks_per_s']):>11} {f(a['tick_ms_p50'], 2):>7} "
                  f"{f(a['tick_ms_p99'], 2):>7} | {f(b['ticks_per_s']):>8} "
                  f"{f(b['tick_ms_p50'], 2):>7} {f(b['tick_ms_p99'], 2):>7} | "
                  f"{f(row['tick_time_ratio_runtime_over_baseline'], 2):>5} | {tgt}")
            if row.get("repeats", 1) > 1:
                print(f"{'':20} runs: runtime "
                      f"{', '.join(f(x) for x in a['ticks_per_s_runs'])}; bare "
                      f"{', '.join(f(x) for x in b['ticks_per_s_runs'])}")
            for vname, v in (row.get("runtime_variants") or {}).items():
                print(f"{'':20} RUNTIME + {vname}: {f(v['ticks_per_s']):>8} t/s "
                      f"(p50 {f(v['tick_ms_p50'], 2)} ms)")
            for vname, v in (row.get("variants") or {}).items():
                print(f"{'':20} bare + {vname:22}: {f(v['ticks_per_s']):>8} t/s "
                      f"(p50 {f(v['tick_ms_p50'], 2)} ms)")
        print("  CPU ms per tick per process (user+sys, mid-run window), and cores busy:")
        for row in r[sec]:
            for name in ("runtime", "baseline"):
                x = row[name]
                per = x.get("cpu_ms_per_tick") or {}
                total = f(x.get("cpu_ms_per_tick_all_processes"), 2)
                print(f"   N={row['N']:<3} {name:8} all {total}"
                      f" (sys {f(x.get('cpu_sys_fraction'), 2)})"
                      f" | " + ", ".join(f"{k} {v:.3f}" for k, v in per.items())
                      + f" | ours {f(x.get('cores_busy_ours'), 2)}, "
                        f"others {f(x.get('cores_busy_foreign'), 2)} cores")
    if "realtime" in r:
        rt = r["realtime"]
        print(f"\n== 2. realtime N={rt['N']}, control {rt['control_rate_hz']:g} Hz: "
              "state(i,k) -> cmd(i,k) latency (ms) ==")
        print(f"  method: {rt['method']}")
        print(f"  {'':18} {'pairs':>6} {'p50':>6} {'p90':>6} {'p99':>6} {'max':>6} "
              f"{'1st/tick p50':>12} {'p99':>6}  world t/s")
        for name in ("runtime", "baseline"):
            for tag, label in (("", "router stamps"), ("_arrival", "obs. arrival")):
                x = rt[name]
                print(f"  {name:8} {label:>9} {x['pairs' + tag]:>6} "
                      f"{f(x['p50_ms' + tag], 2):>6} {f(x['p90_ms' + tag], 2):>6} "
                      f"{f(x['p99_ms' + tag], 2):>6} {f(x['max_ms' + tag], 2):>6} "
                      f"{f(x['first_of_tick_p50_ms' + tag], 2):>12} "
                      f"{f(x['first_of_tick_p99_ms' + tag], 2):>6}  "
                      f"{f(x['world_ticks_per_s'])}")
        for vname, x in rt.get("runtime_variants", {}).items():
            print(f"  RUNTIME + {vname}: p50 {f(x['p50_ms'], 2)}, p90 {f(x['p90_ms'], 2)}, "
                  f"p99 {f(x['p99_ms'], 2)}, max {f(x['max_ms'], 2)} ms (router stamps)")
        for vname, x in rt.get("variants", {}).items():
            print(f"  bare + {vname}: p50 {f(x['p50_ms'], 2)}, p90 {f(x['p90_ms'], 2)}, "
                  f"p99 {f(x['p99_ms'], 2)}, max {f(x['max_ms'], 2)} ms (router stamps)")
        p99 = rt["runtime"]["p99_ms"]
        print(f"  target p99 < 5 ms: {'MET' if p99 is not None and p99 < 5 else 'MISSED'}")
    if "density" in r:
        print("\n== 3. pose messages received per agent per tick, constant density ==")
        s_cell = cell_size(500.0, 70.0, 0.01)
        print(f"  nbrs<R_s: mean peers within R_s; block peers: mean peers in the agent's 3x3 "
              f"block of cells (s = {s_cell:g}), from the run's trajectory; interior ratio "
              f"block/disc = 9 s^2 / (pi R_s^2) = {9 * s_cell**2 / (math.pi * 500.0**2):.2f}")
        print(f"{'N':>3} {'N-1':>4} {'nbrs<R_s':>8} {'block peers':>11} | "
              f"{'runtime rx/tick':>15} {'bare rx/tick':>12} | rx/nbrs  rx/(N-1)")
        for row in r["density"]:
            nb, rx = row["neighbourhood"], row["received"]
            a = rx["runtime"]["received_per_tick_mean"]
            nbm = nb.get("neighbours_mean")
            print(f"{row['N']:>3} {row['N'] - 1:>4} {f(nbm, 2):>8} "
                  f"{f(nb.get('block_peers_mean'), 2):>11} | {f(a, 2):>15} "
                  f"{f(rx['baseline']['received_per_tick_mean'], 2):>12} | "
                  f"{f(a / nbm if a and nbm else None, 2):>7}  "
                  f"{f(a / (row['N'] - 1) if a and row['N'] > 1 else None, 2):>7}")
    if "import_memory" in r:
        print("\n== 4b. memory of a fresh interpreter after imports (MB) ==")
        for k, v in r["import_memory"].items():
            print(f"  RSS {v.get('rss_mb', '-'):>6}  USS {v.get('uss_mb', '-'):>6}  {k}")
    if "memory" in r:
        print("\n== 4. resident memory per process (MB, sampled mid-run) ==")
        print(f"  {'run':22} {'role':18} {'n':>3} {'RSS':>6} {'RSSmax':>6} {'USS':>6} "
              f"{'PSS':>6} {'thr':>4}")
        for run, roles in r["memory"].items():
            for role, m in roles.items():
                print(f"  {run:22} {role:18} {m['n']:>3} {m['rss_mb_mean']:6.1f} "
                      f"{m['rss_mb_max']:6.1f} {m['uss_mb_mean']:6.1f} {m['pss_mb_mean']:6.1f} "
                      f"{m['threads']:>4}")
        worst = max((m["rss_mb_max"] for run, roles in r["memory"].items()
                     if "baseline" not in run for role, m in roles.items() if role == "agent"),
                    default=None)
        print(f"  target < 60 MB RSS per agent: worst agent RSS {f(worst)} MB -> "
              f"{'MET' if worst is not None and worst < 60 else 'MISSED'}")
    if "profile" in r:
        p = r["profile"]
        print("\n== 5. profile, N=3 lockstep (py-spy record --nonblocking, active samples) ==")
        print(f"  ticks/s while profiled: runtime {f(p.get('runtime_ticks_per_s_while_profiled'))}"
              f", baseline {f(p.get('baseline_ticks_per_s_while_profiled'))}")
        print(f"  method: {p.get('method')}")
        for which in ("runtime", "baseline"):
            for role, s in (p.get(which) or {}).items():
                if not isinstance(s, dict):
                    continue
                if "self" not in s:
                    print(f"  {which} {role}: {s}")
                    continue
                print(f"  -- {which} {role}: GIL held {f(s['busy_fraction_of_one_core'], 2)} of "
                      f"the time = {f(s.get('gil_us_per_tick'), 0)} µs/tick; top inclusive "
                      "(below the entry point) / self:")
                inc = [x for x in s["inclusive"] if not re.match(
                    r"(_run_code|_run_module|<module>|main|cmd_|_run_role|Thread\.|run_agent|"
                    r"run_world|cmd_world|_bootstrap)", x[0])]
                for name, _, share in inc[:9]:
                    print(f"       {share:5.1f}%  {name}")
                print("       self: " + "; ".join(f"{n} {sh}%" for n, _, sh in s["self"][:5]))
        for which in ("anatomy_runtime", "anatomy_baseline", "anatomy_baseline_direct"):
            if which in p:
                print(f"  -- {which} (router stamps, p50 µs):")
                for name, v in p[which].items():
                    print(f"       {f(v['p50_us'], 0):>7}  {name}")


def targets(r: dict[str, Any]) -> list[dict[str, Any]]:
    """Each target of the brief, the measured figure beside it, met or not."""
    out = []
    rows = {row["N"]: row for row in r.get("lockstep", [])}
    if 3 in rows:
        a = rows[3]["runtime"]["ticks_per_s"]
        out.append({"target": "lockstep N=3 >= 1000 ticks/s", "value": a,
                    "baseline": rows[3]["baseline"]["ticks_per_s"], "met": bool(a and a >= 1000)})
        q = rows[3]["tick_time_ratio_runtime_over_baseline"]
        out.append({"target": "lockstep N=3 tick time <= 1.5x baseline", "value": q,
                    "met": bool(q and q <= 1.5)})
    if 50 in rows:
        a = rows[50]["runtime"]["ticks_per_s"]
        out.append({"target": "lockstep N=50 >= 100 ticks/s", "value": a,
                    "baseline": rows[50]["baseline"]["ticks_per_s"], "met": bool(a and a >= 100)})
    if "realtime" in r:
        p99 = r["realtime"]["runtime"]["p99_ms"]
        out.append({"target": "realtime N=12 state->cmd p99 < 5 ms", "value": p99,
                    "baseline": r["realtime"]["baseline"]["p99_ms"],
                    "met": bool(p99 is not None and p99 < 5)})
    if "density" in r and len(r["density"]) >= 2:
        d0, d1 = r["density"][0], r["density"][-1]
        rx0 = d0["received"]["runtime"]["received_per_tick_mean"]
        rx1 = d1["received"]["runtime"]["received_per_tick_mean"]
        b0, b1 = d0["neighbourhood"]["block_peers_mean"], d1["neighbourhood"]["block_peers_mean"]
        grow_rx, grow_n = rx1 / rx0, (d1["N"] - 1) / (d0["N"] - 1)
        nb0 = d0["neighbourhood"]["neighbours_mean"]
        nb1 = d1["neighbourhood"]["neighbours_mean"]
        out.append({"target": "pose rx/tick follows the neighbourhood, not N",
                    "value": f"rx x{grow_rx:.2f} vs block peers x{b1 / b0:.2f}, "
                             f"nbrs x{nb1 / nb0:.2f}, "
                             f"N-1 x{grow_n:.1f} (N {d0['N']} -> {d1['N']})",
                    "met": abs(rx1 - b1) < 0.05 * b1 + 0.05 and grow_rx < 0.5 * grow_n})
    if "memory" in r:
        worst = max((m["rss_mb_max"] for run, roles in r["memory"].items()
                     if "baseline" not in run for role, m in roles.items() if role == "agent"),
                    default=None)
        out.append({"target": "agent RSS < 60 MB", "value": worst,
                    "met": bool(worst is not None and worst < 60)})
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    ap.add_argument("--only", default="micro,lockstep,realtime,density,profile")
    ap.add_argument("--no-profile", action="store_true")
    ap.add_argument("--spacing", type=float, default=200.0, help="lockstep / realtime runs")
    ap.add_argument("--density-spacing", type=float, default=400.0)
    ap.add_argument("--sizes", default="3,12,50")
    ap.add_argument("--density-sizes", default="3,12,25,50")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--out", type=Path, default=RESULTS / "runtime.json")
    ap.add_argument("--quiet-wait", type=float, default=60.0,
                    help="before each run, wait up to this many s for other load to drop")
    ap.add_argument("--quiet-threshold", type=float, default=0.3, help="cores")
    args = ap.parse_args()
    QUIET["max_wait"], QUIET["threshold"] = args.quiet_wait, args.quiet_threshold
    only = set(args.only.split(","))
    if args.no_profile:
        only.discard("profile")
    RESULTS.mkdir(parents=True, exist_ok=True)
    work = RESULTS / "work"
    work.mkdir(exist_ok=True)
    # sim seconds per run: enough ticks for a steady rate, bounded wall time on 2 cores
    if args.quick:
        dur = {3: 3.0, 12: 2.0, 25: 1.0, 50: 1.0}
        rt_dur, prof_s, reps = 4.0, 4, {}
    else:
        dur = {3: 10.0, 12: 5.0, 25: 3.0, 50: 2.0}
        rt_dur, prof_s, reps = 10.0, 8, {3: 3, 12: 2}
    def git(*a: str) -> str:
        try:
            return subprocess.run(["git", *a], cwd=ROOT, capture_output=True, text=True,
                                  timeout=10).stdout.strip()
        except (OSError, subprocess.TimeoutExpired):
            return "?"

    report: dict[str, Any] = {
        "code": {"commit": git("rev-parse", "--short", "HEAD"),
                 "uncommitted_runtime_changes": git("status", "--porcelain", "--", "agents",
                                                    "simworld", "swarm", "leader").splitlines(),
                 "note": "the venv installs the repo editable: each run uses the working tree "
                         "as it is when its processes start"},
        "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0],
                    "zenoh": getattr(zenoh, "__version__", "?"), "quick": args.quick},
        "commands": {"this": " ".join([PY, *sys.argv]),
                     "runtime": "swarm up CFG --no-record --out DIR --run-id ID --no-progress",
                     "baseline": f"{PY} bench/bare_pattern.py world|agent CFG --connect EP "
                                 "--run-id ID [--id I] [--replay poses.json]"},
    }
    memory: dict[str, Any] = {}
    t0 = time.perf_counter()
    if "micro" in only:
        wait_quiet()
        report["micro"] = micro()
        report["import_memory"] = import_memory()
    if "lockstep" in only:
        report["lockstep"] = []
        for n in (int(x) for x in args.sizes.split(",")):
            variants = tuple(VARIANTS) if not args.quick or n <= 3 else (
                "world router + cell batches",)
            row = lockstep_pair(n, args.spacing, dur.get(n, 1.0), args.seed + n, work, "ls",
                                repeats=reps.get(n, 1), variants=variants)
            report["lockstep"].append(row)
            memory[f"lockstep N={n}"] = row["memory_runtime"]
            memory[f"lockstep N={n} baseline"] = row["memory_baseline"]
            print(f"[{time.perf_counter() - t0:6.1f} s] lockstep N={n}: runtime "
                  f"{f(row['runtime']['ticks_per_s'])} t/s, baseline "
                  f"{f(row['baseline']['ticks_per_s'])} t/s", flush=True)
    if "realtime" in only:
        report["realtime"] = realtime_pair(12, args.spacing, rt_dur, args.seed + 12, work)
        memory["realtime N=12"] = report["realtime"]["memory_runtime"]
        memory["realtime N=12 baseline"] = report["realtime"]["memory_baseline"]
        print(f"[{time.perf_counter() - t0:6.1f} s] realtime done", flush=True)
    if "density" in only:
        report["density"] = []
        for n in (int(x) for x in args.density_sizes.split(",")):
            row = lockstep_pair(n, args.density_spacing, dur.get(n, 1.0), args.seed + 100 + n,
                                work, "dens", mem=False)
            report["density"].append(row)
            print(f"[{time.perf_counter() - t0:6.1f} s] density N={n}: rx/tick "
                  f"{f(row['received']['runtime']['received_per_tick_mean'], 2)}, nbrs "
                  f"{f(row['neighbourhood'].get('neighbours_mean'), 2)}", flush=True)
    if memory:
        report["memory"] = memory
    if "profile" in only:
        report["profile"] = profile_section(prof_s, work, args.seed)
        print(f"[{time.perf_counter() - t0:6.1f} s] profile done", flush=True)
    report["elapsed_s"] = time.perf_counter() - t0
    report["foreign_cores_before_each_run"] = QUIET["log"]
    args.out.write_text(json.dumps(report, indent=1, default=str))
    print_report(report)
    report["targets"] = targets(report)
    report["code"]["commit_at_end"] = git("rev-parse", "--short", "HEAD")
    args.out.write_text(json.dumps(report, indent=1, default=str))
    print("\n== targets ==")
    for t in report["targets"]:
        v = t["value"]
        print(f"  {'MET   ' if t['met'] else 'MISSED'}  {t['target']}: {f(v, 2)}"
              + (f" (baseline {f(t['baseline'], 2)})" if "baseline" in t else ""))
    c = report["code"]
    print(f"\ncode: {c['commit']}..{c['commit_at_end']}"
          + (f" + uncommitted {c['uncommitted_runtime_changes']}"
             if c["uncommitted_runtime_changes"] else ""))
    print(f"JSON: {args.out}  ({report['elapsed_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
