"""Every role runs the config that was checked (issue 28, finding 2): the config file edited
while ``swarm up`` starts its roles changes nothing of the run; its log records the bytes
the launcher checked, and every command verifies against them."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from runlog.logfile import read_log
from runlog.readback import config_of

from ..conftest import CONFIGS, ROOT
from .conftest import variant


@pytest.mark.slow
def test_a_config_edited_while_the_roles_start_is_not_what_they_run(tmp_path: Path) -> None:
    cfg = variant(CONFIGS / "two_leaders.toml", tmp_path / "x.toml", run={"duration": 5.0})
    checked = cfg.read_bytes()
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "launcher.cli", "up", str(cfg), "--out",
                             str(out), "--no-progress"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    launcher = psutil.Process(proc.pid)
    until = time.monotonic() + 60
    while not launcher.children() and proc.poll() is None and time.monotonic() < until:
        time.sleep(0.005)  # the edit lands as the first role starts, before it reads a config
    cfg.write_bytes(checked.replace(b"k_g = 6000.0", b"k_g = 60.0"))
    stdout, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, stdout
    log = read_log(out / "log.mcap")
    assert config_of(log).formation.k_g == 6000.0
    assert log.attachment("config.toml") == checked
    assert (out / "config.toml").read_bytes() == checked  # the roles' copy
    verify = subprocess.run([sys.executable, "-m", "launcher.cli", "replay", "--verify",
                             str(out / "log.mcap")], cwd=ROOT, capture_output=True, text=True,
                            timeout=300)
    assert verify.returncode == 0, verify.stdout + verify.stderr
