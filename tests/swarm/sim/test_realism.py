"""The realism model (swarm.law.sensing, swarm.law.actuation, swarm.sim.robots): each term as
specified, off by default, and the fast sim equal to the exact one with every term on."""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from swarm.config.generate import generate_config
from swarm.config.model import Config, ConfigError, FaultKind, load_config, parse_config
from swarm.law.actuation import actuate, slip_draws
from swarm.law.params import NO_ACTUATION, Actuation
from swarm.law.sensing import readings
from swarm.sim.run import simulate

from ...conftest import ROOT

ConfigFactory = Callable[..., Config]

EVERY_TERM = {"pose_sigma": 1.0, "heading_sigma": 0.02, "pose_rate": 30.0, "pose_latency": 0.05,
              "outlier_rate": 0.02, "outlier_sigma": 10.0, "wheel_lag": 0.1,
              "wheel_quantum": 0.05, "slip": 0.1}


def _with(cfg: Config, realism: dict[str, Any] | None = None, **run: Any) -> Config:
    data = cfg.model_dump(mode="json")
    data["run"].update(run)
    if realism is not None:
        data["realism"] = realism
    return parse_config(data)


def _paper(duration: float = 20.0, realism: dict[str, Any] | None = None, **run: Any) -> Config:
    return _with(load_config(ROOT / "configs" / "two_leaders.toml"), realism,
                 duration=duration, **run)


def test_every_shipped_config_but_the_realistic_one_has_no_realism() -> None:
    for path in sorted((ROOT / "configs").glob("*.toml")):
        r = load_config(path).realism
        if path.name == "two_leaders_realistic.toml":
            assert r.plant and r.network
        else:
            assert not r.plant and not r.network, path.name


@pytest.mark.parametrize(("realism", "mode", "message"), [
    ({"loss": {"pose": 0.1}}, "lockstep", "realism.loss / realism.delay_ms: the network terms "
                                          "act in realtime runs only"),
    ({"pose_rate": 200.0}, "lockstep", "realism.pose_rate: 200 Hz is faster than the ticks"),
    ({"slip": 1.5}, "lockstep", "realism.slip: Input should be less than or equal to 1"),
    ({"pose_sigma": -1.0}, "lockstep", "realism.pose_sigma: Input should be greater than"),
    ({"loss": {"tick": 0.1}}, "realtime", "realism.loss.tick"),
    ({"wheel_lagg": 0.1}, "lockstep", "realism.wheel_lagg: unknown key (did you mean wheel_lag?)"),
])
def test_bad_realism_is_one_line_naming_the_key(realism: dict[str, Any], mode: str,
                                               message: str) -> None:
    with pytest.raises(ConfigError) as err:
        _paper(realism=realism, mode=mode)
    assert len(err.value.problems) == 1 and message in err.value.problems[0], err.value.problems


def test_the_network_terms_are_whole_run_seam_faults_of_the_publishers() -> None:
    cfg = _paper(realism={"loss": {"pose": 0.2, "ref": 0.1}, "delay_ms": {"state": 30.0}},
                 mode="realtime")
    faults = cfg.seam_faults()
    drops = sorted((f.target, f.fraction, tuple(f.keys or ())) for f in faults
                   if f.kind is FaultKind.DROP)
    assert drops == [("agent:1", 0.2, ("pose",)), ("agent:2", 0.2, ("pose",)),
                     ("agent:3", 0.2, ("pose",)), ("leader:0", 0.1, ("ref",))]
    delays = [(f.target, f.ms, f.keys) for f in faults if f.kind is FaultKind.DELAY]
    assert delays == [("world:0", 30.0, ["state"])]
    assert all(f.at == 0.0 and f.until == cfg.run.duration for f in faults)  # the whole run


def test_without_a_term_a_wheel_turns_at_its_saturated_command() -> None:
    for c in (-25.0, -3.25, -0.0, 0.0, 1e-300, 7.5, 25.0):
        assert actuate(c, 99.0, 0.7, 20.0, NO_ACTUATION) == (min(max(c, -20.0), 20.0),) * 2


def test_the_lag_is_the_exact_first_order_step_response() -> None:
    cfg = _paper(realism={"wheel_lag": 0.1})
    a, dt, tau = Actuation.of(cfg), cfg.run.dt, 0.1
    end, travelled = 0.0, 0.0
    for k in range(1, 51):
        end_before = end
        end, ground = actuate(10.0, end, 0.0, 20.0, a)
        assert end == pytest.approx(10.0 * (1 - math.exp(-k * dt / tau)), rel=1e-12)
        # The ground speed is the mean over the tick: the distance of the exact response.
        exact = 10.0 * dt + 10.0 * tau * (math.exp(-k * dt / tau) - math.exp(-(k - 1) * dt / tau))
        travelled += ground * dt
        assert ground * dt == pytest.approx(exact, rel=1e-12) and end_before < ground < end
    assert travelled == pytest.approx(10.0 * (0.5 - tau * (1 - math.exp(-0.5 / tau))), rel=1e-12)


def test_quantum_and_slip() -> None:
    a = Actuation(False, 0.0, 1.0, 0.25, True)
    assert actuate(3.1, 0.0, 0.0, 20.0, a) == (3.0, 3.0)
    assert actuate(3.13, 0.0, 0.5, 20.0, a) == (3.25, 1.625)
    assert actuate(-30.0, 0.0, 0.0, 20.0, a) == (-20.0, -20.0)  # saturated first
    s = slip_draws(_paper(realism={"slip": 0.2}))
    assert s.shape == (2000, 3, 2) and s.min() >= 0 and s.max() <= 0.2
    # Uniform on [0, 0.2]: mean 0.1, sd 0.2/sqrt(12); 12,000 draws, within 4 standard errors.
    assert abs(s.mean() - 0.1) < 4 * 0.2 / math.sqrt(12) / math.sqrt(s.size)


def test_readings_schedule_noise_and_outliers() -> None:
    cfg = _paper(60.0, {"pose_sigma": 2.0, "heading_sigma": 0.05, "pose_rate": 30.0,
                        "pose_latency": 0.1, "outlier_rate": 0.05, "outlier_sigma": 40.0})
    r, dt = readings(cfg), cfg.run.dt
    k = np.arange(cfg.steps + 1)
    assert (r.source <= k).all() and (np.diff(r.frame) >= 0).all()
    shown = k[k * dt >= 0.1 + 1 / 30]
    # Each reading is at least the latency old and at most one frame and one tick more.
    age = (shown - r.source[shown]) * dt
    assert age.min() >= 0.1 - 1e-9 and age.max() <= 0.1 + 1 / 30 + dt + 1e-9
    assert r.frame[-1] + 1 == pytest.approx(30 * (60 - 0.1), abs=1)
    assert r.depth == int(max(k - r.source)) + 1
    xy = r.noise[..., :2].ravel()
    inliers = xy[np.abs(xy) < 5 * 2.0]
    n = inliers.size
    assert inliers.std() == pytest.approx(2.0, rel=4 / math.sqrt(2 * n))
    outliers = (np.abs(r.noise[..., :2]) >= 5 * 2.0).any(axis=-1).mean()
    assert 0.03 < outliers < 0.05  # 5 % outliers, of which |N(0, 40)| < 10 on both axes ~4 %
    assert r.noise[..., 2].std() == pytest.approx(0.05, rel=4 / math.sqrt(2 * r.noise[..., 2].size))


def test_the_seed_decides_the_draws() -> None:
    a, b = _paper(5.0, EVERY_TERM), _paper(5.0, EVERY_TERM, seed=1)
    assert np.array_equal(simulate(a).poses, simulate(a).poses)
    assert not np.array_equal(simulate(a).poses, simulate(b).poses)
    assert not np.array_equal(readings(_paper(5.0, EVERY_TERM, seed=-1)).noise,
                              readings(_paper(5.0, EVERY_TERM, seed=0)).noise)


def test_realism_off_is_the_plant_without_realism() -> None:
    plain, zero = _paper(10.0), _paper(10.0, {k: 0.0 for k in EVERY_TERM if k != "pose_rate"})
    a, b = simulate(plain), simulate(zero)
    assert a.sensed is None and b.sensed is None
    assert np.array_equal(a.poses, b.poses) and np.array_equal(a.u, b.u)


@pytest.mark.exactness
@pytest.mark.parametrize("which", ["paper", "30 robots"])
def test_fast_equals_exact_with_every_term_on(which: str) -> None:
    if which == "paper":
        cfg = _paper(20.0, EVERY_TERM)
    else:
        base = parse_config(tomllib.loads(generate_config(
            30, seed=3, spacing=150.0, groups=1, gap=2000.0, duration=5.0, leader=True,
            argv="test")))
        cfg = _with(base, EVERY_TERM | {"pose_sigma": 5.0})
    fast, exact = simulate(cfg), simulate(cfg, exact=True)
    assert fast.sensed is not None and exact.sensed is not None
    for name in ("poses", "sensed", "leaders", "u", "omega"):
        assert np.array_equal(getattr(fast, name), getattr(exact, name)), name
    assert not np.array_equal(fast.sensed, fast.poses)
