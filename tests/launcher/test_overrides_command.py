"""--set, --seed, --duration on swarm check, sim and up: validated as the file is, one line
per problem, recorded in the .npz; a role given other overrides than its launcher's refuses."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from swarm.config.overrides import file_digest, parse_override

ROOT = Path(__file__).resolve().parents[2]
SWARM = [sys.executable, "-m", "launcher.cli"]
ONE = ROOT / "configs" / "one_leader.toml"


def _swarm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*SWARM, *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=300)


def test_sim_records_the_overrides_in_the_npz(tmp_path: Path):
    out = tmp_path / "x.npz"
    done = _swarm("sim", str(ONE), "--set", "formation.k_a=2", "--seed", "5", "--duration",
                  "0.5", "-o", str(out), "--no-progress")
    assert done.returncode == 0, done.stderr
    with np.load(out) as z:
        assert z["overrides"].tolist() == ["formation.k_a=2", "run.seed=5", "run.duration=0.5"]
        assert '"k_a":2.0' in str(z["config_json"]) and len(z["t"]) == 51
        assert "theta = 0 points along +y" in str(z["theta"])


@pytest.mark.parametrize("command", ["check", "sim", "up"])
@pytest.mark.parametrize(("args", "line"), [
    (["--set", "potential.c=200"], "error: --set potential.c=200: potential.c: must be < r_d"),
    (["--set", "formation.k_a=x"], "error: --set formation.k_a=\"x\": formation.k_a: Input should "
                                   "be a valid number"),
    (["--seed", "1", "--set", "run.seed=2"], "error: run.seed: set twice"),
])
def test_a_bad_override_is_one_line_and_nothing_runs(tmp_path: Path, command: str,
                                                     args: list[str], line: str):
    out = ["-o", str(tmp_path / "x.npz")] if command == "sim" else (
        ["--out", str(tmp_path / "run")] if command == "up" else [])
    done = _swarm(command, str(ONE), *args, *out)
    assert done.returncode == 1
    assert done.stderr.startswith(line) and done.stderr.count("\n") == 1, done.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["check", "sim", "up"])
def test_a_wrong_option_prints_the_subcommands_usage(command: str):
    for args in (["--set", "nonsense"], ["--bogus"]):
        done = _swarm(command, str(ONE), *args)
        assert done.returncode == 2
        assert done.stderr.startswith(f"usage: swarm {command} "), done.stderr
        assert f"swarm {command}: error: " in done.stderr


def test_check_says_what_was_set():
    done = _swarm("check", str(ONE), "--set", "formation.k_a=2", "--duration", "5")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"{ONE} --set formation.k_a=2 --set run.duration=5.0: ok "
                                  "(3 robots, 1 virtual leaders, 500 ticks")


def test_a_role_refuses_overrides_its_launcher_did_not_check():
    data = ONE.read_bytes()
    checked = file_digest(data, [parse_override("formation.k_a=2")])
    done = subprocess.run(
        [sys.executable, "-m", "agents", str(ONE), "--config-sha256", checked, "--set",
         "formation.k_a=3", "--connect", "tcp/127.0.0.1:9", "--run-id", "t1", "--id", "1"],
        capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 1
    assert "not the config that was checked" in done.stderr and done.stderr.count("\n") == 1


def test_a_run_across_hosts_is_made_for_its_overrides(tmp_path: Path):
    made = _swarm("secrets", str(ONE), "--run-id", "lab1", "-o", str(tmp_path / "s"),
                  "--set", "formation.k_a=2")
    assert made.returncode == 0, made.stderr
    data = ONE.read_bytes()
    digest = file_digest(data, [parse_override("formation.k_a=2")])
    assert (tmp_path / "s" / "config.sha256").read_text().split()[0] == digest
    # a router (or a launcher) of the run with other overrides, or none, is refused
    for args in (["--set", "formation.k_a=3"], []):
        done = _swarm("router", str(ONE), "--listen", "tcp/127.0.0.1:9", "--run-id", "lab1",
                      "--secrets", str(tmp_path / "s"), *args)
        assert done.returncode == 1
        assert "not the config the run's files were made for" in done.stderr, done.stderr
