"""Every role runs the config that was checked (issue 28, finding 2): a role whose config's
bytes are not the checked ones refuses to join, in one line naming itself; across hosts the
digest ``swarm secrets`` recorded is the run's, and a host or role with another is refused."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import pytest

from ..conftest import CONFIGS


def _run(cwd: Path, *cmd: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, *cmd], cwd=cwd, capture_output=True, text=True,
                          timeout=120)


def _one_error(done: subprocess.CompletedProcess[str], *parts: str) -> str:
    assert done.returncode == 1, done.stdout + done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    line, = done.stderr.splitlines()
    assert line.startswith("error: ") and all(p in line for p in parts), line
    return line


@pytest.fixture
def configs(tmp_path: Path) -> tuple[Path, Path]:
    """The run's config and the same with one gain changed, as an edit would leave it."""
    a = tmp_path / "a.toml"
    a.write_text((CONFIGS / "two_leaders.toml").read_text())
    b = tmp_path / "b.toml"
    b.write_text(a.read_text().replace("k_g = 6000.0", "k_g = 60.0"))
    return a, b


def test_a_role_given_the_checked_configs_digest_refuses_other_bytes(
        tmp_path: Path, configs: tuple[Path, Path]) -> None:
    a, b = configs
    digest = hashlib.sha256(a.read_bytes()).hexdigest()
    done = _run(tmp_path, "-m", "agents", str(b), "--config-sha256", digest,
                "--connect", "tcp/127.0.0.1:9", "--run-id", "r1", "--id", "1")
    _one_error(done, "agent 1", str(b), "not the config that was checked", digest[:16])


def test_across_hosts_a_config_other_than_the_runs_is_refused_by_launcher_and_role(
        tmp_path: Path, configs: tuple[Path, Path]) -> None:
    a, b = configs
    made = _run(tmp_path, "-m", "launcher.cli", "secrets", str(a), "--run-id", "lab1",
                "-o", "secrets")
    assert made.returncode == 0, made.stderr
    digest = hashlib.sha256(a.read_bytes()).hexdigest()
    assert (tmp_path / "secrets" / "config.sha256").read_text().split()[0] == digest
    host = _run(tmp_path, "-m", "launcher.cli", "up", str(b), "--roles", "agent:1",
                "--connect", "tcp/127.0.0.1:9", "--run-id", "lab1", "--secrets", "secrets",
                "--no-progress")
    _one_error(host, str(b), "not the config the run's files were made for")
    assert not (tmp_path / "runs").exists()  # nothing started, nothing made
    role = _run(tmp_path, "-m", "agents", str(b), "--credentials", "secrets/agent-1.json",
                "--connect", "tcp/127.0.0.1:9", "--run-id", "lab1", "--id", "1")
    _one_error(role, "agent 1", "not the config that was checked")
    router = _run(tmp_path, "-m", "launcher.cli", "router", str(b), "--listen",
                  "tcp/127.0.0.1:9", "--run-id", "lab1", "--secrets", "secrets")
    _one_error(router, "router", str(b), "not the config the run's files were made for")


def test_across_hosts_another_controller_source_under_the_same_name_is_refused(
        tmp_path: Path) -> None:
    """The config names ``law.py``; a host whose ``law.py`` is another file is another run:
    its launcher and its roles refuse, one line each, though the config's bytes are the
    run's."""
    (tmp_path / "law.py").write_text("def control(robot, neighbours, reference, params):\n"
                                     "    return 1.0, 0.0\n")
    a = tmp_path / "a.toml"
    a.write_text((CONFIGS / "two_leaders.toml").read_text()
                 + '\n[controller]\nfunction = "law.py:control"\n')
    made = _run(tmp_path, "-m", "launcher.cli", "secrets", str(a), "--run-id", "lab1",
                "-o", "secrets")
    assert made.returncode == 0, made.stderr
    digest = (tmp_path / "secrets" / "config.sha256").read_text().split()[0]
    assert digest != hashlib.sha256(a.read_bytes()).hexdigest()  # the source joins it
    (tmp_path / "law.py").write_text("def control(robot, neighbours, reference, params):\n"
                                     "    return 2.0, 0.0\n")
    host = _run(tmp_path, "-m", "launcher.cli", "up", str(a), "--roles", "agent:1",
                "--connect", "tcp/127.0.0.1:9", "--run-id", "lab1", "--secrets", "secrets",
                "--no-progress")
    _one_error(host, str(a), "not the config the run's files were made for")
    role = _run(tmp_path, "-m", "agents", str(a), "--credentials", "secrets/agent-1.json",
                "--connect", "tcp/127.0.0.1:9", "--run-id", "lab1", "--id", "1")
    _one_error(role, "agent 1", "not the config that was checked",
               "with the source of controller law.py:control")
