"""The safety filter in a log (a head-on run's, written offline as the recorder writes it):
``swarm replay --verify`` recomputes it, in lockstep and in realtime (each command from the
inputs it records, the neighbours' headings among them), and finds a filtered command whose
nominal (u, ω) or verdict was changed; the derived ``/safety/interventions`` channel and the
rosbag export show what it did."""

from __future__ import annotations

import json
import re
import tomllib
from pathlib import Path

import msgspec
import pytest
from rosbags.rosbag2 import Reader

from bus.ros2.messages import TYPESTORE
from runlog.logfile import read_log
from runlog.rosbag.export import export
from runlog.verify import verify_log
from swarm.analysis.metrics import summarize
from swarm.config.model import parse_config
from swarm.sim.run import simulate
from swarm.wire.messages import Message, WheelCommand
from tests.synthetic import runtime_messages

from .conftest import CONFIGS, Scenario, write_log
from .schema_rules import foxglove_problems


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


def test_the_derived_channel_and_the_bag_show_the_filter(tmp_path: Path) -> None:
    sc = _scenario(tmp_path, "lockstep")
    changed = [m for n in _filtered(sc.messages) if isinstance(m := sc.messages[n][1],
                                                                 WheelCommand)]
    log = write_log(tmp_path / "log.mcap", sc)
    readout = read_log(log)
    derived = [msgspec.json.decode(m.data) for m in readout.messages
               if m.topic == "/safety/interventions"]
    assert "swarm.SafetyIntervention" in {sch.name for sch in readout.schemas.values()}
    for sch in readout.schemas.values():  # WheelCommand's new fields, the derived record
        assert foxglove_problems(json.loads(sch.data)) == [], sch.name
    assert [(d["id"], d["tick"], d["nominal_u"], d["u"]) for d in derived] == [
        (c.id, c.tick, c.nominal_u, c.u) for c in changed]

    topics: dict[str, list[object]] = {}
    with Reader(export(log, tmp_path / "bag").path) as reader:
        for conn, _, raw in reader.messages():
            topics.setdefault(conn.topic, []).append(TYPESTORE.deserialize_cdr(raw, conn.msgtype))
    cmds = [m for _, m in sc.messages if isinstance(m, WheelCommand) and m.id == 1]
    nominal = topics["/robot1/cmd_vel_nominal"]
    assert len(nominal) == len(cmds)
    assert [tw.twist.linear.x for tw in nominal] == [c.nominal_u * 0.01 for c in cmds]
    statuses = [m.status[0] for m in topics["/swarm/safety"]]  # type: ignore[attr-defined]
    assert len(statuses) == len(changed)
    assert {(s.level, s.message) for s in statuses} == {(1, "intervened")}
    (summary,) = topics["/swarm/summary"]
    values = {kv.key: kv.value for kv in summary.status[0].values}  # type: ignore[attr-defined]
    s = summarize(sc.traj)
    assert s.safety is not None and values["safety_intervened"] == str(s.safety.intervened)
