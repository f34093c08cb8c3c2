"""`swarm check` on broken configs, as a user runs it: a subprocess, its exit code, stderr.

Every broken file is one small edit of a real paper config. Each must give one clear line
per problem naming the field, a non-zero exit, and no traceback. The subprocesses run in
parallel (each one imports numpy and pydantic), once per module.
"""

from __future__ import annotations

import resource
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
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
_LEADER_VELOCITIES = ("u = 15.0                      # u_rlv, cm/s (Table 2)\n"
                      "omega = -0.1                  # ω_rlv, rad/s (Table 2)")

def _obstacles(*tables: str) -> str:
    return "".join(f"[[obstacles]]\n{t}\n" for t in tables)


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
    "obstacles_overlap": Case(ONE, (("follower = 1", "follower = 1\n" + _obstacles(
        "center = [300.0, 300.0]\nradius = 30.0", "ends = [[330.0, 200.0], [330.0, 400.0]]\n"
        "radius = 5.0")),), (("obstacles[0], obstacles[1]", "overlap"),)),
    "robot_starts_in_obstacle": Case(ONE, (("follower = 1", "follower = 1\n" + _obstacles(
        "center = [120.0, 10.0]\nradius = 20.0")),),
        (("robots[1].start", "inside obstacles[0]"),)),
    "obstacle_of_two_shapes": Case(ONE, (("follower = 1", "follower = 1\n" + _obstacles(
        "center = [500.0, 500.0]\nends = [[0.0, 600.0], [10.0, 600.0]]\nradius = 5.0")),),
        (("obstacles[0]", "center", "ends", "both"),)),
    "avoidance_beyond_R_s": Case(ONE, (("follower = 1", "follower = 1\n[avoidance]\n"
                                        "reach = 600.0"),),
                                 (("avoidance.reach", "R_s"),)),
    "leader_follows_missing_robot": Case(TWO, (("follower = 2", "follower = 7"),),
                                         (("leaders[1].follower", "robot 7"),)),
    "bad_toml": Case(ONE, (("[run]", "[run"),),
                     (("invalid TOML", "line 5"),)),
    "leader_too_fast": Case(ONE, (("u = 15.0 ", "u = 100.0 "),),
                            (("leaders[0]", "speed of 100", "robot.max_wheel_speed"),)),
    "leader_turn_too_tight": Case(ONE, (("omega = -0.1 ", "omega = -8.0 "),),
                                  (("leaders[0]", "turn of -8", "tighter"),)),
    "segment_with_nan": Case(ONE, ((_LEADER_VELOCITIES,
                                    "segments = [{ duration = 20.0, u = nan, omega = 0.0 }]"),),
                             (("leaders[0].segments[0].u", "finite"),)),
    "waypoints_closer_than_a_tick": Case(
        ONE, ((_LEADER_VELOCITIES, "waypoints = { points = [[0.0, 0.1], [100.0, 100.0]], "
               "speed = 15.0 }"),),
        (("leaders[0].waypoints.points[0]", "0.1 from its start", "a tick's travel"),)),
    "two_paths": Case(ONE, (("u = 15.0 ", "segments = [{ duration = 1.0, u = 1.0, omega = 0.0 }]"
                             "\nu = 15.0 "),),
                      (("leaders[0]", "one path", "u, omega, segments"),)),
    "lemniscate_too_fast": Case(ONE, ((_LEADER_VELOCITIES,
                                       "lemniscate = { a = 500.0, period = 20.0 }"),),
                                (("leaders[0]", "speed of 222", "max_wheel_speed"),)),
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
    # Limits of what a run can do, checked where the config enters (issue 18).
    "dt_1e-300": Case(ONE, (("dt = 0.01 ", "dt = 1e-300 "),),
                      (("run.duration / run.dt", "1.2e+302 ticks", "10,000,000"),)),
    "duration_1e12": Case(ONE, (("duration = 120.0 ", "duration = 1e12 "),),
                          (("run.duration / run.dt", "1e+14 ticks", "10,000,000"),)),
    "ticks_1e8": Case(ONE, (("dt = 0.01 ", "dt = 1e-6 "),),
                      (("run.duration / run.dt", "1.2e+08 ticks", "10,000,000"),)),
    "start_1e300": Case(ONE, (("start = [125.0, 0.0, 0.0]", "start = [1e300, 0.0, 0.0]"),),
                        (("robots[1].start[0]", "1e+300", "±1e+12", "wire"),)),
    "start_at_the_wire_edge": Case(
        ONE, (("start = [125.0, 0.0, 0.0]", "start = [999999999999.0, 0.0, 0.0]"),),
        (("robots[1].start", "can reach", "±1e+12", "wire"),)),
    "leader_speed_beyond_the_wire": Case(ONE, (("u = 15.0 ", "u = 1e13 "),),
                                         (("leaders[0].u", "±1e+12", "wire"),)),
    "robot_id_2_63": Case(ONE, (("id = 3\n", "id = 9223372036854775808\n"),),
                          (("robots[2].id", "2147483647"),)),
    "zenoh_mode_banana": Case(ONE, (("[run]", '[zenoh]\nmode = "banana"\n\n[run]'),),
                              (("zenoh.mode", "banana", "router", "client"),)),
}



WARNINGS: dict[str, Case] = {
    # §6.2's condition for keeping the orientation, not for running: warned, not refused.
    "leaders_different_velocities": Case(TWO, (("# C_lv2\nu = 15.0", "# C_lv2\nu = 20.0"),),
                                         (("leaders[1]", "path differs", "leaders[0]"),)),
    "leaders_not_r_d_apart": Case(TWO, (("[80.0, 125.0, 0.0]", "[100.0, 125.0, 0.0]"),),
                                  (("leaders[0].start", "leaders[1].start", "100", "r_d"),)),
    # §6.1's leader circles (150, 0) at radius 150: a disc on its circle is in its way.
    "leader_through_obstacle": Case(ONE, (("follower = 1", "follower = 1\n" + _obstacles(
        "center = [150.0, 150.0]\nradius = 20.0")),),
        (("leaders[0]", "runs through obstacles[0]", "t = 14.4 s", "cannot follow"),)),
    # Two groups' leaders, one on a schedule: each group follows its own; no orientation claim.
    "leaders_on_different_paths": Case(TWO, (("# C_lv2\nu = 15.0\nomega = -0.1", "# C_lv2\n"
                                              "segments = [{ duration = 9.0, u = 15.0, "
                                              "omega = -0.1 }, { duration = 1.0, u = 5.0, "
                                              "omega = 0.0 }]"),),
                                       (("leaders[1]", "path differs", "leaders[0]"),)),
}


@dataclass(frozen=True)
class Result:
    path: Path
    returncode: int
    stdout: str
    stderr: str


_MEMORY = 4 << 30
"""Address space each check may use: a check that reads a file without end fails, not the
machine."""


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (_MEMORY, _MEMORY))


def _check(paths: list[Path]) -> list[Result]:
    procs = [subprocess.Popen([sys.executable, "-m", "launcher.cli", "check", str(p)],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                              preexec_fn=_limit_memory)
             for p in paths]
    results = []
    for p, proc in zip(paths, procs, strict=True):
        out, err = proc.communicate(timeout=300)  # ~30 at once on a busy 2-core machine
        results.append(Result(p, proc.returncode, out, err))
    return results


def _edit(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times"
    return text.replace(old, new)


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory, configs_dir: Path) -> dict[str, Result]:
    tmp = tmp_path_factory.mktemp("configs")
    paths: dict[str, Path] = {}
    for name, case in (CASES | {f"warn_{k}": c for k, c in WARNINGS.items()}).items():
        text = (configs_dir / case.base).read_text(encoding="utf-8")
        for old, new in case.edits:
            text = _edit(text, old, new)
        paths[name] = tmp / f"{name}.toml"
        paths[name].write_text(text, encoding="utf-8")
    paths["missing_file"] = tmp / "no_such_config.toml"
    one = (configs_dir / ONE).read_text(encoding="utf-8")
    for name, data in (("utf16", one.encode("utf-16")), ("bom", one.encode("utf-8-sig")),
                       ("binary", np.random.default_rng(18).bytes(3000))):
        paths[name] = tmp / f"{name}.toml"
        paths[name].write_bytes(data)
    paths["dev_zero"] = Path("/dev/zero")
    paths["ten_million_ticks"] = tmp / "ten_million_ticks.toml"
    paths["ten_million_ticks"].write_text(_edit((configs_dir / TWO).read_text(encoding="utf-8"),
                                                "duration = 120.0 ", "duration = 1e5 "))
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


@pytest.mark.parametrize("name", list(WARNINGS))
def test_warned_config_runs(results: dict[str, Result], name: str) -> None:
    r = results[f"warn_{name}"]
    assert r.returncode == 0, r.stderr
    assert ": ok (3 robots" in r.stdout
    lines = [line.removeprefix(f"warning: {r.path}: ") for line in r.stderr.splitlines()]
    (parts,) = WARNINGS[name].expect
    assert len(lines) == 1 and all(part in lines[0] for part in parts), lines


def test_missing_file(results: dict[str, Result]) -> None:
    (line,) = _error_lines(results["missing_file"])
    assert "cannot read" in line


def test_a_bom_is_accepted(results: dict[str, Result]) -> None:
    r = results["bom"]
    assert r.returncode == 0 and r.stderr == "", r.stderr
    assert ": ok (3 robots" in r.stdout


@pytest.mark.parametrize(("name", "why"), [
    ("utf16", "not UTF-8 text (UTF-16? save it as UTF-8)"),
    ("binary", "not UTF-8 text"),
    ("dev_zero", "not a config: more than"),
])
def test_a_file_that_is_not_utf8_text_is_one_line(results: dict[str, Result], name: str,
                                                  why: str) -> None:
    (line,) = _error_lines(results[name])
    assert why in line, line


def test_the_ok_line_tells_the_trajectory_size(results: dict[str, Result]) -> None:
    """12,001 ticks x 3 robots x (3 pose + 2 applied) doubles, plus the leader's poses and t."""
    r = results["good_one_leader"]
    assert "trajectory 1.8 MB" in r.stdout, r.stdout


def test_a_run_at_the_tick_limit_passes_with_its_size(results: dict[str, Result]) -> None:
    """10^7 ticks is allowed; its 1.76 GB of trajectory is said on stderr."""
    r = results["ten_million_ticks"]
    assert r.returncode == 0 and "10000000 ticks of 0.01 s" in r.stdout, r.stderr
    assert r.stderr == (f"warning: {r.path}: the run's trajectory takes 1,760.0 MB of memory "
                        "and as much in trajectory.npz\n")
