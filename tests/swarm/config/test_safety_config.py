"""The ``[safety]`` table (swarm/config/safety.py): each problem one line naming the field,
and ``[ros2] require_safety`` refusing real robots without the filter, at ``swarm check``."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from swarm.config.model import ConfigError, parse_config

ROOT = Path(__file__).parents[3]
CONFIGS = ROOT / "configs"


def _doc(**safety: object) -> dict[str, object]:
    doc = tomllib.loads((CONFIGS / "one_leader.toml").read_text())
    doc["safety"] = {"radius": 35.0, **safety}
    return doc


def test_safety_table_is_checked_one_line_each() -> None:
    with pytest.raises(ConfigError) as err:
        parse_config(_doc(radius=75.0))
    assert err.value.problems == [
        "safety.radius: radius + 2 projection = 75 + 2 x 4 must be below potential.r_d = 80 "
        "(the formation would push robots into the filter)"]
    with pytest.raises(ConfigError) as err:
        parse_config(_doc(gain=0.2))
    assert len(err.value.problems) == 1 and err.value.problems[0].startswith("safety.gain:")
    with pytest.raises(ConfigError) as err:
        parse_config(_doc(radius=-1.0))
    assert err.value.problems[0].startswith("safety.radius")
    doc = _doc(radius=130.0)
    doc["potential"] = {**doc["potential"], "r_d": 200.0}  # type: ignore[dict-item]
    with pytest.raises(ConfigError) as err:
        parse_config(doc)
    assert ("robots[0].start, robots[1].start: robots 1 and 2 start 125 apart, not farther "
            "than safety.radius = 130") in err.value.problems




def test_a_start_inside_an_obstacles_margin_is_refused_with_the_filter_only() -> None:
    """Robot 2 starts at (125, 0) heading +y, its projected point (125, 4): a disc of radius
    20 at (89.5, 44.6) puts that point 53.9 from the disc's centre, inside 20 + 35 + 4."""
    doc = _doc()
    doc["obstacles"] = [{"center": [89.5, 44.6], "radius": 20.0}]
    with pytest.raises(ConfigError) as err:
        parse_config(doc)
    assert err.value.problems == [
        "robots[1].start: the centre 37.0036 from obstacles[0]'s surface puts the point 4 ahead "
        "of it within safety.radius + projection = 35 + 4 of that surface, where the safety "
        "filter may stop the robot for good: start it farther away"]
    del doc["safety"]
    assert parse_config(doc).obstacles  # the law's term alone: nothing to refuse
    doc["safety"] = {"radius": 35.0}
    doc["obstacles"] = [{"center": [89.5, 55.0], "radius": 20.0}]  # 60.6 from (125, 4)
    assert parse_config(doc).safety is not None


def test_a_gain_that_could_close_the_margin_between_two_commands_is_refused() -> None:
    doc = _doc(gain=60.0)
    doc["run"] = {**doc["run"], "mode": "realtime"}  # type: ignore[dict-item]
    doc["realtime"] = {"control_rate": 50.0}
    with pytest.raises(ConfigError) as err:
        parse_config(doc)
    assert err.value.problems == [
        "safety.gain: 60 1/s with commands held 0.02 s (gain x period = 1.2) lets a pair close "
        "the whole safety margin between two commands: keep it below 1 / period"]
    doc["realtime"] = {"control_rate": 100.0}
    assert parse_config(doc).safety is not None


def test_defaults_are_a_quarter_axle_and_gain_10() -> None:
    s = parse_config(_doc()).safety
    assert s is not None and s.distance(16.0) == 4.0 and s.gain == 10.0


def _check(path: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "launcher.cli", "check", str(path)], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)


def test_require_safety_refuses_real_robots_without_the_filter(tmp_path: Path) -> None:
    text = (CONFIGS / "turtlebots.toml").read_text().replace("[ros2]\n",
                                                             "[ros2]\nrequire_safety = true\n", 1)
    bare = tmp_path / "bare.toml"
    bare.write_text(text)
    out = _check(bare)
    assert out.returncode != 0 and "Traceback" not in out.stderr
    assert out.stderr.strip().splitlines() == [
        f"error: {bare}: ros2.require_safety: robots [1, 2, 3] are real (ROS 2) and this config "
        "has no [safety] table: add one (e.g. [safety] radius = ...)"]
    filtered = tmp_path / "filtered.toml"
    filtered.write_text(text + "\n[safety]\nradius = 0.2\n")
    assert _check(filtered).returncode == 0
    # Simulated robots are not asked: the flag is about real ones.
    doc = _doc()
    del doc["safety"]
    doc["ros2"] = {"require_safety": True}
    assert parse_config(doc).safety is None
