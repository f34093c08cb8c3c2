"""A run that loses a role ends or goes on, never crawls; a role that fails says why.

Real `swarm up` process trees. The leader is vital (launcher.registry): when it is killed,
the run stops at once with exit 1, instead of the agents waiting one `[lockstep] deadline`
per tick for a reference that never comes.
"""

from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path

from bus.session import free_port
from swarm.wire.keys import new_run_id

from ..conftest import CONFIGS, ROOT
from .conftest import UpRun, variant


def test_a_killed_leader_stops_the_run_at_once(tmp_path: Path, up_runs: list[UpRun]):
    # 20 s at 100 ticks/s; the leader is killed at 1 s. Crawling at one tick per deadline,
    # the 1900 ticks left would take over an hour; the run must end within seconds.
    cfg = variant(CONFIGS / "two_leaders.toml", tmp_path / "k.toml", run={"duration": 20.0},
                  tables='[[faults]]\nat = 1.0\nkind = "kill"\ntarget = "leader:0"\n')
    run = UpRun(cfg, tmp_path / "run", "--no-record")
    up_runs.append(run)
    run.wait_for(r"^all \d+ roles live")
    run.wait_for(r"^error: leader \(pid \d+\) was killed by SIGKILL")
    killed = time.monotonic()
    assert run.finish(timeout=60) == 1, run.output
    assert time.monotonic() - killed < 30, run.output
    assert "error: the leader failed: run stopped" in run.output, run.output
    ended = re.search(r"run ended at tick (\d+) of 2000", run.output)
    assert ended and int(ended.group(1)) < 2000, run.output


def test_a_role_that_fails_to_start_says_why_in_swarm_ups_output(tmp_path: Path,
                                                                 up_runs: list[UpRun]):
    """The recorder cannot open its log (a directory is in the way, as a full disk or a
    read-only mount would stop it): its own last error line is in what `swarm up` prints."""
    cfg = variant(CONFIGS / "two_leaders.toml", tmp_path / "k.toml", run={"duration": 1.0})
    out = tmp_path / "run"
    (out / "log.mcap").mkdir(parents=True)
    done = subprocess.run([sys.executable, "-m", "launcher.cli", "up", str(cfg), "--out",
                           str(out), "--overwrite", "--no-progress"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 1, done.stdout + done.stderr
    why = (out / "roles" / "recorder.log").read_text().strip().splitlines()[-1]
    assert why.startswith("error: ") and "log.mcap" in why, why
    reported = [ln for ln in done.stderr.splitlines() if ln.startswith("error: recorder (pid")]
    assert reported and f": {why.removeprefix('error: ')} (its output: " in reported[0], (
        done.stderr)


def test_a_leader_lost_on_another_host_stops_the_run_there_too(tmp_path: Path):
    """Two launchers on a standalone router, as on two hosts: the leader (with the agents)
    on one, the world and the recorder on the other. The leader's own launcher sees it die;
    the world's sees its liveliness token go, and stops its part of the run with exit 1."""
    cfg = variant(CONFIGS / "two_leaders.toml", tmp_path / "k.toml", run={"duration": 20.0},
                  tables='[[faults]]\nat = 1.0\nkind = "kill"\ntarget = "leader:0"\n')
    rid, secrets, endpoint = new_run_id(), tmp_path / "secrets", f"tcp/127.0.0.1:{free_port()}"
    swarm = [sys.executable, "-m", "launcher.cli"]
    subprocess.run([*swarm, "secrets", str(cfg), "--run-id", rid, "-o", str(secrets)],
                   check=True, capture_output=True, cwd=ROOT, timeout=60)
    common = ["--connect", endpoint, "--run-id", rid, "--secrets", str(secrets),
              "--no-progress"]
    procs = [subprocess.Popen([*swarm, "router", str(cfg), "--listen", endpoint, "--run-id", rid,
                               "--secrets", str(secrets)], stdout=subprocess.PIPE, text=True,
                              cwd=ROOT)]
    try:
        assert procs[0].stdout is not None
        assert procs[0].stdout.readline().startswith(f"router: run {rid}")
        for host, roles in (("robots", "leader,agent:1-3"), ("base", "world,recorder")):
            procs.append(subprocess.Popen(
                [*swarm, "up", str(cfg), "--roles", roles, *common, "--out", str(tmp_path / host)],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT))
        out, err = procs[2].communicate(timeout=120)
        assert procs[2].returncode == 1, out + err
        assert "error: the leader left the run" in err, out + err
        # Stopped there, or (its robots gone too, nothing left to wait for) the world's clock
        # ran out at once: either way the robots were driven for a fraction of the run.
        driven = re.search(r"3 robots, ([\d.]+) s simulated", out)
        assert driven and float(driven.group(1)) < 20.0, out + err
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
                p.wait(timeout=30)
