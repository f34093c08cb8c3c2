"""A log cut before the run's end is INCOMPLETE, never a divergence (issue 28, finding 3).

A lockstep tick's messages come state, references, poses, commands: a recorder killed (or a
file cut) mid-tick leaves a tick with its states and some of its commands. Those missing
commands are the cut, exit 3; a command missing earlier is still a divergence, exit 1.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

from runlog.logfile import read_log
from runlog.verify import verify_log
from swarm.wire.messages import RobotState, WheelCommand

from ..conftest import ROOT
from .conftest import Scenario, write_log


def _verify(path: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["swarm", "replay", "--verify", str(path)], capture_output=True,
                          text=True, cwd=ROOT, timeout=180)


def _cut_after_first_command(sc: Scenario, tick: int) -> list:
    """The scenario's messages up to robot 1's command of ``tick`` (its others not sent)."""
    out = []
    for topic, msg in sc.messages:
        out.append((topic, msg))
        if isinstance(msg, WheelCommand) and msg.tick == tick:
            return out
    raise AssertionError(f"no command at tick {tick}")


def test_a_log_cut_mid_tick_is_incomplete_exit_3(scenario: Scenario, tmp_path: Path) -> None:
    msgs = _cut_after_first_command(scenario, 100)
    log = write_log(tmp_path / "cut.mcap", scenario, msgs)
    res = verify_log(read_log(log), scenario.cfg)
    assert res.divergences == []
    assert res.cut_from == 100 and res.cut == 2  # robots 2 and 3's commands of tick 100
    out = _verify(log)
    assert out.returncode == 3, out.stdout + out.stderr
    assert out.stdout.startswith("INCOMPLETE: ") and "DIVERGENCE" not in out.stdout
    assert "2 commands of its last ticks (from tick 100) are cut off" in out.stdout


def test_a_cut_log_still_names_a_command_missing_before_the_cut(scenario: Scenario,
                                                               tmp_path: Path) -> None:
    msgs = [(t, m) for t, m in _cut_after_first_command(scenario, 100)
            if not (isinstance(m, WheelCommand) and m.tick == 30 and m.id == 2)]
    log = write_log(tmp_path / "cut.mcap", scenario, msgs)
    out = _verify(log)
    assert out.returncode == 1, out.stdout + out.stderr
    assert out.stdout.startswith("DIVERGENCE: first at robot 2, tick 30: command missing")


def test_a_log_cut_between_a_tick_s_states_and_its_poses(scenario: Scenario,
                                                        tmp_path: Path) -> None:
    """States of tick 100 but none of its poses: nothing of tick 100 is judged."""
    msgs = []
    for topic, msg in scenario.messages:
        msgs.append((topic, msg))
        if isinstance(msg, RobotState) and msg.tick == 100 and msg.id == 3:
            break
    log = write_log(tmp_path / "cut.mcap", scenario, msgs)
    out = _verify(log)
    assert out.returncode == 3, out.stdout + out.stderr
    assert "DIVERGENCE" not in out.stdout
