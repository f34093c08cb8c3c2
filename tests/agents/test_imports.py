"""An agent process loads no numpy: its law is plain floats (swarm.law.control, swarm.law.gradient,
swarm.law.wheels), and numpy alone is about 15 MB of an agent's resident memory (bench memory)."""

from __future__ import annotations

import subprocess
import sys

from ..conftest import ROOT

AGENT_WORK = """
import sys
from agents.agent import main  # what `python -m agents` (agents/__main__.py) imports
from swarm.config.model import load_config
from swarm.law.control import Reference, control_step
from swarm.law.params import LawParams
cfg = load_config(sys.argv[1])
cmd = control_step(2, 0, 0.0, (0.0, 0.0, 0.1), [1, 3], [(60.0, 10.0), (500.0, 0.0)],
                   Reference(5.0, 5.0, 0.0, 15.0, 0.0), LawParams.of(cfg))
assert cmd.neighbours == [1], cmd
print(sorted(m for m in sys.modules if m == "numpy" or m.startswith("numpy.")))
"""

def test_agent_role_imports_no_numpy() -> None:
    """The agent's modules, its config (validated, as every role does) and one control step."""
    out = subprocess.run([sys.executable, "-c", AGENT_WORK, str(ROOT / "configs" /
                                                              "two_leaders.toml")],
                         cwd=ROOT, capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == "[]", out.stdout
