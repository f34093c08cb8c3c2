"""Fixtures shared by the unit tests (the paper's config files and a config builder), and the
fast tier's boundary: every test under ``tests/integration/`` starts a real process tree, so it
is ``slow``; elsewhere a test says so with ``@pytest.mark.slow`` itself."""

from __future__ import annotations

import copy
import subprocess
import sys
import tomllib
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import pytest

from swarm.config.model import Config, parse_config

ROOT = Path(__file__).resolve().parents[1]
"""The repository's root (the checkout under test)."""
CONFIGS = ROOT / "configs"
SWARM = [sys.executable, "-m", "launcher.cli"]
"""The ``swarm`` command, run by this interpreter (so of the checkout it imports)."""
_PROCESS_TREES = Path(__file__).resolve().parent / "integration"

Pose = Sequence[float]
ConfigFactory = Callable[..., Config]


def swarm(*args: str, cwd: Path = ROOT, timeout: float = 300,
          **kw: Any) -> subprocess.CompletedProcess[str]:
    """``swarm ARGS`` as a user runs it, in ``cwd``, its output captured as text (``kw``: more
    of :func:`subprocess.run`'s arguments)."""
    return subprocess.run([*SWARM, *args], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout, **kw)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if item.path.is_relative_to(_PROCESS_TREES):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def configs_dir() -> Path:
    return CONFIGS


@pytest.fixture(scope="session")
def paper_dict() -> dict[str, Any]:
    """The parsed TOML of the §6.1 config (cm, s): the base every built config starts from."""
    with open(CONFIGS / "one_leader.toml", "rb") as f:
        return tomllib.load(f)


@pytest.fixture(scope="session")
def make_config(paper_dict: dict[str, Any]) -> ConfigFactory:
    """Build a validated Config from the §6.1 file with other robots, leaders and sections.

    ``make_config(robots, leaders=(), run=..., robot=..., formation=...)``: robots are start
    poses (ids 1, 2, ... in order), leaders are dicts of LeaderConfig fields, and each
    keyword updates that table of the file (the rest of the table is kept).
    """

    def build(
        robots: Sequence[Pose], leaders: Sequence[dict[str, Any]] = (), **tables: dict[str, Any]
    ) -> Config:
        data = copy.deepcopy(paper_dict)
        data["robots"] = [
            {"id": k + 1, "start": [float(v) for v in pose]} for k, pose in enumerate(robots)
        ]
        data["leaders"] = [dict(lv) for lv in leaders]
        for name, update in tables.items():
            data[name] = {**data[name], **update}
        return parse_config(data)

    return build
