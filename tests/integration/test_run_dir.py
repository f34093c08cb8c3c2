"""One writer per run directory (issue 28, finding 1): a run holds its ``--out`` for its
whole life, and a second ``swarm up`` on it — with or without ``--overwrite`` — is refused
with one line naming the running run, touching nothing; the first run's log is whole."""

from __future__ import annotations

import fcntl
import os
import signal
import threading
from pathlib import Path

import psutil
import pytest

from runlog.logfile import read_log

from ..conftest import CONFIGS, swarm
from .conftest import UpRun, variant


def _running(p: psutil.Process) -> bool:
    try:
        return p.status() != psutil.STATUS_ZOMBIE  # a zombie has exited (its files closed)
    except psutil.NoSuchProcess:
        return False


def _tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


@pytest.mark.slow
def test_a_second_up_on_a_running_directory_is_refused_and_the_first_run_is_whole(
        tmp_path: Path, up_runs: list[UpRun]) -> None:
    first = variant(CONFIGS / "two_leaders.toml", tmp_path / "a.toml", run={"duration": 120.0})
    other = variant(CONFIGS / "two_leaders.toml", tmp_path / "c.toml", run={"duration": 2.0})
    out = tmp_path / "exp1"
    run = UpRun(first, out)
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    files = _tree(out)
    for extra in (["--overwrite"], [], ["--run-id", run.run_id, "--overwrite"]):
        second = swarm("up", str(other), "--out", str(out), "--no-progress", *extra)
        assert second.returncode == 1, second.stdout + second.stderr
        assert second.stdout == "" and "Traceback" not in second.stderr
        line, = second.stderr.splitlines()
        assert line.startswith(f"error: --out {out}: in use by run {run.run_id} "), line
        assert "a.toml" in line and f"pid {run.proc.pid}" in line, line
    assert _tree(out) <= files | {"log.mcap"}  # nothing of the second run's
    assert run.finish() == 0, run.output
    log = read_log(out / "log.mcap")
    assert log.finished
    assert log.metadata["swarm.recording"]["run_id"] == run.run_id
    verify = swarm("replay", "--verify", str(out / "log.mcap"))
    assert verify.returncode == 0, verify.stdout + verify.stderr
    assert "of 12000 present once and match" in verify.stdout
    # The run has ended: the directory is free, and --overwrite replaces it.
    again = swarm("up", str(other), "--out", str(out), "--no-progress", "--overwrite")
    assert again.returncode == 0, again.stdout + again.stderr


@pytest.mark.slow
def test_the_lock_outlives_a_killed_launcher_until_its_last_role_ends(
        tmp_path: Path, up_runs: list[UpRun]) -> None:
    """SIGKILL of the launcher: the kernel ends the roles (the recorder by SIGTERM, so it still
    finishes its log); the directory is held until the last of them has exited, then free."""
    cfg = variant(CONFIGS / "two_leaders.toml", tmp_path / "a.toml", run={"duration": 60.0})
    out = tmp_path / "run"
    run = UpRun(cfg, out)
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    roles = psutil.Process(run.proc.pid).children()
    assert len(roles) == 6
    fd = os.open(out / "lock", os.O_RDONLY)
    try:
        with pytest.raises(BlockingIOError):
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.kill(run.proc.pid, signal.SIGKILL)
        assert run.finish() == -signal.SIGKILL
        freed = threading.Event()

        def wait_free() -> None:
            fcntl.flock(fd, fcntl.LOCK_EX)  # blocks until every holder is gone
            freed.set()

        threading.Thread(target=wait_free, daemon=True).start()
        assert freed.wait(60), "the run directory is still held a minute after its launcher died"
        # nothing of the run holds it any more (a process's files close just before it ends)
        _, alive = psutil.wait_procs(roles, timeout=10)
        assert not [p for p in alive if _running(p)]
    finally:
        os.close(fd)
    assert read_log(out / "log.mcap").footer  # the recorder finished it after the launcher died
    again = swarm("up", str(variant(CONFIGS / "two_leaders.toml", tmp_path / "c.toml",
                                     run={"duration": 1.0})),
                   "--out", str(out), "--no-progress", "--overwrite")
    assert again.returncode == 0, again.stdout + again.stderr
