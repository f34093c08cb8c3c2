"""The offline tools load nothing of Zenoh: ``swarm sweep``, the log tools (all but ``swarm
replay``, which publishes on Zenoh), ``swarm sim``'s modules. Each is imported in a fresh
interpreter, which then says whether any ``zenoh`` module was loaded (import-linter's
contract says the same of the import graph; this checks what a process really loads)."""

from __future__ import annotations

import subprocess
import sys

import pytest

OFFLINE = [
    "sweep.cli", "sweep.runner", "sweep.engine", "sweep.figures", "sweep.plot",
    "runlog.cli", "runlog.loginfo", "runlog.verify", "runlog.readback", "runlog.plot",
    "runlog.realism", "runlog.layout",
    "runlog.rosbag.export",
    "swarm.sim.run", "swarm.analysis.metrics", "swarm.config.model",
]

_LOADED = "import sys, {0}; print(sorted(m for m in sys.modules if m.split('.')[0] == 'zenoh'))"


@pytest.mark.parametrize("module", OFFLINE)
def test_an_offline_tool_loads_no_zenoh(module: str) -> None:
    out = subprocess.run([sys.executable, "-c", _LOADED.format(module)], capture_output=True,
                         text=True, timeout=60, check=True)
    assert out.stdout.strip() == "[]", out.stdout


def test_the_check_can_see_zenoh_where_it_is_loaded() -> None:
    """The same check on a module that does load Zenoh: it must say so."""
    out = subprocess.run([sys.executable, "-c", _LOADED.format("runlog.replay")],
                         capture_output=True, text=True, timeout=60, check=True)
    assert "'zenoh'" in out.stdout
