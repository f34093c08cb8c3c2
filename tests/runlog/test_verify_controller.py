"""``swarm replay --verify`` of a run with a user controller, on logs written offline: it
finds the controller from the log, recomputes its commands, calls one that is not a pure
function of its inputs what it is, and refuses another source under the same name."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from swarm.config.model import read_config
from swarm.sim.run import simulate
from swarm.wire.keys import TOPICS
from swarm.wire.messages import Event, EventKind, Message
from tests.synthetic import runtime_messages

from .conftest import ROOT, Scenario, short_config, write_log

_PURE = '''
PARAMS = {"k": 0.5}

def control(robot, neighbours, reference, params):
    return params["k"] * len(neighbours), 0.1 * robot.theta, {"n": float(len(neighbours))}
'''
_IMPURE = '''
CALLS = [0]

def control(robot, neighbours, reference, params):
    CALLS[0] += 1
    return 1.0 + 1e-3 * CALLS[0], 0.0
'''


def _log(tmp_path: Path, code: str, table: str = "",
         extra: list[tuple[str, Message]] | None = None) -> Path:
    (tmp_path / "law.py").write_text(code, encoding="utf-8")
    path = short_config(tmp_path / "c.toml", duration=0.5)
    path.write_text(path.read_text() + f'\n[controller]\nfunction = "law.py:control"\n{table}')
    cfg, _ = read_config(path)
    traj = simulate(cfg)
    return write_log(tmp_path / "log.mcap",
                     Scenario(path, cfg, traj, list(runtime_messages(traj)) + (extra or [])))


def _verify(log: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "launcher.cli", "replay", "--verify", str(log)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_a_pure_controllers_log_verifies(tmp_path: Path) -> None:
    done = _verify(_log(tmp_path, _PURE))
    assert done.returncode == 0, done.stdout + done.stderr
    assert "all 150 commands" in done.stdout and "controller law.py:control" in done.stdout


def test_a_module_controllers_log_verifies(tmp_path: Path) -> None:
    """``"package.module:name"``: the log names the module's file; verify imports the module
    again (here from the checkout, as the run did) and checks its source's digest."""
    path = short_config(tmp_path / "c.toml", duration=0.5)
    path.write_text(path.read_text() + '\n[controller]\nfunction = "examples.rendezvous:control"\n')
    cfg, _ = read_config(path)
    traj = simulate(cfg)
    log = write_log(tmp_path / "log.mcap", Scenario(path, cfg, traj, list(runtime_messages(traj))))
    done = _verify(log)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "controller examples.rendezvous:control" in done.stdout


def test_a_controller_with_state_is_reported_as_not_pure(tmp_path: Path) -> None:
    done = _verify(_log(tmp_path, _IMPURE))
    assert done.returncode == 1
    assert ("controller law.py:control is not a pure function of its inputs: 150 of its "
            "commands recomputed from the logged inputs differ") in done.stdout


def test_another_source_under_the_same_name_is_refused(tmp_path: Path) -> None:
    log = _log(tmp_path, _PURE)
    (tmp_path / "law.py").write_text(_PURE.replace("0.5", "0.6"), encoding="utf-8")
    done = _verify(log)
    assert done.returncode == 1
    line, = done.stderr.splitlines()
    assert "controller law.py:control:" in line and "is not the source that ran" in line


_SLOW_ONCE = """
import time

def control(robot, neighbours, reference, params):
    if robot.id == 1 and robot.tick == 3:
        time.sleep(0.05)
    return 1.0, 0.0
"""


def test_a_call_over_its_budget_is_neither_judged_nor_a_divergence(tmp_path: Path) -> None:
    """Robot 1's call of tick 3 overran its 10 ms budget in the run: its command is a stop,
    its agent said so. Verify recomputes the function's answer (no budget), finds the stop
    instead, and counts it as a call over the budget because the agent's event says so."""
    said = Event(role="agent", id=1, tick=3, t=0.03, kind=EventKind.CONTROLLER_FAULT, peer=1,
                 detail="controller law.py:control overran its budget of 10 ms per call")
    log = _log(tmp_path, _SLOW_ONCE, "budget = 0.01\n", [(TOPICS.event("agent", 1), said)])
    done = _verify(log)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "note: 1 commands were stops for calls over the controller's budget" in done.stdout
    assert "all 149 commands" in done.stdout
    unsaid = tmp_path / "unsaid"  # the same run without the agent's event
    unsaid.mkdir()
    done = _verify(_log(unsaid, _SLOW_ONCE, "budget = 0.01\n"))
    assert done.returncode == 1 and "robot 1, tick 3: command differs" in done.stdout
