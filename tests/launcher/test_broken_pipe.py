"""A reader that goes away (`swarm sim CONFIG | head -1`) ends the command quietly."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from ..conftest import ROOT


def test_a_closed_stdout_is_not_a_traceback(tmp_path: Path) -> None:
    text = (ROOT / "configs" / "two_leaders.toml").read_text().replace(
        "duration = 120.0", "duration = 0.5")
    cfg = tmp_path / "short.toml"
    cfg.write_text(text)
    proc = subprocess.Popen([sys.executable, "-m", "launcher.cli", "sim", str(cfg), "-o",
                             str(tmp_path / "t.npz"), "--no-progress"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # the reader is gone before the first line
    err = proc.stderr.read()
    assert proc.wait(timeout=120) == 141, err
    assert "Traceback" not in err and "BrokenPipeError" not in err
    assert (tmp_path / "t.npz").stat().st_size > 0  # the work itself was done
