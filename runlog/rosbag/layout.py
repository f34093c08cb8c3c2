"""A Foxglove Studio layout for an exported bag: the run's 3D panel (:func:`runlog.layout.layout`,
top down on ``world``, framed on where the robots and leaders go) showing ``/tf``'s frames and
``/formation/markers`` (zoom out for the R_s rims: R_s is several r_d in the paper's runs)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from swarm.config.model import Config

from ..layout import layout

__all__ = ["bag_layout", "write_bag_layout"]

PANEL = "3D!swarm"


def bag_layout(cfg: Config) -> dict[str, Any]:
    """The 3D panel of the log's layout, its topics the bag's markers."""
    panel = layout(cfg)["configById"][PANEL]
    panel["foxglovePanelTitle"] = ("Swarm (m): /tf frames; robots, leaders, R_s rims, links "
                                   "coloured by distance to r_d")
    panel["topics"] = {"/formation/markers": {"visible": True}}
    return {"configById": {PANEL: panel}, "globalVariables": {}, "userNodes": {},
            "linkedGlobalVariables": [], "playbackConfig": {"speed": 1.0}, "layout": PANEL}


def write_bag_layout(cfg: Config, path: str | Path) -> Path:
    out = Path(path)
    out.write_text(json.dumps(bag_layout(cfg), indent=2) + "\n")
    return out
