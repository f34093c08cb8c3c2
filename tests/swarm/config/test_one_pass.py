"""Every problem in one pass: a field pydantic refuses does not hide the relations between the
fields that are valid, and a stand-in for the refused one never speaks for it."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import pytest

from swarm.config.model import ConfigError, parse_config

ROOT = Path(__file__).resolve().parents[3]


def _problems(edit: Any) -> list[str]:
    doc = tomllib.loads((ROOT / "configs" / "one_leader.toml").read_text())
    edit(doc)
    with pytest.raises(ConfigError) as err:
        parse_config(doc)
    return err.value.problems


def test_a_negative_gain_does_not_hide_c_beyond_r_d():
    def edit(doc: dict[str, Any]) -> None:
        doc["tracking"]["k1"] = -1
        doc["potential"]["c"] = 200

    assert _problems(edit) == ["tracking.k1: Input should be greater than 0",
                               "potential.c: must be < r_d (c = 200.0, r_d = 80.0)"]


def test_missing_tables_and_short_lists_still_let_the_rest_be_checked():
    def edit(doc: dict[str, Any]) -> None:
        del doc["tracking"]
        doc["run"]["mode"] = "fast"
        doc["robots"][0]["start"] = [0, 0]
        doc["leaders"][0]["follower"] = 9

    assert _problems(edit) == [
        "run.mode: Input should be 'lockstep' or 'realtime'",
        "tracking: Field required",
        "robots[0].start[2]: Field required",
        "leaders[0].follower: robot 9 does not exist",
    ]


def test_a_stand_in_never_speaks_for_the_field_it_replaces():
    def edit(doc: dict[str, Any]) -> None:
        doc["potential"]["r_d"] = -80  # its stand-in (1.0) is below c: no line says so
        doc["robots"][1]["start"] = "here"

    assert _problems(edit) == ["potential.r_d: Input should be greater than 0",
                               "robots[1].start: Input should be a valid tuple"]
