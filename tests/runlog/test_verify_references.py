"""``swarm replay --verify`` recomputes every leader reference from its path too."""

from __future__ import annotations

from pathlib import Path

import msgspec
import numpy as np

from runlog.logfile import read_log
from runlog.verify import REFERENCE, verify_log
from swarm.wire.messages import LeaderRef

from .conftest import Scenario, write_log


def test_every_reference_of_a_good_log_is_its_paths(good_log: Path, scenario: Scenario):
    res = verify_log(read_log(good_log), scenario.cfg)
    assert res.first is None
    assert res.references == len(scenario.cfg.leaders) * len(scenario.traj.t)


def test_a_reference_off_its_path_by_one_ulp_is_found(tmp_path: Path, scenario: Scenario):
    msgs = list(scenario.messages)
    where = [n for n, (t, _) in enumerate(msgs) if t == "leader/2/ref"][40]
    topic, ref = msgs[where]
    assert isinstance(ref, LeaderRef)
    moved = msgspec.structs.replace(ref, y=float(np.nextafter(ref.y, np.inf)))
    msgs[where] = (topic, moved)
    res = verify_log(read_log(write_log(tmp_path / "moved.mcap", scenario, msgs)), scenario.cfg)
    found = [d for d in res.divergences if d.kind == REFERENCE]
    assert [(d.robot, d.tick) for d in found] == [(ref.follower, ref.tick)]
    assert found[0].detail == f"leader 2: y logged {moved.y!r}, path {ref.y!r}"
    assert found[0].describe().startswith(f"robot {ref.follower}, tick {ref.tick}: its leader's "
                                          "reference differs from its path: leader 2: y logged")
