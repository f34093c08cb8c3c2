"""A sweep's row counts the safety filter's changes and stops (empty without ``[safety]``), so
a sweep over ``safety.gain`` or ``safety.radius`` tabulates what the filter did."""

from __future__ import annotations

import tomllib
from pathlib import Path

from swarm.analysis.metrics import summarize
from swarm.config.model import parse_config
from swarm.sim.run import simulate
from sweep.figures import FIGURES, figures_of, run_point

CONFIGS = Path(__file__).parents[2] / "configs"


def test_the_row_counts_the_filter() -> None:
    doc = tomllib.loads((CONFIGS / "head_on.toml").read_text())
    s = summarize(simulate(parse_config(doc)))
    assert s.safety is not None and s.safety.intervened > 0
    row = dict(zip(FIGURES, run_point(doc), strict=True))
    assert (row["safety_changed"], row["safety_stops"]) == (str(s.safety.intervened), "0")
    del doc["safety"]
    row = dict(zip(FIGURES, figures_of(summarize(simulate(parse_config(doc)))), strict=True))
    assert (row["safety_changed"], row["safety_stops"], row["collision"]) == ("", "", "true")
