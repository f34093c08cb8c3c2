"""Per-call costs in one process (µs), and the memory of a fresh interpreter per import set.

The micro figures are what the profile is read against: encoding and decoding a message,
the control step, the safety filter's cost per command (``[safety]``), the world step, a
publisher put, a round trip router -> process -> router for each way a received message can
reach the code that answers (``bench.bare echo``), and a thread hand-over through a
``threading.Condition``.
"""

from __future__ import annotations

import json
import math
import subprocess
import threading
import time
import timeit
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

from bus.cmdline import RoleArgs
from bus.link import Link
from bus.process import stop_escalating
from bus.session import free_port
from swarm.config.model import Config, load_config
from swarm.config.safety import SafetyConfig
from swarm.law.control import Reference, control_step, robot_command, safe_command, wheel_command
from swarm.law.controller import load_controller
from swarm.law.params import LawParams
from swarm.law.physics import step_robots
from swarm.law.safety import INTERVENED, PASSED
from swarm.wire.cells import must_wait
from swarm.wire.codec import decode, encode
from swarm.wire.messages import Pose, RobotState, WheelCommand

from .bare import ECHO_ALIVE, ECHO_BACK, ECHO_PING, HANDOFFS
from .harness import BARE, PY, ROOT, write_config
from .measure import pct
from .results import ImportMemory


def _us(fn: Callable[[], object], n: int = 3000) -> float:
    return 1e6 * min(timeit.repeat(fn, number=n, repeat=3)) / n


def _p50_us(seconds: list[float]) -> float:
    return float("nan") if (p50 := pct(seconds, 50)) is None else 1e6 * p50


def micro(work: Path) -> dict[str, float]:
    """Per-message costs, in this process, to read the profile against (µs per call)."""
    plan = (bc := write_config(work / "micro.toml", 50, spacing=200, duration=1, seed=5)).plan
    law = LawParams.of(bc.cfg)
    sb = encode(RobotState(id=3, tick=1234, t=12.34, x=123.456789, y=-98.7654321,
                           theta=1.2345678))
    wb = encode(WheelCommand(id=3, tick=1234, t=12.34, w_left=1.2345, w_right=-2.345, u=12.3,
                             omega=0.45, theta_d=1.1, neighbours=[1, 2, 4, 5]))
    d = json.loads(sb)
    out: dict[str, float] = {
        "decode RobotState (codec.decode)": _us(lambda: decode(RobotState, sb, "k")),
        "build + encode Pose (codec.encode)": _us(lambda: encode(Pose(
            id=3, tick=1, t=0.1, x=1.0, y=2.0, theta=0.3))),
        "build + encode WheelCommand": _us(lambda: encode(WheelCommand(
            id=3, tick=1, t=0.1, w_left=1.0, w_right=2.0, u=0.3, omega=0.1, theta_d=0.2,
            neighbours=[1, 2, 4]))),
        "decode WheelCommand": _us(lambda: decode(WheelCommand, wb, "k")),
        "json.loads RobotState bytes": _us(lambda: json.loads(sb)),
        "json.dumps same dict": _us(lambda: json.dumps(d).encode()),
    }
    rng = np.random.default_rng(0)

    def command(peers: list[tuple[float, float]]) -> tuple[float, float]:
        cmd = robot_command((0.0, 0.0, 0.3), peers, None, law)
        return wheel_command(cmd.u, cmd.omega, law.body)

    user = load_controller(load_config(ROOT / "configs" / "distance_formation.toml").controller)
    policy = load_controller(load_config(ROOT / "configs" / "policy.toml").controller)
    lead = Reference(50.0, 80.0, 0.2, 15.0, -0.05)
    for k in (2, 20):
        peers = [(float(x), float(y)) for x, y in rng.uniform(-400, 400, size=(k, 2))]
        out[f"robot_command + wheel_command, {k} peers"] = _us(partial(command, peers), 1000)
        out[f"control_step (+ WheelCommand), {k} peers"] = _us(
            partial(control_step, 0, 1, 0.01, (0.0, 0.0, 0.3), list(range(k)), peers, None,
                    law), 1000)
        posed = [(x, y, 0.0) for x, y in peers]
        out[f"control_step, a user's controller (examples/distance_formation), {k} peers"] = _us(
            partial(control_step, 1, 1, 0.01, (0.0, 0.0, 0.3), list(range(2, k + 2)), posed,
                    None, law, controller=user), 1000)
        out[f"control_step, the learned policy (examples/policy, an MLP), {k} peers"] = _us(
            partial(control_step, 1, 1, 0.01, (0.0, 0.0, 0.3), list(range(2, k + 2)), posed,
                    lead, law, controller=policy), 1000)
    out |= _safety_costs(bc.cfg.model_copy(update={"safety": SafetyConfig(radius=35.0)}), rng)
    known = {j: (float(x), float(y)) for j, (x, y) in enumerate(rng.uniform(-600, 600, (20, 2)))}
    out["must_wait, 20 known peers"] = _us(
        lambda: must_wait(0.0, 0.0, known, plan.R_s, plan.v_max, plan.dt))
    for n in (3, 50):
        poses, w = rng.uniform(0, 500, (n, 3)), rng.uniform(-20, 20, (n, 2))
        out[f"world step_robots, N={n}"] = _us(
            partial(step_robots, poses, w[:, 0], w[:, 1], law), 1000)
    out |= _zenoh_costs(sb)
    out["threading.Condition ping-pong (2 hand-overs), p50"] = _condition_ping_pong()
    return {k: round(v, 2) for k, v in out.items()}


def _safety_costs(cfg: Config, rng: np.random.Generator) -> dict[str, float]:
    """The safety filter per command (:func:`swarm.law.control.safe_command`): nothing near
    (each peer's distance checked), two neighbours closing in (rows built, the QP solved), and
    the control step with it."""
    law = LawParams.of(cfg)
    reach = math.sqrt(law.safety.reach2)
    xy = [(float(x), float(y)) for x, y in rng.uniform(-400, 400, size=(60, 2))
          if math.hypot(x, y) > reach][:20]
    far = [(x, y, th) for (x, y), th in
           zip(xy, rng.uniform(-math.pi, math.pi, len(xy)).tolist(), strict=True)]
    near = [(0.0, 50.0, math.pi), (30.0, 40.0, -2.0)]
    pose = (0.0, 0.0, 0.0)
    assert safe_command(70.0, 0.0, pose, near, law)[2] == INTERVENED
    assert safe_command(70.0, 0.0, pose, far, law)[2] == PASSED
    return {
        f"safety filter, {len(far)} peers none near (passes)": _us(
            partial(safe_command, 70.0, 0.0, pose, far, law), 1000),
        "safety filter, 2 neighbours closing in (QP solved)": _us(
            partial(safe_command, 70.0, 0.0, pose, near, law), 1000),
        f"control_step with [safety], {len(far)} peers none near": _us(
            partial(control_step, 0, 1, 0.01, pose, list(range(len(far))), far, None, law),
            1000),
    }


def _zenoh_costs(payload: bytes) -> dict[str, float]:
    """A put with no subscriber; then a round trip router (here) -> echo client (its own
    process) -> router, for each hand-over pattern."""
    ep = f"tcp/127.0.0.1:{free_port()}"
    with Link.open(mode="router", endpoint=ep) as router:
        pub = router.publisher("bench/micro/x", block=False)
        out = {"Link publisher put, 100 B, no subscriber": _us(lambda: pub.put(payload), 3000)}
        got = threading.Event()
        router.subscribe(ECHO_BACK, lambda key, b: got.set())
        ping = router.publisher(ECHO_PING, block=False)
        for handoff in HANDOFFS:
            echo = RoleArgs(endpoint=ep, run_id="-", input="-")
            child = subprocess.Popen([*BARE, "echo", *echo.argv(), "--handoff", handoff],
                                     stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, cwd=ROOT)
            try:  # the echo's token is declared after its subscriber
                router.await_tokens(ECHO_ALIVE, bool, 20)
                rtts: list[float] = []
                lost = 0
                while len(rtts) + lost < 2000 and lost <= 20:
                    got.clear()
                    t0 = time.perf_counter()
                    ping.put(payload)
                    if got.wait(0.5):
                        rtts.append(time.perf_counter() - t0)
                    else:
                        lost += 1
                key = f"round trip router->echo process->router, {handoff} hand-over, p50"
                out[key] = _p50_us(rtts)
            finally:
                stop_escalating([child])
                child.communicate()
    return out


def _condition_ping_pong(rounds: int = 3000) -> float:
    """A thread hand-over via threading.Condition, the hop every callback -> loop costs."""
    cond = threading.Condition()
    v = [0, 0]  # [sent, acknowledged]
    lat: list[float] = []

    def waiter() -> None:
        for i in range(1, rounds + 1):
            with cond:
                while v[0] < i:
                    cond.wait()
                v[1] = i
                cond.notify_all()

    th = threading.Thread(target=waiter)
    th.start()
    for i in range(1, rounds + 1):
        t0 = time.perf_counter()
        with cond:
            v[0] = i
            cond.notify_all()
            while v[1] < i:
                cond.wait()
        lat.append(time.perf_counter() - t0)
    th.join()
    return _p50_us(lat)


IMPORT_SETS = {
    "python + psutil": "",
    "+ zenoh": "import zenoh",
    "+ zenoh, numpy": "import zenoh, numpy",
    "+ zenoh, pydantic (one model built)": "import zenoh, pydantic\n"
        "class M(pydantic.BaseModel):\n    a: int",
    "+ zenoh, msgspec": "import zenoh, msgspec",
    # the key as the README and earlier results name it (the modules are now swarm.wire.messages
    # and swarm.config.model)
    "+ zenoh, swarm.messages (msgspec; pydantic via swarm.config)":
        "import zenoh, swarm.wire.messages",
    "agent role imports (agents.agent)": "import zenoh, agents.agent",
    "+ an open client session (no router)": "import zenoh, agents.agent; "
        "c = zenoh.Config(); c.insert_json5('mode', '\"peer\"'); "
        "c.insert_json5('scouting/multicast/enabled', 'false'); s = zenoh.open(c)",
    "bare baseline imports (bench.bare)": "import bench.bare",
}


def import_memory() -> dict[str, ImportMemory]:
    """RSS / USS (MB) of a fresh interpreter after each import set, as an agent starts."""
    out = {}
    for name, code in IMPORT_SETS.items():
        prog = (f"import psutil\n{code}\nm = psutil.Process().memory_full_info()\n"
                "print(m.rss / 2**20, m.uss / 2**20)")
        p = subprocess.run([PY, "-c", prog], capture_output=True, text=True, cwd=ROOT,
                           timeout=60)
        try:
            rss, uss = (float(x) for x in p.stdout.split())
            out[name] = ImportMemory(rss_mb=round(rss, 1), uss_mb=round(uss, 1))
        except ValueError:
            out[name] = ImportMemory(error=p.stderr[-300:])
    return out
