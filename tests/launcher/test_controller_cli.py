"""A user controller as ``swarm check`` and ``swarm sim`` meet it: one line per problem, exit
non-zero; a controller that fails at run time stops its robot, said in one line, no
traceback."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def _swarm(cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "launcher.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def _config(tmp_path: Path, code: str, params: str = "") -> Path:
    (tmp_path / "law.py").write_text(code, encoding="utf-8")
    text = (CONFIGS / "one_leader.toml").read_text().replace("duration = 120.0", "duration = 2.0")
    path = tmp_path / "c.toml"
    path.write_text(text + '\n[controller]\nfunction = "law.py:control"\n'
                    + (f"[controller.params]\n{params}\n" if params else ""))
    return path


def _refused(cfg: Path) -> str:
    """``swarm check``'s one line about ``cfg``, which it must refuse."""
    done = _swarm(cfg.parent, "check", str(cfg))
    assert done.returncode == 1
    line, = done.stderr.splitlines()
    return line


def test_check_names_a_parameter_the_controller_does_not_take(tmp_path: Path) -> None:
    cfg = _config(tmp_path, 'PARAMS = {"k": 1.0}\n\ndef control(robot, neighbours, reference, '
                            'params):\n    return 0.0, 0.0\n', params="kk = 2.0")
    assert "controller.params.kk: not a parameter of controller law.py:control" in _refused(cfg)


def test_check_accepts_a_controller_and_names_it(tmp_path: Path) -> None:
    cfg = _config(tmp_path, "def control(robot, neighbours, reference, params):\n"
                            "    return 0.0, 0.0\n")
    done = _swarm(tmp_path, "check", str(cfg))
    assert done.returncode == 0, done.stderr
    assert "controller law.py:control, source SHA-256" in done.stdout


def test_check_refuses_a_missing_controller_file(tmp_path: Path) -> None:
    cfg = _config(tmp_path, "")
    (tmp_path / "law.py").unlink()
    assert "controller.function: 'law.py:control': cannot read" in _refused(cfg)


def test_sim_of_a_controller_that_raises_stops_the_robot_in_one_line(tmp_path: Path) -> None:
    cfg = _config(tmp_path, "def control(robot, neighbours, reference, params):\n"
                            "    if robot.id == 2 and robot.tick >= 50:\n"
                            "        raise ValueError('no good')\n"
                            "    return 10.0, 0.0\n")
    out = tmp_path / "x.npz"
    done = _swarm(tmp_path, "sim", str(cfg), "-o", str(out))
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr
    line, = done.stderr.splitlines()
    assert line == ("warning: robot 2: controller law.py:control raised ValueError: no good at "
                    "tick 50; stopped for 150 of 200 ticks")
    assert "per-robot path: controller law.py:control is not compiled" in done.stdout
    import numpy as np

    traj = np.load(out)
    u = traj["u"]
    assert (u[50:, 1] == 0.0).all() and (u[:50, 1] != 0.0).all() and (u[:, 0] != 0.0).all()


def test_up_refuses_a_controller_it_cannot_call_before_starting_anything(tmp_path: Path) -> None:
    cfg = _config(tmp_path, "def control(robot):\n    return 0.0, 0.0\n")
    done = _swarm(tmp_path, "up", str(cfg), "--no-progress")
    assert done.returncode == 1, done.stdout
    line, = done.stderr.splitlines()
    assert "controller.function: control(robot) cannot be called as control(robot, " in line
    assert not (tmp_path / "runs").exists()  # no run directory, no process
