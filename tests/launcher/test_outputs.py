"""Outputs never clobber inputs, and nothing is created before every argument is valid.

Each command runs as a user runs it (a subprocess in a scratch directory); the test checks
its exit code, its one error line, and what it left on disk: the inputs unchanged, no
directory made.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from ..conftest import CONFIGS, swarm


def _one_line(done: subprocess.CompletedProcess[str], code: int, *parts: str) -> str:
    """The one error line (after argparse's usage lines for a usage error, exit code 2)."""
    assert done.returncode == code, done.stdout + done.stderr
    assert "Traceback" not in done.stderr, done.stderr
    lines = done.stderr.splitlines()
    if code == 2:
        assert lines[0].startswith("usage: "), done.stderr
    else:
        assert len(lines) == 1, done.stderr
    assert all(p in lines[-1] for p in parts), done.stderr
    return lines[-1]


@pytest.fixture
def config(tmp_path: Path) -> Path:
    """A copy of a paper config in the scratch directory (the input to protect)."""
    cfg = tmp_path / "cfg.toml"
    cfg.write_text((CONFIGS / "one_leader.toml").read_text().replace(
        "duration = 120.0 ", "duration = 0.5 "))
    return cfg


def _tree(root: Path) -> dict[str, bytes | None]:
    """Every path under ``root``, with a file's bytes (None for a directory)."""
    return {str(p.relative_to(root)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(root.rglob("*"))}


def test_sim_output_may_not_be_its_config(tmp_path: Path, config: Path) -> None:
    before = _tree(tmp_path)
    _one_line(swarm("sim", str(config), "-o", "cfg.toml", cwd=tmp_path), 1,
              "-o cfg.toml", "is the config")
    assert _tree(tmp_path) == before


def test_sim_output_in_a_missing_directory_is_refused(tmp_path: Path, config: Path) -> None:
    before = _tree(tmp_path)
    _one_line(swarm("sim", str(config), "-o", "no/such/dir/x.npz", cwd=tmp_path), 1,
              "-o no/such/dir/x.npz", "no/such/dir", "does not exist")
    assert _tree(tmp_path) == before


def test_up_refuses_an_existing_run_directory(tmp_path: Path, config: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "log.mcap").write_bytes(b"a previous run's log")
    before = _tree(tmp_path)
    _one_line(swarm("up", str(config), "--out", "run", cwd=tmp_path), 1,
              "--out run", "exists", "--overwrite")
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("out", ["no/such/run", "cfg.toml"])
def test_up_refuses_an_out_it_cannot_make(tmp_path: Path, config: Path, out: str) -> None:
    before = _tree(tmp_path)
    _one_line(swarm("up", str(config), "--out", out, cwd=tmp_path), 1, f"--out {out}")
    assert _tree(tmp_path) == before


def test_up_overwrite_refuses_a_run_directory_holding_an_input(tmp_path: Path) -> None:
    run = tmp_path / "run"
    (run / "secrets").mkdir(parents=True)
    cfg = run / "secrets" / "cfg.toml"  # swarm up removes a previous run's secrets
    cfg.write_text((CONFIGS / "one_leader.toml").read_text())
    before = _tree(tmp_path)
    _one_line(swarm("up", str(cfg), "--out", "run", "--overwrite", cwd=tmp_path), 1,
              "--out run", "holds an input", str(cfg))
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("run_id", ["x/**", "a/b*", "", "r$1", "x?"])
def test_up_refuses_a_run_id_that_is_not_one_key_chunk(tmp_path: Path, config: Path,
                                                        run_id: str) -> None:
    before = _tree(tmp_path)
    _one_line(swarm("up", str(config), "--run-id", run_id, cwd=tmp_path), 2,
              "argument --run-id", "one key chunk")
    assert _tree(tmp_path) == before


@pytest.mark.parametrize(("args", "why"), [
    (["--run-id", "a/b*"], "argument --run-id"),
    (["--speed", "nan"], "argument --speed: nan is not a finite number"),
    (["--speed", "-1"], "argument --speed: -1 must be at least 0"),
    (["--wait-for", "-1"], "argument --wait-for: -1 must be at least 0"),
    (["--wait-timeout", "inf"], "argument --wait-timeout: inf is not a finite number"),
])
def test_replay_refuses_a_bad_option_before_opening_anything(tmp_path: Path, args: list[str],
                                                             why: str) -> None:
    log = tmp_path / "log.mcap"
    log.write_bytes(b"")  # never read: the arguments are refused first
    _one_line(swarm("replay", str(log), *args, cwd=tmp_path), 2, why)


def test_a_role_may_not_write_over_its_config(tmp_path: Path, config: Path) -> None:
    before = _tree(tmp_path)
    _one_line(swarm("recorder", str(config), "--connect", "tcp/127.0.0.1:9", "--run-id", "x",
                    "-o", str(config), cwd=tmp_path), 1, "--output", "is the config")
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("command", ["secrets", "certs"])
def test_run_files_in_a_missing_directory_are_refused(tmp_path: Path, config: Path,
                                                      command: str) -> None:
    before = _tree(tmp_path)
    _one_line(swarm(command, str(config), "--run-id", "r1", "-o", "no/such/dir", cwd=tmp_path), 1,
              "-o no/such/dir", "its directory no/such does not exist")
    assert _tree(tmp_path) == before
