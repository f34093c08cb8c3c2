"""Harness for the log library's tests: a short §6.2 run as the runtime's wire messages,
and a log of it written offline (no Zenoh) as the recorder process would write it.

The recorder role's tests (tests/recorder/) use the same scenario.
"""

from __future__ import annotations

import re
import time
import tomllib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pytest

from runlog.logfile import LogWriter
from runlog.recording import Recording, decode_sample
from swarm.config.model import Config, parse_config
from swarm.sim.run import simulate
from swarm.sim.trajectory import Trajectory
from swarm.wire.codec import encode
from swarm.wire.messages import Message
from tests.synthetic import runtime_messages

# Re-exported (the tests here have long imported them from this conftest): defined once, in
# tests/conftest.py.
from ..conftest import CONFIGS as CONFIGS
from ..conftest import ROOT as ROOT

DURATION = 1.5
"""Seconds of the §6.2 run the tests record: 150 ticks, about 1,800 wire messages."""


def short_config(dst: Path, duration: float = DURATION, mode: str = "lockstep") -> Path:
    """configs/two_leaders.toml with a shorter [run] duration (and the given mode)."""
    text = (CONFIGS / "two_leaders.toml").read_text()
    text = re.sub(r"(?m)^duration\s*=.*$", f"duration = {duration!r}", text, count=1)
    text = re.sub(r'(?m)^mode\s*=.*$', f'mode = "{mode}"', text, count=1)
    dst.write_text(text)
    return dst


@dataclass(frozen=True)
class Scenario:
    config_path: Path
    cfg: Config
    traj: Trajectory
    messages: list[tuple[str, Message]]


@pytest.fixture(scope="session")
def scenario(tmp_path_factory: pytest.TempPathFactory) -> Scenario:
    path = short_config(tmp_path_factory.mktemp("cfg") / "two_leaders_short.toml")
    cfg = parse_config(tomllib.loads(path.read_text()))
    traj = simulate(cfg)
    return Scenario(path, cfg, traj, list(runtime_messages(traj)))


def write_log(path: Path, sc: Scenario, messages: list[tuple[str, Message]] | None = None,
              extra: Sequence[tuple[str, bytes]] = ()) -> Path:
    """Record ``messages`` (default: the scenario's) into ``path`` without Zenoh."""
    writer = LogWriter(path)
    rec = Recording(writer, sc.cfg, run_id="offline", config_text=sc.config_path.read_bytes(),
                    config_path=str(sc.config_path))
    for n, (topic, msg) in enumerate(messages if messages is not None else sc.messages):
        rec.add(decode_sample(topic, encode(msg), time.time_ns()))
        if n % 300 == 299:
            writer.flush()  # as the recorder process does every FLUSH_INTERVAL
    for topic, payload in extra:
        rec.add(decode_sample(topic, payload, time.time_ns()))
    rec.finish("test")
    return path


@pytest.fixture(scope="session")
def good_log(scenario: Scenario, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The scenario recorded offline (no Zenoh), as the recorder process would write it."""
    return write_log(tmp_path_factory.mktemp("log") / "good.mcap", scenario)


@pytest.fixture(scope="session")
def viewer_modules() -> Path:
    """node_modules with the pinned Foxglove Studio build, React and playwright-core, and
    Chromium and Node present (tests/runlog/viewer_harness.py); skips when impossible."""
    from .viewer_harness import viewer_modules as install

    return install()
