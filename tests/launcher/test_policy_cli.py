"""The policy controller (examples/policy.py) as ``swarm check`` meets it: a weights file of
the wrong shape, NaN weights, or an observation layout other than the config's neighbour
slots, one line each, exit 1."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _check(tmp_path: Path, doc: dict, neighbours: int = 2) -> subprocess.CompletedProcess[str]:
    weights = tmp_path / "w.json"
    weights.write_text(json.dumps(doc))
    text = (ROOT / "configs" / "policy.toml").read_text()
    text = text.replace('"../examples/policy.py:control"',
                        f'"{ROOT / "examples" / "policy.py"}:control"')
    text = text.replace('"../configs/policy_weights.json"', f'"{weights}"')
    text = text.replace("neighbours = 2 ", f"neighbours = {neighbours} ")
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    return subprocess.run([sys.executable, "-m", "launcher.cli", "check", str(cfg)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)


def _shipped() -> dict:
    return json.loads((ROOT / "configs" / "policy_weights.json").read_text())


def _refused(done: subprocess.CompletedProcess[str]) -> str:
    assert done.returncode == 1, done.stdout
    line, = done.stderr.splitlines()
    return line


def test_check_accepts_the_shipped_weights(tmp_path: Path):
    done = _check(tmp_path, _shipped())
    assert done.returncode == 0, done.stderr
    assert "controller " in done.stdout and "policy.py:control" in done.stdout


def test_check_refuses_weights_of_the_wrong_shape(tmp_path: Path):
    doc = _shipped()
    doc["layers"][0]["W"][0].pop()
    line = _refused(_check(tmp_path, doc))
    assert line.startswith("error: ") and "controller.params.weights: " in line
    assert "layers[0].W[0]:" in line and "numbers, not" in line


def test_check_refuses_nan_weights(tmp_path: Path):
    doc = _shipped()
    doc["layers"][-1]["W"][1][0] = float("nan")
    line = _refused(_check(tmp_path, doc))
    assert f"controller.params.weights: {tmp_path / 'w.json'}: layers[{len(doc['layers']) - 1}]" \
           ".W[1]: nan is not a finite number" in line


def test_check_refuses_a_layout_other_than_the_configs_neighbour_slots(tmp_path: Path):
    line = _refused(_check(tmp_path, _shipped(), neighbours=3))
    assert "controller.params.neighbours: 3, but" in line
    assert "was trained on an observation of 2 neighbour slots" in line
