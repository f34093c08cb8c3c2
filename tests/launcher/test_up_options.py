"""`swarm up` option combinations that cannot work are one error line, before anything starts."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from ..conftest import CONFIGS

CONFIG = CONFIGS / "two_leaders.toml"


@pytest.mark.parametrize(("args", "why"), [
    (["--insecure", "--connect", "tcp/127.0.0.1:9", "--run-id", "x"], "--insecure"),
    (["--connect", "tcp/127.0.0.1:9"], "--connect: a run on another host's router needs"),
    # A part of the run on this launcher's own router would wait for the rest for ever.
    (["--roles", "world"], "--roles: only with --connect"),
    (["--roles", "agent:9,bogus", "--connect", "tcp/127.0.0.1:9", "--run-id", "x",
      "--secrets", "secrets"],
     "--roles: agent:9, bogus:0 not in this run (its members: recorder:0, leader:0, agent:1,"),
    (["--roles", "recorder:1", "--connect", "tcp/127.0.0.1:9", "--run-id", "x",
      "--secrets", "secrets"], "--roles: recorder:1 not in this run"),
    (["--zenoh-config", "/nonexistent.json5"], "--zenoh-config /nonexistent.json5: zenoh config"),
])
def test_a_combination_that_cannot_work_is_one_line(tmp_path: Path, args: list[str], why: str):
    out = subprocess.run([sys.executable, "-m", "launcher.cli", "up", str(CONFIG), "--out",
                          str(tmp_path / "run"), *args], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 1
    assert out.stderr.count("\n") == 1 and why in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(("args", "why"), [
    (["--startup-timeout", "-1"], "argument --startup-timeout: -1 must be above 0"),
    (["--live", "99999"], "argument --live: 99999 is not a TCP port (0 to 65535)"),
])
def test_a_bad_option_value_is_a_usage_error(tmp_path: Path, args: list[str], why: str):
    out = subprocess.run([sys.executable, "-m", "launcher.cli", "up", str(CONFIG), "--out",
                          str(tmp_path / "run"), *args], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 2 and why in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "run").exists()


def test_a_zenoh_config_that_does_not_parse_is_one_line(tmp_path: Path):
    bad = tmp_path / "bad.json5"
    bad.write_text("{ not json\n")
    out = subprocess.run([sys.executable, "-m", "launcher.cli", "up", str(CONFIG), "--out",
                          str(tmp_path / "run"), "--zenoh-config", str(bad)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 1 and out.stderr.count("\n") == 1, out.stderr
    assert out.stderr.startswith(f"error: --zenoh-config {bad}: zenoh config:")
    assert ".rs:" not in out.stderr and not (tmp_path / "run").exists()
