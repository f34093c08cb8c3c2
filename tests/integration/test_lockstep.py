"""`swarm up` in lockstep: real processes, the paper's results, equal to `swarm sim`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import psutil
import pytest

from launcher.registry import ROLES
from swarm.analysis.metrics import summarize
from swarm.config.model import load_config
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory
from swarm.wire.cells import block, cell_of, cell_size

from ..conftest import CONFIGS
from .conftest import UpRun, variant


def _roles_of(pid: int) -> dict[str, list[int]]:
    """Role name -> PIDs among the launcher's descendants, read from their command lines."""
    by_module = {spec.module: spec.name for spec in ROLES}
    roles: dict[str, list[int]] = {}
    for p in psutil.Process(pid).children(recursive=True):
        cmd = p.cmdline()
        if "-m" in cmd and cmd[cmd.index("-m") + 1] in by_module:
            role = by_module[cmd[cmd.index("-m") + 1]]
            name = f"agent {cmd[cmd.index('--id') + 1]}" if role == "agent" else role
            roles.setdefault(name, []).append(p.pid)
    return roles


def test_two_leaders_is_one_process_per_robot_and_settles(tmp_path: Path, up_runs: list[UpRun]):
    cfg_path = CONFIGS / "two_leaders.toml"
    run = UpRun(cfg_path, tmp_path / "run")
    up_runs.append(run)
    run.wait_for(r"^all 6 roles live")
    roles = _roles_of(run.proc.pid)
    assert sorted(roles) == ["agent 1", "agent 2", "agent 3", "leader", "recorder", "world"]
    pids = [p for ps in roles.values() for p in ps]
    assert all(len(ps) == 1 for ps in roles.values())
    assert len(set(pids)) == 6 and run.proc.pid not in pids

    assert run.finish() == 0, run.output
    assert "settled into the band at t =" in run.output and "never" not in run.output
    traj = Trajectory.load(run.out / "trajectory.npz")
    s = summarize(traj)
    assert s.settle_time is not None and s.min_distance > s.c
    assert s.orientation_error is not None and s.orientation_error[0] < np.radians(15)
    # The contract: a lockstep run gives the single-process simulation's poses.
    ref = simulate(load_config(cfg_path))
    np.testing.assert_array_equal(traj.poses, ref.poses)  # bit for bit
    np.testing.assert_array_equal(traj.leaders, ref.leaders)
    assert (run.out / "log.mcap").stat().st_size > 0


def _crossings(traj: Trajectory) -> tuple[int, int]:
    """(cell-edge crossings, neighbour-set switches) over the run."""
    cfg = traj.config
    s = cell_size(cfg.potential.R_s, cfg.robot.max_speed, cfg.run.dt)
    cells = np.floor(traj.poses[..., :2] / s)
    crossings = int((cells[1:] != cells[:-1]).any(axis=-1).sum())
    xy = traj.poses[..., :2]
    d = np.sqrt(((xy[:, :, None] - xy[:, None, :]) ** 2).sum(-1))
    near = d < cfg.potential.R_s
    return crossings, int((near[1:] != near[:-1]).sum() // 2)


@pytest.mark.parametrize(("name", "duration"), [("one_leader.toml", 30.0), ("swarm12.toml", 25.0)])
def test_lockstep_equals_single_process_sim(tmp_path: Path, up_runs: list[UpRun], name: str,
                                            duration: float):
    cfg_path = variant(CONFIGS / name, tmp_path / name, run={"duration": duration})
    run = UpRun(cfg_path, tmp_path / "run", "--no-record")
    up_runs.append(run)
    assert run.finish() == 0, run.output
    traj = Trajectory.load(run.out / "trajectory.npz")
    ref = simulate(load_config(cfg_path))
    assert traj.poses.shape == ref.poses.shape
    np.testing.assert_array_equal(traj.poses, ref.poses)  # bit for bit
    if name == "swarm12.toml":
        crossings, switches = _crossings(ref)
        assert crossings > 0 and switches > 0, "the swarm config must exercise both"
    assert "missed_deadline" not in run.output


def test_subscriptions_follow_Rs(tmp_path: Path, up_runs: list[UpRun]):
    """Two groups far apart: no pose crosses, and the router sees only block subscriptions."""
    cfg_path = variant(CONFIGS / "two_groups.toml", tmp_path / "g.toml", run={"duration": 15.0})
    cfg = load_config(cfg_path)
    run = UpRun(cfg_path, tmp_path / "run", "--no-record")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    statuses: dict[int, dict] = {}

    def on_status(sample):
        m = json.loads(sample.payload.to_bytes())
        statuses[m["id"]] = m

    sub = run.session.declare_subscriber(run.keys.status("*"), on_status)
    run.wait_tick(1000)
    # Zenoh's own view: the router's admin space lists every subscriber and its session.
    declared: dict[str, set[tuple[int, int]]] = {}
    prefix = f"/router/subscriber/{run.keys.root}/pose/"
    for reply in run.session.get(f"@/*/router/subscriber/{run.keys.root}/pose/**", timeout=5.0):
        key = str(reply.ok.key_expr)
        cx, cy = key.split(prefix, 1)[1].split("/")[:2]
        for zid in json.loads(reply.ok.payload.to_bytes())["clients"]:
            declared.setdefault(zid, set()).add((int(cx), int(cy)))
    sub.undeclare()
    assert run.finish() == 0, run.output

    traj = Trajectory.load(run.out / "trajectory.npz")
    s = cell_size(cfg.potential.R_s, cfg.robot.max_speed, cfg.run.dt)
    ids = traj.robot_ids.tolist()
    visited = {rid: {cell_of(x, y, s) for x, y in traj.poses[:, ids.index(rid), :2]} for rid in ids}
    half = len(ids) // 2
    groups = [set(ids[:half]), set(ids[half:])]
    assert len(statuses) == len(ids) and len(declared) == len(ids)
    for rid, st in statuses.items():
        mine = groups[0] if rid in groups[0] else groups[1]
        heard = {int(r["id"]) for r in st["received"]}
        assert heard and heard <= mine - {rid}, f"robot {rid} heard {heard}"
        cells = declared[st["zid"]]
        allowed = set().union(*(block(c) for c in visited[rid]))
        assert cells <= allowed and len(cells) <= 18, (rid, cells)
        foreign = set().union(*(visited[j] for j in set(ids) - mine))
        assert not cells & foreign, (rid, cells & foreign)
