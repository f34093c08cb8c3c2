"""swarm.law.policy: the observation layout's values, the MLP's forward pass, and its
weights file read back exactly or refused in one line."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from swarm.law.control import Reference
from swarm.law.controller import Neighbour, Robot
from swarm.law.policy import LAYOUT, Mlp, PolicyError, load_policy, obs_size, observe


def test_the_layout_is_in_the_robots_own_frame_nearest_first():
    # heading π/2: R(θ) = [-1, 0] (forward is -x), R_n = [0, 1] (across is +y)
    me = Robot(1, 0, 0.0, 10.0, 20.0, math.pi / 2)
    far = Neighbour(2, 10.0, 20.0 + 160.0, math.pi / 2)   # 2 r_d across
    near = Neighbour(3, 10.0 - 40.0, 20.0, 0.0)           # r_d / 2 ahead
    ref = Reference(10.0 - 80.0, 20.0, math.pi, 16.0, -0.1)
    obs = observe(me, (far, near), ref, 3, 80.0)
    assert len(obs) == obs_size(3) == 2 + 7 + 3 * 8
    assert obs[:2] == pytest.approx([1.0, 0.0], abs=1e-15)
    assert obs[2:9] == pytest.approx([1.0, 1.0, 0.0, 1.0, 0.0, 0.2, -0.1], abs=1e-15)
    # the nearest first: robot 3, half r_d ahead, pulled back (d < r_d), heading -π/2 off
    assert obs[9:17] == pytest.approx([1.0, 0.5, 0.0, -0.5, -0.5, 0.0, -1.0, 0.0], abs=1e-15)
    assert obs[17:25] == pytest.approx([1.0, 0.0, 2.0, 1.0, 0.0, 1.0, 0.0, 1.0], abs=1e-15)
    assert obs[25:] == [0.0] * 8  # the empty slot
    # without a leader, its slot is zeros; with fewer slots, the farther are left out
    short = observe(me, (far, near), None, 1, 80.0)
    assert short[2:9] == [0.0] * 7 and short[9:] == obs[9:17]


def test_equal_distances_keep_the_id_order():
    me = Robot(1, 0, 0.0, 0.0, 0.0, 0.0)
    a, b = Neighbour(2, 50.0, 0.0, 0.0), Neighbour(3, -50.0, 0.0, 0.0)
    obs = observe(me, (a, b), None, 1, 80.0)
    assert obs[10:12] == pytest.approx([0.0, 50.0 / 80.0])  # robot 2's: +x is across


def _mlp(k: int = 1, hidden: int = 3, seed: int = 0) -> Mlp:
    rng = np.random.default_rng(seed)
    w1, b1 = rng.normal(size=(hidden, obs_size(k))), rng.normal(size=hidden)
    w2, b2 = rng.normal(size=(2, hidden)), rng.normal(size=2)
    layers = tuple((tuple(map(tuple, w.tolist())), tuple(b.tolist())) for w, b in
                   ((w1, b1), (w2, b2)))
    return Mlp(layers, (30.0, 2.0), k, 80.0)


def test_the_forward_pass_is_tanh_layers_scaled_to_u_and_omega():
    mlp = _mlp()
    x = np.linspace(-1, 1, obs_size(1))
    h = x
    for w, b in mlp.layers:
        h = np.tanh(np.array(w) @ h + np.array(b))
    assert mlp.act(x.tolist()) == pytest.approx((h * [30.0, 2.0]).tolist(), rel=1e-12)


def test_a_weights_file_reads_back_exactly(tmp_path: Path):
    mlp = _mlp(k=2, hidden=5)
    path = tmp_path / "w.json"
    path.write_text(json.dumps(mlp.to_json()))
    assert load_policy(path) == mlp


def _refusal(tmp_path: Path, change) -> str:
    doc = _mlp().to_json()
    change(doc)
    path = tmp_path / "w.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(PolicyError) as err:
        load_policy(path)
    assert "\n" not in str(err.value)
    return str(err.value)


def test_a_bad_weights_file_is_refused_in_one_line(tmp_path: Path):
    w = str(tmp_path / "w.json")
    width = obs_size(1)
    assert _refusal(tmp_path, lambda d: d["layers"][0]["W"][1].append(0.5)) == (
        f"{w}: layers[0].W[1]: {width + 1} numbers, not {width} numbers")
    assert _refusal(tmp_path, lambda d: d["layers"][1]["b"].__setitem__(0, math.nan)) == (
        f"{w}: layers[1].b: nan is not a finite number")
    assert _refusal(tmp_path, lambda d: d["layers"].pop()) == (
        f"{w}: layers[0]: 3 outputs, not 2 (u, ω)")
    assert _refusal(tmp_path, lambda d: d.update(layout="other.v0")) == (
        f"{w}: layout: 'other.v0', not {LAYOUT!r}")
    assert _refusal(tmp_path, lambda d: d.update(neighbours=2)) == (
        f"{w}: layers[0].W[0]: {width} numbers, not {obs_size(2)} numbers")
    (tmp_path / "w.json").write_text("{")
    with pytest.raises(PolicyError, match="not a JSON weights file"):
        load_policy(tmp_path / "w.json")
    with pytest.raises(PolicyError, match="No such file"):
        load_policy(tmp_path / "none.json")


def test_the_policy_controller_loads_no_numpy_into_its_agent():
    """An agent running examples/policy.py loads what load_controller and the controller
    import: a fresh interpreter doing just that, and a command, has no numpy (nor the env)."""
    import subprocess
    import sys

    from tests.conftest import CONFIGS

    code = ("import sys\n"
            "from swarm.config.model import load_config\n"
            "from swarm.law.control import control_step\n"
            "from swarm.law.controller import load_controller\n"
            "from swarm.law.params import LawParams\n"
            f"cfg = load_config({str(CONFIGS / 'policy.toml')!r})\n"
            "c = load_controller(cfg.controller)\n"
            "cmd = control_step(1, 0, 0.0, (0.0, 0.0, 0.0), [2], [(80.0, 0.0, 0.0)], None,\n"
            "                   LawParams.of(cfg), controller=c)\n"
            "print(cmd.u != 0.0, sorted(m for m in sys.modules if m.split('.')[0] in\n"
            "      ('numpy', 'pettingzoo', 'gymnasium') or m.startswith('swarm.env')))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "True []"


def test_the_policys_run_calls_no_numpy_transcendental_and_is_the_same():
    """Exact on any CPU: `swarm sim` of the shipped policy, in an interpreter whose numpy
    transcendental functions raise, gives this interpreter's poses to the bit."""
    import hashlib
    import subprocess
    import sys

    from swarm.config.model import load_config
    from swarm.sim.run import simulate
    from tests.conftest import CONFIGS
    from tests.swarm.sim.test_exactness import STUBS

    path = str(CONFIGS / "policy.toml")
    code = STUBS + ("import hashlib\n"
                    "from swarm.config.model import load_config\n"
                    "from swarm.sim.run import simulate\n"
                    f"poses = simulate(load_config({path!r})).poses\n"
                    "print(hashlib.sha256(poses.tobytes()).hexdigest())\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    here = simulate(load_config(path)).poses
    assert done.stdout.strip() == hashlib.sha256(here.tobytes()).hexdigest()
