"""docs/python.md's examples run: its ```python blocks executed in order, in one namespace,
from the repository's root (the blocks marked {up} start `swarm up`: the slow tier)."""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "python.md"
_BLOCK = re.compile(r"^```python( \{up\})?\n(.*?)^```$", re.M | re.S)


def _blocks(with_up: bool) -> list[str]:
    blocks = [(bool(m.group(1)), m.group(2)) for m in _BLOCK.finditer(PAGE.read_text())]
    assert len(blocks) >= 10 and any(up for up, _ in blocks)
    return [code for up, code in blocks if with_up or not up]


def _run(blocks: list[str], monkeypatch: pytest.MonkeyPatch) -> dict[str, object]:
    monkeypatch.chdir(ROOT)
    monkeypatch.setenv("MPLBACKEND", "agg")
    shutil.rmtree("/tmp/swarmlab-up", ignore_errors=True)
    namespace: dict[str, object] = {}
    for n, code in enumerate(blocks):
        try:
            exec(compile(code, f"{PAGE}:block {n + 1}", "exec"), namespace)
        except Exception as err:  # the block's number, for the reader of the failure
            raise AssertionError(f"docs/python.md block {n + 1} failed: {err!r}\n{code}") from err
    return namespace


def test_the_pages_examples_run(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture):
    ns = _run(_blocks(with_up=False), monkeypatch)
    out = capsys.readouterr().out
    assert "(501, 3, 3)" in out  # one_leader for 5 s: 500 ticks of 3 robots
    assert set(ns["figures"]) == {"trajectories", "distances", "potential", "tracking"}
    for made in ("/tmp/one_leader.npz", "/tmp/trajectories.pdf", "/tmp/two_leaders.gif"):
        assert os.path.getsize(made) > 1000


@pytest.mark.slow
def test_the_pages_examples_run_with_swarm_up(monkeypatch: pytest.MonkeyPatch):
    ns = _run(_blocks(with_up=True), monkeypatch)
    assert (ns["processes"].directory / "log.mcap").is_file()


def test_the_readmes_three_lines_run(monkeypatch: pytest.MonkeyPatch, tmp_path: Path):
    (code,) = [m.group(2) for m in _BLOCK.finditer((ROOT / "README.md").read_text())]
    assert len(code.strip().splitlines()) == 3
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "agg")
    exec(compile(code, "README.md", "exec"), {})
    assert (tmp_path / "distances.pdf").read_bytes().startswith(b"%PDF")
