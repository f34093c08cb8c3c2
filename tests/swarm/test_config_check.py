"""`swarm check` on broken configs, as a user runs it: a subprocess, its exit code, stderr.

Every broken file is one small edit of a real paper config. Each must give one clear line
per problem naming the field, a non-zero exit, and no traceback. The subprocesses run in
parallel (each one imports numpy and pydantic), once per module.
"""

from __future__ import annotations

import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest


@dataclass(frozen=True)
class Case:
    base: str
    """Config file the case edits."""
    edits: tuple[tuple[str, str], ...]
    """(old, new) text replacements; each old text must occur exactly once."""
    expect: tuple[tuple[str, ...], ...]
    """One tuple of substrings per expected error line, in order."""


ONE, TWO = "one_leader.toml", "two_leaders.toml"

CASES: dict[str, Case] = {
    "c_not_below_r_d": Case(TWO, (("c = 35.0 ", "c = 80.0 "),),
                            (("potential.c", "r_d"),)),
    "robots_10cm_apart": Case(TWO, (("start = [125.0, 125.0, 0.0]", "start = [10.0, 125.0, 0.0]"),),
                              (("robots[0].start", "robots[1].start", "robots 1 and 2", "10"),)),
    "typo_required_key": Case(TWO, (("k_a = 0.75", "k_aa = 0.75"),),
                              (("formation.k_aa", "unknown key", "k_a"),)),
    "typo_optional_key": Case(TWO, (('mode = "lockstep"', 'mdoe = "lockstep"'),),
                              (("run.mdoe", "unknown key", "mode"),)),
    "typo_table": Case(ONE, (("[tracking]", "[trakcing]"),),
                       (("trakcing", "unknown key", "tracking"),)),
    "string_for_number": Case(TWO, (("k_g = 6000.0", 'k_g = "fast"'),),
                              (("formation.k_g", "number"),)),
    "quoted_number": Case(TWO, (("k_g = 6000.0", 'k_g = "6000.0"'),),
                          (("formation.k_g", "number"),)),
    "bool_for_number": Case(ONE, (("dt = 0.01", "dt = true"),),
                            (("run.dt", "number"),)),
    "string_in_start": Case(ONE, (("start = [125.0, 0.0, 0.0]", 'start = ["125", 0.0, 0.0]'),),
                            (("robots[1].start[0]", "number"),)),
    "leader_follows_missing_robot": Case(TWO, (("follower = 2", "follower = 7"),),
                                         (("leaders[1].follower", "robot 7"),)),
    "bad_toml": Case(ONE, (("[run]", "[run"),),
                     (("invalid TOML", "line 5"),)),
    "leaders_different_velocities": Case(TWO, (("# C_lv2\nu = 15.0", "# C_lv2\nu = 20.0"),),
                                         (("leaders[1]", "u", "20", "15"),)),
    "leaders_not_r_d_apart": Case(TWO, (("[80.0, 125.0, 0.0]", "[100.0, 125.0, 0.0]"),),
                                  (("leaders[0].start", "leaders[1].start", "100", "r_d"),)),
    "duplicate_robot_ids": Case(TWO, (("id = 3\n", "id = 2\n"),),
                                (("robots", "id 2", "2 times"),)),
    "duplicate_leader_ids": Case(TWO, (("id = 2\nstart = [80.0", "id = 1\nstart = [80.0"),),
                                 (("leaders", "id 1", "2 times"),)),
    "robot_followed_twice": Case(TWO, (("follower = 2", "follower = 1"),),
                                 (("leaders[1].follower", "robot 1", "already follows"),)),
    "dt_longer_than_duration": Case(ONE, (("duration = 120.0", "duration = 0.001"),),
                                    (("run.dt", "run.duration", "no tick"),)),
    "several_field_problems": Case(TWO, (("k_a = 0.75", "k_aa = 0.75"),
                                         ("k_g = 6000.0", 'k_g = "fast"'),
                                         ("dt = 0.01", "dt = -0.01")),
                                   (("run.dt",), ("formation.k_g",), ("formation.k_aa",))),
    "several_relation_problems": Case(TWO, (("c = 35.0 ", "c = 90.0 "),
                                            ("id = 3\n", "id = 2\n"),
                                            ("follower = 2", "follower = 1")),
                                      (("potential.c",), ("robots", "id 2"),
                                       ("leaders[1].follower", "already follows"))),
}


@dataclass(frozen=True)
class Result:
    path: Path
    returncode: int
    stdout: str
    stderr: str


def _check(paths: list[Path]) -> list[Result]:
    procs = [subprocess.Popen([sys.executable, "-m", "launcher.cli", "check", str(p)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for p in paths]
    results = []
    for p, proc in zip(paths, procs, strict=True):
        out, err = proc.communicate(timeout=60)
        results.append(Result(p, proc.returncode, out, err))
    return results


def _edit(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times"
    return text.replace(old, new)


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory, configs_dir: Path) -> dict[str, Result]:
    tmp = tmp_path_factory.mktemp("configs")
    paths: dict[str, Path] = {}
    for name, case in CASES.items():
        text = (configs_dir / case.base).read_text(encoding="utf-8")
        for old, new in case.edits:
            text = _edit(text, old, new)
        paths[name] = tmp / f"{name}.toml"
        paths[name].write_text(text, encoding="utf-8")
    paths["missing_file"] = tmp / "no_such_config.toml"
    paths["good_one_leader"] = configs_dir / ONE
    paths["good_two_leaders"] = configs_dir / TWO
    return dict(zip(paths, _check(list(paths.values())), strict=True))


@pytest.mark.parametrize("name", ["good_one_leader", "good_two_leaders"])
def test_paper_configs_pass(results: dict[str, Result], name: str) -> None:
    r = results[name]
    assert r.returncode == 0, r.stderr
    assert r.stderr == ""
    assert ": ok (3 robots" in r.stdout


def _error_lines(r: Result) -> list[str]:
    assert r.returncode != 0
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout, r.stderr
    assert r.stdout == ""
    lines = r.stderr.splitlines()
    for line in lines:
        # One line per problem: the file, then what is wrong where.
        assert line.startswith(f"error: {r.path}: "), line
    return [line.removeprefix(f"error: {r.path}: ") for line in lines]


@pytest.mark.parametrize("name", list(CASES))
def test_broken_config_gives_one_line_per_problem(results: dict[str, Result], name: str) -> None:
    lines = _error_lines(results[name])
    expect = CASES[name].expect
    assert len(lines) == len(expect), lines
    unmatched = list(lines)
    for parts in expect:
        hits = [line for line in unmatched if all(part in line for part in parts)]
        assert hits, (parts, lines)
        unmatched.remove(hits[0])


def test_missing_file(results: dict[str, Result]) -> None:
    (line,) = _error_lines(results["missing_file"])
    assert "cannot read" in line
