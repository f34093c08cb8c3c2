"""A sweep row whose run left the formation says so (issue 28, finding 7): its robots not all
bonded into one formation, or a collision, is ``formation = left``, and the plots leave its
band and tracking figures out, so no such row looks good beside the baseline."""

from __future__ import annotations

import copy
import tomllib
from typing import Any

from swarm.analysis.metrics import summarize
from swarm.config.model import parse_config
from swarm.sim.run import simulate
from sweep.figures import FIGURES, figures_of

from ..conftest import CONFIGS


def _row(doc: dict[str, Any]) -> dict[str, str]:
    return dict(zip(FIGURES, figures_of(summarize(simulate(parse_config(doc)))), strict=True))


def test_a_robot_left_behind_is_a_row_that_left_the_formation() -> None:
    with open(CONFIGS / "two_leaders.toml", "rb") as f:
        base = tomllib.load(f)
    base["run"]["duration"] = 5.0
    assert _row(base)["formation"] == "held"
    apart = copy.deepcopy(base)
    apart["robots"][2]["start"] = [3000.0, 3000.0, 0.0]  # far beyond R_s: it never joins
    row = _row(apart)
    assert row["formation"] == "left"
    assert row["bonded_pairs"] == "1"  # robots 1 and 2 alone: a band of one pair
    assert float(row["band_width"]) < float(_row(base)["band_width"])  # why it must be marked
