"""The shipped Foxglove layout, the units of the 3D channels, and what `swarm log info` says
about opening a log."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from pydantic import BaseModel

from runlog.derive import Deriver, metres_per_unit
from runlog.layout import fits_shipped, layout, layout_text, main, shipped_layout_path
from runlog.logfile import read_log
from runlog.loginfo import describe
from swarm.config.model import load_config
from swarm.wire.messages import LeaderRef, RobotState

from ..conftest import CONFIGS, ROOT
from .conftest import Scenario


def test_the_shipped_layout_is_the_one_for_the_paper_run():
    path = shipped_layout_path()
    assert path == ROOT / "runlog" / "layouts" / "swarm.json"
    assert path.read_text() == layout_text(load_config(CONFIGS / "two_leaders.toml"))


def test_every_path_of_the_layout_names_a_channel_and_field_of_a_log(good_log: Path):
    lay = json.loads(shipped_layout_path().read_text())
    log = read_log(good_log)
    schemas = {s.name: json.loads(s.data) for s in log.schemas.values()}
    topics = log.topic_schema()
    three_d = lay["configById"]["3D!swarm"]
    assert set(three_d["topics"]) == {"/scene/links", "/robots/1/pose", "/robots/2/pose",
                                      "/robots/3/pose", "/leaders/1/pose", "/leaders/2/pose"}
    assert set(three_d["topics"]) <= set(topics)
    assert all(t["visible"] for t in three_d["topics"].values())
    paths = [p["value"] for panel, cfg in lay["configById"].items()
             if panel.startswith("Plot!") for p in cfg["paths"]]
    assert "/plot/distances.r_d" in paths and "/plot/distances.band_high" in paths
    assert {"/plot/tracking.e_1", "/plot/tracking.e_2", "/plot/potential.V"} <= set(paths)
    for value in paths:
        topic, field = value.split(".", 1)
        assert field in schemas[topics[topic]]["properties"], value
    leaves = re.findall(r'"((?:3D|Plot)![a-z0-9]+)"', json.dumps(lay["layout"]))
    assert sorted(leaves) == sorted(lay["configById"])


def test_the_camera_looks_down_on_where_the_run_goes():
    cfg = load_config(CONFIGS / "two_leaders.toml")
    cam = layout(cfg)["configById"]["3D!swarm"]["cameraState"]
    assert cam["perspective"] is False and cam["phi"] == 0
    x, y, _ = cam["targetOffset"]
    # The §6.2 run spans about x in [0, 3.8] m, y in [-1, 2.8] m (the leaders' circles).
    assert 1.5 < x < 2.3 and 0.8 < y < 1.6 and 4.5 < cam["distance"] < 8


def test_a_layout_for_another_run(tmp_path: Path, good_log: Path):
    cfg = load_config(CONFIGS / "swarm12.toml")
    assert fits_shipped(load_config(CONFIGS / "two_leaders.toml")) and not fits_shipped(cfg)
    out = tmp_path / "l.json"
    assert main([str(CONFIGS / "swarm12.toml"), str(out)]) == 0
    paths = [p["value"] for p in json.loads(out.read_text())["configById"]["Plot!distances"]
             ["paths"]]
    n = len(cfg.robot_ids)
    assert len([p for p in paths if ".d_" in p]) == n * (n - 1) // 2
    assert main([str(good_log), str(tmp_path / "m.json")]) == 0


@pytest.mark.parametrize(("unit", "scale"), [("cm", 0.01), ("m", 1.0), ("mm", 0.001),
                                             ("km", 1000.0), (" CM ", 0.01)])
def test_length_units(unit: str, scale: float):
    assert metres_per_unit(unit) == scale


def test_an_unknown_unit_is_written_unconverted_and_says_so(scenario: Scenario):
    # a config today's check refuses (an older log's): pydantic's own, unvalidated copy
    cfg = BaseModel.model_copy(scenario.cfg, update={"run": scenario.cfg.run.model_copy(
        update={"length_unit": "furlong"})})
    d = Deriver(cfg)
    assert not d.metric and d.scale == 1.0
    recs = []
    for k in range(3):
        for i in cfg.robot_ids:
            recs += d.feed(RobotState(id=i, tick=k, t=k / 100, x=10.0 * i, y=5.0, theta=0.0),
                           0, 0)
        for ld in cfg.leaders:
            recs += d.feed(LeaderRef(id=ld.id, follower=ld.follower, tick=k, t=k / 100,
                                     x=1.0, y=2.0, theta=0.0, u=0.0, omega=0.0), 0, 0)
    recs += d.finish()
    pose = next(json.loads(r.data) for r in recs if r.topic == "/robots/2/pose")
    assert pose["pose"]["position"]["x"] == 20.0


def test_log_info_says_how_to_open_the_log_in_foxglove(good_log: Path):
    text = describe(good_log)
    assert "Layouts > Import layout" in text
    assert str(shipped_layout_path()) in text
    assert "units: /tf, /robots/<i>/pose, /leaders/<l>/pose, /scene/links: m" in text
    # Lockstep time: sim seconds, and the date they are in the viewer.
    assert re.search(r"time: 0\.000 s \(\d{4}-\d\d-\d\dT[\d:.]+\+00:00\) to 1\.500 s", text)
