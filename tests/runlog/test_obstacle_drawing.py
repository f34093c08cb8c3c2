"""The config's obstacles drawn where a user looks: Foxglove's scene (the derived
``/scene/links``, in metres), the rosbag export's markers, the trajectory plot."""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest
from matplotlib.patches import Patch

from runlog import foxglove as fg
from runlog.animation import _Scene
from runlog.derive import Deriver
from runlog.figures import trajectory_figure
from runlog.rosbag.messages import formation_markers
from swarm.config.model import Config, parse_config
from swarm.config.obstacles import gap, outline
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory
from swarm.wire.messages import RobotState

from .schema_rules import validate


@pytest.fixture
def cfg(paper_dict: dict[str, Any]) -> Config:
    data = copy.deepcopy(paper_dict)
    data["obstacles"] = [{"center": [300.0, 200.0], "radius": 25.0},
                         {"ends": [[-200.0, 0.0], [-200.0, 300.0]], "radius": 10.0}]
    return parse_config(data)


def test_outlines_lie_on_each_obstacles_surface(cfg: Config) -> None:
    for ob in cfg.obstacles:
        ring = outline(ob)
        assert ring[0] == ring[-1] and len(ring) > 30
        for x, y in ring:
            assert gap(x, y, ob.segment) == pytest.approx(ob.radius, abs=1e-9)


def _scene(cfg: Config, ticks: int) -> list[dict[str, Any]]:
    d = Deriver(cfg)
    out = []
    for k in range(ticks + 3):
        for i, (x, y, th) in ((r.id, r.start) for r in cfg.robots):
            out += d.feed(RobotState(id=i, tick=k, t=k * 0.01, x=x, y=y, theta=th),
                          k * 10_000_000, 0)
    return [json.loads(r.data) for r in out if r.topic == "/scene/links"]


def test_the_scene_draws_them_in_metres_once_a_second(cfg: Config) -> None:
    scenes = _scene(cfg, 250)  # ticks 0..250 of 0.01 s derived (the rest still pending)
    drawn = [k for k, s in enumerate(scenes) if any(e["id"] == "obstacles" for e in s["entities"])]
    assert drawn == [0, 100, 200]
    entity = next(e for e in scenes[0]["entities"] if e["id"] == "obstacles")
    points = [(p["x"], p["y"]) for p in entity["lines"][0]["points"]]
    rings = [outline(ob) for ob in cfg.obstacles]
    assert len(points) == sum(2 * (len(r) - 1) for r in rings)  # each edge's two ends
    assert points[0] == pytest.approx((rings[0][0][0] * 0.01, rings[0][0][1] * 0.01))
    schema = json.loads(fg.SCHEMA_DATA[fg.SCENE_UPDATE])  # what Foxglove's reader is given
    for scene in scenes[:2]:
        validate(scene, schema, "/scene/links")


def test_the_bags_markers_carry_each_outline(cfg: Config) -> None:
    rings = [[(x * 0.01, y * 0.01, 0.0) for x, y in outline(ob)] for ob in cfg.obstacles]
    arr = formation_markers(0, [1, 2, 3], [1], [], size=0.8, sensing=5.0, r_d=80.0,
                            band=20.0, obstacles=rings)
    drawn = [m for m in arr.markers if m.ns == "obstacles"]
    assert [m.id for m in drawn] == [0, 1]
    for m, ring in zip(drawn, rings, strict=True):
        assert m.header.frame_id == "world" and len(m.points) == len(ring)
        assert math.isclose(m.points[3].x, ring[3][0]) and math.isclose(m.points[3].y, ring[3][1])


@pytest.fixture
def traj(cfg: Config) -> Trajectory:
    return simulate(cfg.model_copy(update={"run": {**cfg.run.model_dump(), "duration": 0.1}}))


def _filled_as(patches: Sequence[Patch], cfg: Config, factor: float) -> None:
    assert len(patches) == len(cfg.obstacles)
    for patch, ob in zip(patches, cfg.obstacles, strict=True):
        assert np.allclose(patch.get_xy()[:-1], factor * np.array(outline(ob))[:-1])


def test_the_plot_fills_them_in_its_unit(cfg: Config, traj: Trajectory) -> None:
    for unit, factor in (("cm", 1.0), ("m", 0.01)):
        ax = trajectory_figure(traj, unit=unit).axes[0]
        _filled_as([p for p in ax.patches if str(p.get_gid()).startswith("obstacle ")], cfg,
                   factor)


def test_the_animation_fills_them_in_its_unit(cfg: Config, traj: Trajectory) -> None:
    scene = _Scene(traj, "m", 1.0)
    _filled_as([p for p in scene.ax.patches if p not in scene.robots], cfg, 0.01)
