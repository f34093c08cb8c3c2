"""A user's controller: loading and checking it, what it is given, what it may do wrong, and
how its source joins the run's digest."""

from __future__ import annotations

import hashlib
import math
import textwrap
from pathlib import Path

import pytest

from swarm.config.model import ConfigError, config_digest, read_config
from swarm.law.control import Reference, control_step
from swarm.law.controller import ControllerError, Neighbour, Robot, load_controller, toward
from swarm.law.params import LawParams
from swarm.law.wheels import wheels_to_unicycle
from swarm.wire.messages import Extra
from tests.conftest import CONFIGS

_GOOD = '''
PARAMS = {"gain": 1.0, "name": "x"}

def control(robot, neighbours, reference, params):
    return params["gain"] * robot.x, 0.5
'''


def _write(tmp_path: Path, code: str, table: str = 'function = "law.py:control"',
           params: str = "") -> Path:
    """A copy of the §6.1 config in ``tmp_path`` naming ``law.py`` (``code``) there."""
    (tmp_path / "law.py").write_text(textwrap.dedent(code), encoding="utf-8")
    text = (CONFIGS / "one_leader.toml").read_text(encoding="utf-8")
    extra = f"\n[controller]\n{table}\n" + (f"[controller.params]\n{params}\n" if params else "")
    path = tmp_path / "run.toml"
    path.write_text(text + extra, encoding="utf-8")
    return path


def _problem(tmp_path: Path, code: str, **kw: str) -> str:
    cfg, _ = read_config(_write(tmp_path, code, **kw))
    with pytest.raises(ControllerError) as err:
        load_controller(cfg.controller)
    line = str(err.value)
    assert "\n" not in line
    return line


def test_a_controller_is_found_relative_to_its_config_and_gets_its_params(tmp_path: Path):
    cfg, _ = read_config(_write(tmp_path, _GOOD, params="gain = 3"))
    c = load_controller(cfg.controller)
    assert c is not None
    assert dict(c.params) == {"gain": 3.0, "name": "x"} and isinstance(c.params["gain"], float)
    with pytest.raises(TypeError):
        c.params["gain"] = 4.0  # type: ignore[index]  # read-only
    assert c.sha256 == cfg.controller.source.sha256 and len(c.sha256) == 64


@pytest.mark.parametrize(("code", "kw", "says"), [
    (_GOOD, {"table": 'function = "nowhere.py:control"'}, "cannot read"),
    (_GOOD, {"table": 'function = "law.py:contrl"'}, "has no 'contrl' (did you mean control?)"),
    ("def control(robot, neighbours):\n    return 0.0, 0.0\n", {},
     "control(robot, neighbours) cannot be called as control(robot, neighbours, reference, "
     "params)"),
    ("control = 3\n", {}, "is not a function"),
    ("import no_such_module_here\n", {}, "raised ModuleNotFoundError"),
    (_GOOD, {"params": "gian = 1.0"}, "controller.params.gian: not a parameter of controller "
                                      "law.py:control (did you mean gain?); it takes gain, name"),
    (_GOOD, {"params": 'gain = "fast"'}, "controller.params.gain: 'fast' is not a number"),
    ("def control(robot, neighbours, reference, params):\n    return 0.0, 0.0\n",
     {"params": "gain = 1.0"}, "takes no parameters (its module declares no PARAMS)"),
])
def test_each_problem_of_a_controller_is_one_line_naming_the_field(
        tmp_path: Path, code: str, kw: dict[str, str], says: str):
    try:
        line = _problem(tmp_path, code, **kw)
    except ConfigError as err:  # found while reading the config (its source is not there)
        line = err.problems[0]
    assert says in line and "controller." in line


@pytest.mark.parametrize("function", ["law.py", "law.py:", "no/such:1x", "a-b.c:control"])
def test_a_malformed_function_name_is_a_config_problem(tmp_path: Path, function: str):
    with pytest.raises(ConfigError, match=r"controller\.function"):
        read_config(_write(tmp_path, _GOOD, table=f'function = "{function}"'))


def test_a_module_controller_is_imported_by_name():
    from swarm.config.controller import ControllerConfig

    c = load_controller(ControllerConfig(function="examples.rendezvous:control"))
    assert c is not None and c.params["gain"] == 0.5


def test_the_controller_is_given_its_neighbours_within_R_s_in_id_order(tmp_path: Path):
    code = '''
    SEEN = []

    def control(robot, neighbours, reference, params):
        SEEN.append((robot, neighbours, reference))
        return 1.0, -0.5, {"n": len(neighbours)}
    '''
    cfg, _ = read_config(_write(tmp_path, code))
    c = load_controller(cfg.controller)
    assert c is not None
    law, R = LawParams.of(cfg), cfg.potential.R_s
    ref = Reference(1.0, 2.0, 0.3, 15.0, -0.1)
    peers = [(R - 1e-9, 0.0, 0.1), (R, 0.0, 0.2), (10.0, 10.0, 0.3)]  # in, out (d = R_s), in
    cmd = control_step(1, 7, 0.07, (0.0, 0.0, 0.4), [2, 3, 5], peers, ref, law, controller=c)
    robot, nbrs, given = c.fn.__globals__["SEEN"][-1]
    assert robot == Robot(1, 7, 0.07, 0.0, 0.0, 0.4)
    assert nbrs == (Neighbour(2, R - 1e-9, 0.0, 0.1), Neighbour(5, 10.0, 10.0, 0.3))
    assert given == ref
    assert (cmd.u, cmd.omega, cmd.neighbours, cmd.collision) == (1.0, -0.5, [2, 5], True)
    assert cmd.extras == [Extra(name="n", value=2.0)]  # logged with the command
    # (u, ω) become the wheels by eq. (2)'s inverse, as the paper's law's do.
    b = law.body
    assert wheels_to_unicycle(cmd.w_left, cmd.w_right, b.r, b.L) == pytest.approx((1.0, -0.5))


@pytest.mark.parametrize(("body", "says"), [
    ("raise ZeroDivisionError('boom')", "raised ZeroDivisionError: boom"),
    ("return float('nan'), 0.0", "returned u = nan"),
    ("return 0.0, float('inf')", "returned omega = inf"),
    ("return '1', 0.0", "returned u = '1', not a number"),
    ("return True, 0.0", "returned u = True, not a number"),
    ("return (1.0,)", "returned a 1-tuple, not (u, omega) or (u, omega, extras)"),
    ("return None", "returned NoneType"),
    ("return 1.0, 1.0, {'e': float('nan')}", "returned extras['e'] = nan"),
    ("return 1.0, 1.0, [1]", "returned extras that are not a mapping"),
    ("return 1e300, 1.0", "returned u = 1e+300, beyond ±"),
    ("return complex(1, 1), 0.0", "returned u = (1+1j), not a number"),
    ("import time; time.sleep(0.05); return 1.0, 1.0", "overran its budget of 10 ms per call"),
])
def test_a_misbehaving_controller_stops_its_robot_and_says_why(tmp_path: Path, body: str,
                                                                says: str):
    code = f"def control(robot, neighbours, reference, params):\n    {body}\n"
    cfg, _ = read_config(_write(tmp_path, code, table='function = "law.py:control"\n'
                                                      "budget = 0.01"))
    c = load_controller(cfg.controller)
    told: list[str] = []
    cmd = control_step(1, 0, 0.0, (0.0, 0.0, 0.0), [2], [(100.0, 0.0, 0.0)], None,
                       LawParams.of(cfg), controller=c, on_fault=told.append)
    assert (cmd.u, cmd.omega, cmd.w_left, cmd.w_right) == (0.0, 0.0, 0.0, 0.0)
    assert cmd.neighbours == [2]
    assert len(told) == 1 and told[0].startswith(f"controller law.py:control {says}")


def test_numbers_of_other_real_types_are_taken_as_floats(tmp_path: Path):
    """What numpy returns (np.float32, np.int64) or a Fraction is a real number: taken."""
    code = """
from fractions import Fraction
import numpy as np

def control(robot, neighbours, reference, params):
    return np.float32(0.5), Fraction(1, 4), {"k": np.int64(3)}
"""
    cfg, _ = read_config(_write(tmp_path, code))
    cmd = control_step(1, 0, 0.0, (0.0, 0.0, 0.0), [], [], None, LawParams.of(cfg),
                       controller=load_controller(cfg.controller))
    assert (cmd.u, cmd.omega, cmd.extras) == (0.5, 0.25, [Extra(name="k", value=3.0)])
    assert type(cmd.u) is float


def test_the_run_digest_joins_the_controllers_source(tmp_path: Path):
    path = _write(tmp_path, _GOOD)
    cfg, data = read_config(path)
    digest = config_digest(cfg, data)
    assert read_config(path, digest)[0].controller == cfg.controller
    (tmp_path / "law.py").write_text(_GOOD + "\n# another source under the same name\n",
                                     encoding="utf-8")
    with pytest.raises(ConfigError, match=r"with the source of controller law\.py:control"):
        read_config(path, digest)
    # A config without a controller keeps its digest: the SHA-256 of its bytes.
    plain = CONFIGS / "one_leader.toml"
    cfg0, data0 = read_config(plain)
    assert config_digest(cfg0, data0) == hashlib.sha256(data0).hexdigest()


@pytest.mark.parametrize("theta", [0.0, 0.7, -2.5, math.pi])
def test_toward_drives_along_the_velocity_and_turns_to_it(theta: float):
    """u is the velocity's component on R(θ) = [-sin θ, cos θ] (eq. (1)); turning by ω for a
    short time reduces the heading error."""
    vx, vy = 3.0, -4.0
    u, omega = toward(theta, vx, vy, 1.0)
    assert u == pytest.approx(-vx * math.sin(theta) + vy * math.cos(theta))
    goal = math.atan2(-vx, vy)
    err = abs(math.remainder(theta - goal, math.tau))
    assert abs(math.remainder(theta + 1e-3 * omega - goal, math.tau)) < err
    assert toward(theta, 0.0, 0.0, 1.0)[1] == 0.0


def test_a_document_parsed_with_its_directory_finds_its_controller_there(tmp_path: Path):
    """``parse_config(doc, base)``: what a tool that edits the TOML document before parsing
    it (a sweep point, an override) uses, so the file is the one beside the config."""
    import tomllib

    from swarm.config.model import parse_config

    path = _write(tmp_path, _GOOD)
    doc = tomllib.loads(path.read_text())
    cfg = parse_config(doc, tmp_path)
    assert cfg.controller is not None
    assert cfg.controller.source.path == (tmp_path / "law.py").resolve()
    with pytest.raises(ConfigError, match=r"controller\.function: 'law\.py:control': cannot"):
        parse_config(doc, tmp_path / "elsewhere")
