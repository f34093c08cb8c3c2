"""`swarm acl`: the run's rules as a config a standalone zenohd accepts."""

from __future__ import annotations

import json
import subprocess

import zenoh

from bus.access import acl
from launcher.registry import ROLES
from launcher.secrets import LAUNCHER, OBSERVER
from swarm.config.model import load_config

from ..conftest import CONFIGS, SWARM

CONFIG = CONFIGS / "two_leaders.toml"


def test_swarm_acl_prints_the_routers_rules_for_every_role_of_the_config():
    out = subprocess.run([*SWARM, "acl", str(CONFIG), "--run-id", "lab1"],
                         capture_output=True, text=True, check=True)
    body = "\n".join(ln for ln in out.stdout.splitlines() if not ln.startswith("//"))
    doc = json.loads(body)
    cfg = load_config(CONFIG)
    members = [("recorder", 0), ("live", 0), ("leader", 0), ("agent", 1), ("agent", 2),
               ("agent", 3), ("world", 0), LAUNCHER, OBSERVER]
    assert [m for s in ROLES for m in ((s.name, i) for i in s.ids(cfg))] + [LAUNCHER, OBSERVER] \
        == members
    profiles = {"live": "recorder"}  # the launcher takes its own profile
    assert doc == {"mode": "router", "access_control": acl(cfg, "lab1", members, profiles)}
    parsed = json.loads(zenoh.Config.from_json5(out.stdout).get_json("access_control"))
    # What zenohd -c reads: the same, with Zenoh's defaults filled in (None) where unset.
    for part in ("rules", "subjects", "policies"):
        assert [{k: v for k, v in item.items() if v is not None} for item in parsed[part]] \
            == doc["access_control"][part]


def test_swarm_acl_refuses_a_run_id_that_would_escape_the_run():
    out = subprocess.run([*SWARM, "acl", str(CONFIG), "--run-id", "*"], capture_output=True,
                         text=True)
    # A usage error at the argument's edge, as for every command taking --run-id.
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "argument --run-id: run id '*': must be one key chunk" in out.stderr.splitlines()[-1]
