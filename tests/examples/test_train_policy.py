"""examples/train_policy.py as a user runs it, shortened: it writes a weights file the policy
controller loads, and the same command writes the same file (seeded, to the bit)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from swarm.law.policy import load_policy, obs_size
from tests.conftest import CONFIGS, ROOT


def _train(tmp_path: Path, out: str) -> subprocess.CompletedProcess[str]:
    cfg = tmp_path / "short.toml"
    cfg.write_text((CONFIGS / "policy.toml").read_text().replace(
        "duration = 30.0", "duration = 2.0").replace(
        '"../examples/policy.py:control"', f'"{ROOT / "examples" / "policy.py"}:control"'))
    return subprocess.run([sys.executable, str(ROOT / "examples" / "train_policy.py"),
                           str(cfg), "-o", str(tmp_path / out), "--generations", "3",
                           "--population", "4", "--hidden", "4", "--workers", "1"],
                          capture_output=True, text=True, timeout=300)


def test_training_writes_a_loadable_policy_and_repeats_to_the_bit(tmp_path: Path):
    done = _train(tmp_path, "a.json")
    assert done.returncode == 0, done.stderr
    assert "generation   0: return" in done.stdout and "generation   2: return" in done.stdout
    policy = load_policy(tmp_path / "a.json")
    assert policy.neighbours == 2 and policy.scale == 80.0
    assert [len(w[0]) for w, _ in policy.layers] == [obs_size(2), 4]
    assert _train(tmp_path, "b.json").returncode == 0
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()


def test_a_config_that_is_not_one_is_refused_in_one_line(tmp_path: Path):
    (tmp_path / "bad.toml").write_text("[run]\nduration = -1\n")
    done = subprocess.run([sys.executable, str(ROOT / "examples" / "train_policy.py"),
                           str(tmp_path / "bad.toml"), "-o", str(tmp_path / "w.json")],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert done.stderr.startswith("error: ") and str(tmp_path / "bad.toml") in done.stderr
    assert not (tmp_path / "w.json").exists()
