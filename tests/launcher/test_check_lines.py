"""The smaller items of issue 28, finding 7, as a user meets them: a length unit the log
cannot convert for Foxglove, a wheel lag longer than the run, a one-robot run's summary."""

from __future__ import annotations

from pathlib import Path

from ..conftest import CONFIGS, swarm


def _config(tmp_path: Path, old: str, new: str, extra: str = "") -> Path:
    text = (CONFIGS / "two_leaders.toml").read_text()
    assert old in text
    path = tmp_path / "c.toml"
    path.write_text(text.replace(old, new, 1) + extra)
    return path


def test_a_length_unit_by_its_name_converts_and_an_unknown_one_is_refused(tmp_path: Path) -> None:
    named = _config(tmp_path, 'length_unit = "cm"', 'length_unit = "centimetres"')
    assert swarm("check", str(named), cwd=tmp_path).returncode == 0
    from runlog.derive import metres_per_unit

    assert metres_per_unit("centimetres") == 0.01
    odd = _config(tmp_path, 'length_unit = "cm"', 'length_unit = "furlongs"')
    done = swarm("check", str(odd), cwd=tmp_path)
    assert done.returncode == 1
    line, = done.stderr.splitlines()
    assert "run.length_unit: 'furlongs' is not a length unit" in line


def test_a_wheel_lag_longer_than_the_run_is_refused(tmp_path: Path) -> None:
    cfg = _config(tmp_path, "duration = 120.0", "duration = 10.0",
                  "\n[realism]\nwheel_lag = 1e9\n")
    done = swarm("check", str(cfg), cwd=tmp_path)
    assert done.returncode == 1, done.stdout
    line, = done.stderr.splitlines()
    assert "realism.wheel_lag: 1e+09 s is not shorter than the run" in line


def test_a_one_robot_run_names_no_minimum_distance(tmp_path: Path) -> None:
    text = (CONFIGS / "one_leader.toml").read_text()
    head, _, _ = text.partition("[[robots]]")
    cfg = tmp_path / "one.toml"
    cfg.write_text(head.replace("duration = 120.0", "duration = 1.0")
                   + "[[robots]]\nid = 1\nstart = [0.0, 0.0, 0.0]\n")
    done = swarm("sim", str(cfg), "-o", str(tmp_path / "one.npz"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "minimum distance: none (one robot: no pair to collide)" in done.stdout
    assert "inf" not in done.stdout
