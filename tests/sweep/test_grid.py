"""The sweep's points: dotted paths, TOML values, the grid's order, one line per problem."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import pytest

from swarm.config.overrides import OverrideError
from sweep.grid import SweepError, cell_text, parse_set, points_of, read_points

from ..conftest import CONFIGS


@pytest.fixture(scope="module")
def base() -> dict[str, Any]:
    with open(CONFIGS / "two_leaders.toml", "rb") as f:
        return tomllib.load(f)


def test_values_are_toml_and_bare_words_strings() -> None:
    assert parse_set("formation.k_a=0.5,1").values == (0.5, 1)
    assert parse_set("robots[0].start=[0, 125, 0],[10,125,0.5]").values == (
        [0, 125, 0], [10, 125, 0.5])
    assert parse_set('run.mode="lockstep",realtime').values == ("lockstep", "realtime")
    assert parse_set("run.mode=lockstep").values == ("lockstep",)


@pytest.mark.parametrize(("value", "text"), [
    (0.1, "0.1"), (1, "1"), (1.0, "1.0"), (True, "true"), ("lockstep", "lockstep"),
    ([0, 125.5, "a"], '[0, 125.5, "a"]'), (float("inf"), "inf")])
def test_a_cell_is_the_value_as_toml_spells_it(value: Any, text: str) -> None:
    assert cell_text(value) == text


@pytest.mark.parametrize(("arg", "problem"), [
    ("formation.k_a", "expected PATH=V1,V2"),
    ("=1,2", "expected PATH=V1,V2"),
    ("formation..k_a=1", "not a dotted path"),
    ("formation.k_a=1,@", "'@' is not a TOML value"),
    ("formation.k_a=0.5,0.5", "0.5 is listed twice"),
    ("formation.k_a=", "no values"),
])
def test_a_bad_set_is_one_line_naming_it(arg: str, problem: str) -> None:
    with pytest.raises(OverrideError) as err:
        parse_set(arg)
    assert problem in str(err.value) and "\n" not in str(err.value)


def test_the_grid_is_the_product_in_order_seeds_innermost(base: dict[str, Any]) -> None:
    grid = [parse_set("formation.k_a=0.5,1"), parse_set("tracking.k1=0.1,0.2,0.4")]
    pts = points_of(base, None, grid, seeds=2)
    paths, points = pts.paths, list(pts)
    docs = [pts.doc(p) for p in points]
    assert paths == ["formation.k_a", "tracking.k1"]
    assert [(p.values, p.seed) for p in points[:3]] == [
        ((0.5, 0.1), 0), ((0.5, 0.1), 1), ((0.5, 0.2), 0)]
    assert len(points) == 2 * 3 * 2
    last = docs[-1]
    assert (last["formation"]["k_a"], last["tracking"]["k1"], last["run"]["seed"]) == (1, 0.4, 1)
    assert last["formation"]["k_g"] == base["formation"]["k_g"]  # the rest is the config's
    assert base["formation"]["k_a"] == 0.75  # the base document is not changed


def test_list_entries_and_new_tables_are_paths(base: dict[str, Any]) -> None:
    pts = points_of(base, None, [parse_set("robots[0].start[1]=130.0"),
                                 parse_set("potential.band=10,30")], seeds=None)
    docs = [pts.doc(p) for p in pts]
    assert docs[0]["robots"][0]["start"] == [0.0, 130.0, 0.0]
    assert docs[1]["potential"]["band"] == 30
    # a table the config does not have is made, and the config's own check refuses it
    with pytest.raises(OverrideError, match=r"^weather.wind=0: weather: unknown key"):
        points_of(base, None, [parse_set("weather.wind=0,0.5")], seeds=None)


def test_a_table_the_document_lacks_is_swept_once_the_config_accepts_it(
        base: dict[str, Any]) -> None:
    """Nothing in the sweep names a config table: a key the config accepts is sweepable,
    the ``[realism]`` table (absent from the paper config) made by the path, checked by
    parse_config."""
    assert "realism" not in base
    pts = points_of(base, None, [parse_set("realism.pose_sigma=0,1.5")], seeds=None)
    docs = [pts.doc(p) for p in pts]
    assert [d["realism"]["pose_sigma"] for d in docs] == [0, 1.5]


@pytest.mark.parametrize(("arg", "line"), [
    ("formation.k_a=0.5,-1", "formation.k_a=-1, tracking.k1=0.1, seed 0: formation.k_a: Input "
                             "should be greater than 0"),
    ("formation.k_z=1,2", "formation.k_z=1, tracking.k1=0.1, seed 0: formation.k_z: unknown key "
                          "(did you mean k_g?)"),
    ("robots[7].start=[0,0,0]", "robots[7].start: robots[7] does not exist (robots has 3 "
                                "entries)"),
    ("run.dt.x=1", "run.dt.x: run.dt is not a table"),
    ("robots.id=1", "robots.id: robots is not a table"),
    ("potential.c=100", "potential.c=100, tracking.k1=0.1, seed 0: "),  # physics: c < r_d
])
def test_a_bad_point_is_one_line(base: dict[str, Any], arg: str, line: str) -> None:
    """Every point with k_a = -1 fails alike: one line, naming the first such point, not one
    per point."""
    grid = [parse_set(arg), parse_set("tracking.k1=0.1,0.2")]
    with pytest.raises(OverrideError) as err:
        points_of(base, None, grid, seeds=3)
    assert str(err.value).startswith(line) and "\n" not in str(err.value), str(err.value)


def test_seeds_and_a_swept_run_seed_conflict(base: dict[str, Any]) -> None:
    with pytest.raises(SweepError, match=r"run\.seed: swept by --set or --points and by --seeds"):
        points_of(base, None, [parse_set("run.seed=1,2")], seeds=2)
    with pytest.raises(OverrideError, match=r"formation\.k_a: swept twice"):
        points_of(base, None, [parse_set("formation.k_a=1"), parse_set("formation.k_a=2")],
                  seeds=None)


def test_a_list_of_points_times_the_grid(base: dict[str, Any], tmp_path: Path) -> None:
    f = tmp_path / "points.csv"
    f.write_text('formation.k_a,robots[2].start\n0.5,"[0, 0, 0]"\n1.0,"[0, -10, 0]"\n')
    listed = read_points(f)
    pts = points_of(base, listed, [parse_set("tracking.k1=0.1,0.2")], seeds=None)
    paths, points = pts.paths, list(pts)
    docs = [pts.doc(p) for p in points]
    assert paths == ["formation.k_a", "robots[2].start", "tracking.k1"]
    assert [p.values for p in points] == [(0.5, [0, 0, 0], 0.1), (0.5, [0, 0, 0], 0.2),
                                          (1.0, [0, -10, 0], 0.1), (1.0, [0, -10, 0], 0.2)]
    assert docs[3]["robots"][2]["start"] == [0, -10, 0]


@pytest.mark.parametrize(("text", "problem"), [
    ("formation.k_a\n", "expected a header of paths and at least one row"),
    ("formation.k_a,tracking.k1\n0.5\n", "line 2: 1 cells for 2 paths"),
    ("formation.k_a\n0.5\n0.5\n", "a point is listed twice"),
    ("formation.k_a\n@x\n", "line 2: '@x' is not a TOML value"),
])
def test_a_bad_points_file_is_one_line(tmp_path: Path, text: str, problem: str) -> None:
    f = tmp_path / "points.csv"
    f.write_text(text)
    with pytest.raises(OverrideError, match=problem):
        read_points(f)
