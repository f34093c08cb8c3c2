"""Adding a role is one package plus one registry entry: a bridge replaces the world.

``swarm up``'s launcher is run in-process with the registry's roles, the world's entry
swapped for one of the bridge package of tests/simworld/bridge (which states the access
rights it needs: the world's); every role is a real process on a
real Zenoh router. The run's trajectory is then exactly the bridge's Euler steps of the
commands the agents sent, not the simulated world's arcs.
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from launcher.registry import ROLES
from launcher.up import UpOptions, up
from swarm.config.model import load_config
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory

from ..conftest import CONFIGS, ROOT
from ..integration.conftest import variant


def test_a_bridge_role_stands_in_for_the_world(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]):
    monkeypatch.setenv("PYTHONPATH", str(ROOT))  # the bridge package lives under tests/
    cfg_path = variant(CONFIGS / "one_leader.toml", tmp_path / "b.toml", run={"duration": 2.0})
    cfg = load_config(cfg_path)
    # The bridge's entry, its rights stated: it publishes what the world publishes. (The world
    # has one entry per plant, for the config's plant kind; both become the bridge.)
    roles = [replace(r, name="bridge", module="tests.simworld.bridge", rights="world")
             if r.clock else r for r in ROLES]
    assert [r.name for r in roles] == ["recorder", "live", "leader", "agent", "bridge", "bridge"]
    code = up(cfg, UpOptions(config_path=cfg_path, out_dir=tmp_path / "run", progress=False),
              roles)
    out = capsys.readouterr()
    assert code == 0, out.out + out.err
    assert re.search(r"all 6 roles live", out.out)

    traj = Trajectory.load(tmp_path / "run" / "trajectory.npz")
    assert len(traj.t) == cfg.steps + 1
    q, dt = traj.poses, cfg.run.dt
    th = q[:-1, :, 2]
    euler = q[:-1] + dt * np.stack(
        [-traj.u * np.sin(th), traj.u * np.cos(th), traj.omega], axis=-1)
    np.testing.assert_array_equal(q[1:], euler)
    # ... which is not what the simulated world would have done.
    assert np.abs(q - simulate(cfg).poses).max() > 1e-6

