"""``swarm up``'s plan: each member's whole command line, built from the typed role command
line and its spec, with the run's trajectory given to exactly one member."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from bus.cmdline import RoleArgs
from launcher.plan import RunPlan, UpOptions
from launcher.registry import ROLES
from launcher.secrets import credentials_file
from swarm.config.model import load_config

from ..conftest import CONFIGS


def _parse(cmd: list[str]) -> tuple[RoleArgs, list[str]]:
    p = argparse.ArgumentParser()
    RoleArgs.add_arguments(p, session=True)
    ns, rest = p.parse_known_args(cmd[3:])  # after python -m <module>
    return RoleArgs.of(ns), rest


def _plan(tmp_path: Path, **opts: object) -> RunPlan:
    path = CONFIGS / "two_leaders.toml"
    return RunPlan(load_config(path), UpOptions(config_path=path, out_dir=tmp_path, run_id="t1",
                                                **opts), ROLES)  # type: ignore[arg-type]


@pytest.mark.parametrize("record", [True, False], ids=["recording", "not-recording"])
def test_every_member_joins_the_one_run_and_one_keeps_its_trajectory(tmp_path: Path,
                                                                     record: bool) -> None:
    plan = _plan(tmp_path, record=record)
    keepers = []
    for spec, i in plan.plan:
        cmd = plan.command(spec, i)
        assert cmd[1:3] == ["-m", spec.module]
        args, own = _parse(cmd)
        assert (args.input, args.endpoint, args.run_id, args.id) == (
            str(plan.config), plan.endpoint, "t1", i)
        assert args.death_signal is spec.death_signal
        if spec.clock:  # one host: the clock is the router, the others wait for it
            assert args.router == str(plan.router_file) and args.credentials is None
            awaited = own[own.index("--await") + 1]
            assert "agent" not in awaited and "launcher:0" in awaited
        else:
            assert args.router is None and args.connect_timeout == 60.0
            assert args.credentials == str(credentials_file(plan.secrets, (spec.name, i)))
        if "--trajectory" in own:
            assert own[own.index("--trajectory") + 1] == str(plan.traj_path)
            keepers.append((spec.name, i))
    assert keepers == [plan.keeper] == [("recorder", 0) if record else ("world", 0)]


def test_with_certificates_a_member_proves_itself_by_them(tmp_path: Path) -> None:
    plan = _plan(tmp_path, certs_dir=tmp_path / "certs")
    args, _ = _parse(plan.command(*next((s, i) for s, i in plan.plan if s.name == "agent")))
    assert (args.certs, args.credentials) == (str(tmp_path / "certs"), None)
    assert plan.endpoint.startswith("tls/")
