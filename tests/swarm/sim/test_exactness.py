"""Portable exactness: the bit-equality claims hold by construction, on any CPU.

numpy picks SIMD kernels for its transcendental functions at run time, and those differ from
the C library's in the last bit on some CPUs (AVX-512, AVX2; FACTS). So no path that must
equal another to the bit may call one: the law (:mod:`swarm.law.control`,
:mod:`swarm.law.gradient`, :mod:`swarm.law.wheels`, :mod:`swarm.law.kinematics`,
:mod:`swarm.law.physics`, :mod:`swarm.law.safety`) uses ``math`` only, and
the fast sim compiles those same functions. Two checks:

* the exact path and the fast path (compiled afresh, no cache) run with numpy's
  transcendental functions replaced by stubs that raise, and still equal each other; the
  runs' summaries (a sweep's rows: every figure of :func:`swarm.analysis.metrics.summarize`) are
  computed with the stubs in place too, so a sweep's table is the same on every CPU;
* the tests marked ``exactness`` run again at every numpy dispatch level this machine has
  (``NPY_DISABLE_CPU_FEATURES``: a machine can switch kernels off, not on).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from ...conftest import ROOT

try:
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
except ImportError:  # numpy < 2
    from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__


TRANSCENDENTAL = ("sin", "cos", "tan", "arcsin", "arccos", "arctan", "arctan2", "sinh", "cosh",
                  "tanh", "arcsinh", "arccosh", "arctanh", "exp", "exp2", "expm1", "log",
                  "log2", "log10", "log1p", "logaddexp", "logaddexp2", "power", "float_power",
                  "hypot", "sinc", "cbrt")

# Run in a fresh interpreter: the stubs go in before swarm is imported, and numba compiles
# the law with them in place (an empty cache), so a numpy transcendental in a compiled law
# function fails its compilation too.
STUBS = f"""
import sys, tomllib
import numpy as np
import numba

numba.njit(lambda x: x + 1.0)(1.0)  # numba registers numpy's real ufuncs at its first compile

def _stub(name):
    def refuse(*args, **kwargs):
        raise AssertionError(f"numpy.{{name}} called on an exact path")
    return refuse

for name in {TRANSCENDENTAL!r}:
    setattr(np, name, _stub(name))
try:
    np.sin(1.0)
except AssertionError:
    pass
else:
    sys.exit("the stubs do not bite")
"""
"""A fresh interpreter's first lines: numpy's transcendental functions replaced by stubs that
raise (what follows must call none)."""

_STUBBED_RUN = STUBS + """
from swarm.config.model import load_config, parse_config
from swarm.config.generate import generate_config
from swarm.analysis.metrics import summarize
from swarm.sim.run import simulate
from sweep.figures import figures_of

rows = []
two = load_config(sys.argv[1])
two = two.model_copy(update={"run": two.run.model_copy(update={"duration": 5.0})})
many = parse_config(tomllib.loads(generate_config(
    30, seed=3, spacing=150.0, groups=1, gap=2000.0, duration=5.0, leader=True, argv="test")))
data = many.model_dump(mode="json")
data["realism"] = dict(pose_sigma=5.0, heading_sigma=0.02, pose_rate=30.0, pose_latency=0.05,
                       outlier_rate=0.02, outlier_sigma=10.0, wheel_lag=0.1,
                       wheel_quantum=0.05, slip=0.1)
real = parse_config(data)
head_on = load_config(sys.argv[2])  # the safety filter acting
scenes = [load_config(p) for p in sys.argv[3:]]  # leaders on paths, obstacles (and the filter)
scenes = [c.model_copy(update={"run": c.run.model_copy(update={"duration": 30.0})})
          for c in scenes]
for cfg in (two, many, real, head_on, *scenes):
    fast, exact = simulate(cfg), simulate(cfg, exact=True)
    for name in ("poses", "leaders", "u", "omega", "sensed", "safety"):
        assert np.array_equal(getattr(fast, name), getattr(exact, name)), name
    print(len(cfg.robots), "robots,", cfg.steps, "ticks" + (", realism" if cfg.realism.plant
                                                          else "")
          + (", safety" if cfg.safety is not None else "") + ": equal")
    rows.append(figures_of(summarize(fast)))  # a sweep's row: every summary figure
print(len(rows), "summaries")
"""


@pytest.mark.slow  # compiles the whole law afresh, in a process of its own
@pytest.mark.exactness
def test_exact_and_fast_paths_call_no_numpy_transcendental(tmp_path: Path) -> None:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
           "NUMBA_DISABLE_INTEL_SVML": "1"}
    out = subprocess.run([sys.executable, "-c", _STUBBED_RUN,
                          *(str(ROOT / "configs" / name) for name in (
                              "two_leaders.toml", "head_on.toml", "patrol_gap.toml",
                              "lemniscate.toml", "schedule_turn.toml",
                              "obstacle_safety.toml"))],
                         env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.split("\n")[:9] == ["3 robots, 500 ticks: equal",
                                          "30 robots, 500 ticks: equal",
                                          "30 robots, 500 ticks, realism: equal",
                                          "2 robots, 2000 ticks, safety: equal",
                                          *["3 robots, 3000 ticks: equal"] * 3,
                                          "3 robots, 3000 ticks, safety: equal",
                                          "8 summaries"]


def _levels() -> list[tuple[str, ...]]:
    """What to switch off for each dispatch level this machine has: the baseline build only,
    then each dispatched feature group added in numpy's order (all on: the normal run)."""
    have = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
    return [tuple(have[k:]) for k in range(len(have))]


@pytest.mark.slow  # the exactness tests again, once per level
@pytest.mark.skipif(not _levels(), reason="numpy dispatches no SIMD kernels on this CPU")
@pytest.mark.parametrize("disabled", _levels(), ids=lambda d: "without " + "+".join(d))
def test_exactness_at_every_dispatch_level(disabled: tuple[str, ...]) -> None:
    env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": " ".join(disabled)}
    probe = (f"from {__name__} import __cpu_features__ as f\n"
             f"print(' '.join(k for k in {disabled!r} if f.get(k)))")
    still_on = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True,
                              text=True, timeout=60, check=True).stdout.strip()
    assert still_on == "", f"numpy did not switch off {still_on}"
    out = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "-m", "exactness", "tests/swarm"],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=1200)
    tail = out.stdout[-3000:]
    assert out.returncode == 0, tail
    assert " passed" in tail and "failed" not in tail, tail
