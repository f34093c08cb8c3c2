"""`swarm gen`: a config that `swarm check` accepts, or one line saying which argument is wrong."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from swarm.config.model import load_config

from ..conftest import SWARM


def _gen(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*SWARM, "gen", *args], capture_output=True, text=True, timeout=60)


def test_gen_writes_a_config_that_loads(tmp_path: Path):
    out = tmp_path / "g.toml"
    res = _gen("12", "--seed", "3", "--groups", "2", "--leader", "-o", str(out))
    assert res.returncode == 0, res.stderr
    cfg = load_config(out)
    assert [r.id for r in cfg.robots] == list(range(1, 13))
    assert [ld.follower for ld in cfg.leaders] == [1]


@pytest.mark.parametrize(("args", "names"), [
    (["0"], "argument n: 0 must be at least 1"),
    (["-2"], "argument n: -2 must be at least 1"),
    (["3", "--groups", "0"], "argument --groups: 0 must be at least 1"),
    (["3", "--spacing", "-5"], "argument --spacing: -5 must be above 0"),
    (["3", "--duration", "nan"], "argument --duration: nan is not a finite number"),
    (["3", "--seed", "x"], "argument --seed: 'x' is not a number"),
])
def test_gen_refuses_a_bad_argument_as_usage(tmp_path: Path, args: list[str], names: str):
    out = tmp_path / "g.toml"
    res = _gen(*args, "-o", str(out))
    assert res.returncode == 2 and names in res.stderr
    assert "Traceback" not in res.stderr and not out.exists()


@pytest.mark.parametrize(("args", "says"), [
    # 50 robots cannot be 80 cm apart with 60 cm of square side each: it used to loop forever.
    (["50", "--spacing", "60"], "error: --spacing 60: placed "),
    (["3", "--groups", "5"], "error: --groups 5: more groups than robots (3)"),
])
def test_gen_refuses_a_swarm_that_cannot_be_made(tmp_path: Path, args: list[str], says: str):
    out = tmp_path / "g.toml"
    res = _gen(*args, "-o", str(out))
    assert res.returncode == 1 and res.stderr.startswith(says), res.stderr
    assert len(res.stderr.splitlines()) == 1 and not out.exists()


def test_an_existing_file_is_kept_unless_forced(tmp_path: Path):
    out = tmp_path / "mine.toml"
    out.write_text("# my own config\n")
    res = _gen("3", "-o", str(out))
    assert res.returncode == 1
    assert res.stderr == f"error: -o {out}: exists already (--force replaces it)\n"
    assert out.read_text() == "# my own config\n"
    res = _gen("3", "-o", str(out), "--force")
    assert res.returncode == 0, res.stderr
    assert "[[robots]]" in out.read_text()
