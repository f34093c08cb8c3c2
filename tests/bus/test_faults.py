"""Faults injected in the seam (bus.faults): which role, which messages, when, reproducibly."""

from __future__ import annotations

import copy
from typing import Any

import pytest

from bus.faults import Faults
from swarm.config.model import Config, ConfigError, parse_config
from swarm.wire.keys import Key, Kind


def _config(paper_dict: dict[str, Any], *faults: dict[str, Any]) -> Config:
    data = copy.deepcopy(paper_dict)
    data["faults"] = list(faults)
    return parse_config(data)


DROP = {"at": 1.0, "kind": "drop", "target": "agent:3", "duration": 2.0, "fraction": 0.3,
        "keys": ["pose"]}
PARTITION = {"at": 1.0, "kind": "partition", "duration": 1.0, "groups": [[1, 2], [3]]}


def _drops(cfg: Config) -> list[bool]:
    f = Faults(cfg, "agent", 3)
    sent = []
    for k in range(400):
        f.saw(k * 0.01)
        sent.append(f.on_publish(Kind.POSE))
    return sent


def test_drops_hit_only_the_targets_keys_in_the_window_and_are_reproducible(
        paper_dict: dict[str, Any]):
    cfg = _config(paper_dict, DROP)
    sent = _drops(cfg)
    assert sent == _drops(cfg)  # the same messages every run of the config
    assert all(sent[:100]) and all(sent[300:])  # before 1 s and from 3 s on: everything
    lost = sent[100:300].count(False) / 200
    assert 0.15 < lost < 0.45  # about the fraction (200 draws)
    other_seed = copy.deepcopy(paper_dict)
    other_seed["run"] = {**other_seed["run"], "seed": 7}
    assert _drops(_config(other_seed, DROP)) != sent
    f = Faults(cfg, "agent", 3)
    f.saw(1.5)
    assert all(f.on_publish(Kind.CMD) for _ in range(50))  # only poses are dropped
    assert not Faults(cfg, "agent", 2)  # not its fault


def test_a_partition_blocks_the_other_side_only_while_it_lasts(paper_dict: dict[str, Any]):
    cfg = _config(paper_dict, PARTITION)
    one, three = Faults(cfg, "agent", 1), Faults(cfg, "agent", 3)
    pose = lambda i: Key(Kind.POSE, i, cell=(0, 0))  # noqa: E731
    for f in (one, three):
        f.saw(0.5)
    assert not one.blocks(pose(3)) and not three.blocks(pose(1))
    for f in (one, three):
        f.saw(1.2)
    assert one.blocks(pose(3)) and not one.blocks(pose(2))
    assert three.blocks(pose(1)) and three.blocks(pose(2))
    assert not one.blocks(Key(Kind.STATE, 1))  # the world is on every side
    for f in (one, three):
        f.saw(2.0)
    assert not one.blocks(pose(3)) and not three.blocks(pose(2))
    assert not Faults(cfg, "world", 0)


def test_each_fault_is_reported_once_when_it_starts_and_ends(paper_dict: dict[str, Any]):
    cfg = _config(paper_dict, PARTITION)
    f = Faults(cfg, "agent", 1)
    f.saw(1.0)
    assert f.transitions() == ["fault 0 partition starts: 1,2 | 3, t = 1 to 2 s"]
    assert f.transitions() == []
    f.saw(2.5)
    assert f.transitions() == ["fault 0 partition ends (0 dropped)"]
    late = Faults(cfg, "agent", 1)  # a restarted agent: the fault is long over
    late.saw(5.0)
    assert late.transitions() == []


def test_a_fault_to_the_runs_end_acts_at_its_final_tick(paper_dict: dict[str, Any]):
    """[at, at + duration), but a fault lasting to the run's end includes the final tick
    (t = run.duration): the realism network terms are such faults, over the whole run."""
    end = float(paper_dict["run"]["duration"])
    whole = {"at": 0.0, "kind": "drop", "target": "agent:3", "duration": end, "fraction": 1.0,
             "keys": ["pose"]}
    short = whole | {"duration": end / 2}
    for fault, dropped_at_end in ((whole, True), (short, False)):
        f = Faults(_config(paper_dict, fault), "agent", 3)
        f.saw(end)
        assert f.on_publish(Kind.POSE) is not dropped_at_end
    f = Faults(_config(paper_dict, whole), "agent", 3)
    f.saw(0.0)
    f.transitions()
    f.saw(end)
    assert not f.on_publish(Kind.POSE)
    assert f.transitions() == ["fault 0 drop ends (1 dropped)"]  # its end still reported


@pytest.mark.parametrize(("fault", "problem"), [
    ({"at": 1.0, "kind": "drop", "target": "agent:9", "duration": 1.0},
     "faults[0].target: robot 9 is not in the config"),
    ({"at": 1.0, "kind": "pause", "target": "agent:1"}, "faults[0].duration: a pause fault"),
    ({"at": 1.0, "kind": "delay", "target": "agent:1", "duration": 1.0}, "faults[0].ms:"),
    ({"at": 1.0, "kind": "partition", "duration": 1.0, "groups": [[1, 2], [2, 3]]},
     "faults[0].groups: needs two or more disjoint groups"),
    ({"at": 1e6, "kind": "kill", "target": "agent:1"}, "faults[0].at: 1e+06 is after"),
    ({"at": 1.0, "kind": "kill", "target": "agent-1"}, "is not ROLE:ID"),
])
def test_a_bad_fault_is_one_line_naming_it(paper_dict: dict[str, Any], fault: dict[str, Any],
                                          problem: str):
    with pytest.raises(ConfigError) as err:
        _config(paper_dict, fault)
    assert any(problem in line for line in err.value.problems), err.value.problems
