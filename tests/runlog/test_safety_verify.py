"""``swarm replay --verify`` recomputes the safety filter: a head-on run's log (written offline,
as the recorder writes it) verifies in lockstep and in realtime (each command from the inputs
it records, the neighbours' headings among them), and a filtered command whose nominal (u, ω)
or verdict was changed is found."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

import msgspec
import pytest

from runlog.logfile import read_log
from runlog.synthetic import runtime_messages
from runlog.verify import verify_log
from swarm.config.model import parse_config
from swarm.sim.run import simulate
from swarm.wire.messages import Message, WheelCommand

from .conftest import CONFIGS, Scenario, write_log


def _scenario(tmp_path: Path, mode: str) -> Scenario:
    text = (CONFIGS / "head_on.toml").read_text()
    text = re.sub(r"(?m)^duration\s*=.*$", "duration = 7.0", text, count=1)
    text = re.sub(r'(?m)^mode\s*=.*$', f'mode = "{mode}"', text, count=1)
    path = tmp_path / f"head_on_{mode}.toml"
    path.write_text(text)
    cfg = parse_config(tomllib.loads(text))
    traj = simulate(cfg)
    return Scenario(path, cfg, traj, list(runtime_messages(traj)))


def _filtered(messages: list[tuple[str, Message]]) -> list[int]:
    return [n for n, (_, m) in enumerate(messages)
            if isinstance(m, WheelCommand) and m.intervened]


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_a_filtered_run_verifies(tmp_path: Path, mode: str) -> None:
    sc = _scenario(tmp_path, mode)
    assert len(_filtered(sc.messages)) > 100
    res = verify_log(read_log(write_log(tmp_path / "good.mcap", sc)), sc.cfg)
    assert res.divergences == [] and res.checked == 2 * sc.cfg.steps


@pytest.mark.parametrize(("field", "delta"), [("nominal_u", 1.0), ("nominal_omega", 0.5),
                                              ("intervened", None)])
def test_a_changed_filtered_command_is_found(tmp_path: Path, field: str,
                                             delta: float | None) -> None:
    sc = _scenario(tmp_path, "lockstep")
    messages = list(sc.messages)
    n = _filtered(messages)[10]
    topic, cmd = messages[n]
    assert isinstance(cmd, WheelCommand)
    value = not cmd.intervened if delta is None else getattr(cmd, field) + delta
    messages[n] = topic, msgspec.structs.replace(cmd, **{field: value})
    res = verify_log(read_log(write_log(tmp_path / "bad.mcap", sc, messages)), sc.cfg)
    assert [(d.robot, d.tick, d.kind) for d in res.divergences] == [(cmd.id, cmd.tick,
                                                                     "differs")]
    assert res.divergences[0].detail.startswith(f"{field} recomputed ")
