"""A Foxglove Studio layout for a run's log (the 1.48 layout format: ``configById`` and a
mosaic of panels).

- a 3D panel, top down on the world frame, centred on where the run goes: the robots' and
  the virtual leaders' pose arrows (``/robots/<i>/pose``, ``/leaders/<l>/pose``), their
  frames from ``/tf``, and ``/scene/links`` (neighbour links within R_s, and the tracking
  errors E_p from each follower to its leader);
- plots: the pair distances with r_d and the band r_d ± band (``/plot/distances``), the
  tracking errors |E_p| (``/plot/tracking``), the potential V (``/plot/potential``).

``runlog/layouts/swarm.json`` is :func:`layout` of ``configs/two_leaders.toml`` (the paper's
§6.2 run: robots 1-3, leaders 1-2), kept equal to it by a test. Open a log with it in Studio:
open the file, then Layouts ▸ Import layout ▸ that file. For another run,
``python -m runlog.layout LOG.mcap|CONFIG.toml OUT.json`` writes its own.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel

from swarm.config.model import Config, ConfigError, load_config
from swarm.config.obstacles import outline
from swarm.config.starts import initial_poses
from swarm.sim.references import leader_references

from .derive import metres_per_unit
from .logfile import LogError, read_log
from .readback import config_of

__all__ = ["SHIPPED", "fits_shipped", "layout", "layout_text", "main", "shipped_layout_path",
           "write_layout"]

SHIPPED = "swarm.json"
"""The layout shipped in ``runlog/layouts/`` (for the paper's two-leader run)."""

_ROBOT_COLOR = "#3fa9f5ff"
_LEADER_COLOR = "#ff8c1aff"
_PLOT = {
    "showXAxisLabels": True,
    "showYAxisLabels": True,
    "showLegend": True,
    "legendDisplay": "floating",
    "showPlotValuesInLegend": True,
    "isSynced": True,
    "xAxisVal": "timestamp",
    "sidebarDimension": 240,
}


def shipped_layout_path() -> Path:
    """Where the shipped layout is (inside the installed ``runlog`` package)."""
    return Path(str(resources.files(__package__) / "layouts" / SHIPPED))


def fits_shipped(cfg: Config) -> bool:
    """Whether the shipped layout names exactly this run's robots and leaders."""
    return (sorted(cfg.robot_ids) == [1, 2, 3]
            and sorted(ld.id for ld in cfg.leaders) == [1, 2])


def _extent(cfg: Config) -> tuple[float, float, float]:
    """Centre (x, y) and half-size of the square the run's robots and leaders stay in, in
    metres: from the start poses, the leaders' paths (a steered one's start) and the
    obstacles."""
    scale = metres_per_unit(cfg.run.length_unit) or 1.0
    driven = BaseModel.model_copy(  # a part of a checked config: not checked again
        cfg, update={"leaders": [lv for lv in cfg.leaders if lv.steer is None]})
    leaders = leader_references(driven)[0][:, :, :2].reshape(-1, 2)
    fixed = [lv.start[:2] for lv in cfg.leaders if lv.steer is not None]
    fixed += [p for ob in cfg.obstacles for p in outline(ob)]
    xy = np.concatenate([initial_poses(cfg)[:, :2], leaders,
                         np.array(fixed, dtype=float).reshape(-1, 2)]) * scale
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    centre = (lo + hi) / 2
    margin = cfg.potential.r_d * scale
    half = float(max(hi - lo) / 2 + margin)
    return float(centre[0]), float(centre[1]), half


def _plot(title: str, paths: list[tuple[str, str]], **extra: Any) -> dict[str, Any]:
    return {
        "foxglovePanelTitle": title,
        "paths": [{"value": value, "enabled": True, "timestampMethod": "receiveTime",
                   "label": label} for value, label in paths],
        **_PLOT,
        **extra,
    }


def layout(cfg: Config) -> dict[str, Any]:
    """The layout for logs of ``cfg``'s run."""
    unit = cfg.run.length_unit
    ids = sorted(cfg.robot_ids)
    lids = sorted(ld.id for ld in cfg.leaders)
    cx, cy, half = _extent(cfg)
    topics: dict[str, Any] = {"/scene/links": {"visible": True}}
    size = cfg.potential.r_d * (metres_per_unit(unit) or 1.0)
    arrow = [round(size / 2, 3), round(size / 12, 3), round(size / 12, 3)]
    for i in ids:
        topics[f"/robots/{i}/pose"] = {"visible": True, "type": "arrow",
                                       "arrowScale": arrow, "color": _ROBOT_COLOR}
    for lid in lids:
        topics[f"/leaders/{lid}/pose"] = {"visible": True, "type": "arrow",
                                          "arrowScale": arrow, "color": _LEADER_COLOR}
    three_d = {
        "foxglovePanelTitle": "Swarm (m): robots, virtual leaders, links within R_s, E_p",
        "cameraState": {
            "perspective": False,
            "distance": round(2.1 * half, 3),
            "phi": 0,
            "thetaOffset": 0,
            "target": [0, 0, 0],
            "targetOffset": [round(cx, 3), round(cy, 3), 0],
            "targetOrientation": [0, 0, 0, 1],
            "fovy": 45,
            "near": 0.01,
            "far": 5000,
        },
        "followMode": "follow-none",
        "followTf": "world",
        "scene": {
            "transforms": {"showLabel": True, "labelSize": round(size / 8, 3),
                           "axisScale": round(size / 4, 3), "lineWidth": 0.5,
                           "lineColor": "#404040"},
        },
        "transforms": {},
        "topics": topics,
        "layers": {
            "grid": {
                "visible": True,
                "frameLocked": True,
                "label": "Grid (1 m)",
                "instanceId": "grid",
                "layerId": "foxglove.Grid",
                "frameId": "world",
                "size": max(2, 2 * math.ceil(half + abs(cx) + abs(cy))),
                "divisions": max(2, 2 * math.ceil(half + abs(cx) + abs(cy))),
                "lineWidth": 1,
                "color": "#248eff55",
                "position": [0, 0, 0],
                "rotation": [0, 0, 0],
                "order": 1,
            },
        },
        "publish": {"type": "point", "poseTopic": "/move_base_simple/goal",
                    "pointTopic": "/clicked_point", "poseEstimateTopic": "/initialpose",
                    "poseEstimateXDeviation": 0.5, "poseEstimateYDeviation": 0.5,
                    "poseEstimateThetaDeviation": 0.26179939},
        "imageMode": {},
    }
    pairs = [(f"/plot/distances.d_{a}_{b}", f"d {a}-{b}")
             for k, a in enumerate(ids) for b in ids[k + 1:]]
    distances = _plot(f"Distances within R_s ({unit}), r_d and band", [
        *pairs, ("/plot/distances.r_d", "r_d"), ("/plot/distances.band_low", "r_d - band"),
        ("/plot/distances.band_high", "r_d + band")])
    tracking = _plot(f"Tracking errors |E_p| ({unit})",
                     [(f"/plot/tracking.e_{lid}", f"e {lid}") for lid in lids],
                     minYValue=0)
    potential = _plot("Formation potential V, eq. (3)", [("/plot/potential.V", "V")],
                      minYValue=0)
    return {
        "configById": {
            "3D!swarm": three_d,
            "Plot!distances": distances,
            "Plot!tracking": tracking,
            "Plot!potential": potential,
        },
        "globalVariables": {},
        "userNodes": {},
        "linkedGlobalVariables": [],
        "playbackConfig": {"speed": 1.0},
        "layout": {
            "direction": "row",
            "first": "3D!swarm",
            "second": {
                "direction": "column",
                "first": "Plot!distances",
                "second": {"direction": "column", "first": "Plot!tracking",
                           "second": "Plot!potential", "splitPercentage": 50},
                "splitPercentage": 40,
            },
            "splitPercentage": 60,
        },
    }


def layout_text(cfg: Config) -> str:
    return json.dumps(layout(cfg), indent=2) + "\n"


def write_layout(cfg: Config, path: str | Path) -> Path:
    """Write :func:`layout` of ``cfg`` to ``path`` (to import into Foxglove Studio)."""
    out = Path(path)
    out.write_text(layout_text(cfg))
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m runlog.layout LOG.mcap|CONFIG.toml OUT.json``."""
    p = argparse.ArgumentParser(prog="python -m runlog.layout",
                                description="write a Foxglove Studio layout for a run")
    p.add_argument("source", help="a log (its embedded config) or a config file")
    p.add_argument("output", help="the layout JSON to write")
    args = p.parse_args(argv)
    try:
        if args.source.endswith(".mcap"):
            cfg = config_of(read_log(args.source, keep=()))
        else:
            cfg = load_config(args.source)
    except (LogError, ConfigError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print(f"wrote {write_layout(cfg, args.output)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
