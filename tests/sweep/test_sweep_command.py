"""``swarm sweep`` as a user runs it: real commands, a real process pool, a real Dask cluster.

The sweep is 2 fields x 3 values x 3 seeds of the paper's §6.2 config, shortened by ``--set
run.duration``. One uninterrupted run is the reference; a run killed (SIGKILL, then SIGINT)
once rows exist, then resumed, and a run on a ``distributed.LocalCluster`` must give the
same bytes. Waiting is on the table file, never on a sleep standing in for it.
"""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path
from typing import Any

import psutil
import pytest

from launcher.cli import main
from swarm.analysis.metrics import summarize
from swarm.config.model import parse_config
from swarm.sim.run import simulate
from sweep.figures import FIGURES, figures_of

from ..conftest import CONFIGS

pytestmark = pytest.mark.slow  # the real `swarm sweep` on a process pool and a Dask cluster

CONFIG = CONFIGS / "two_leaders.toml"
GRID = ["--set", "formation.k_a=0.5,0.75,1", "--set", "tracking.k1=0.1,0.4,1.5", "--seeds", "3"]
POINTS = 27
SWARM = [sys.executable, "-m", "launcher.cli", "sweep", str(CONFIG), *GRID, "--no-progress"]


DURATION = ["--set", "run.duration=60"]
"""Half the paper's run: a point takes tens of milliseconds, so a one-worker sweep is far
from done when it is stopped after its first rows."""


def _sweep(out: Path, *extra: str) -> list[str]:
    return [*SWARM, *DURATION, "-o", str(out), *extra]


def _rows(table: Path) -> list[list[str]]:
    with table.open(newline="") as f:
        return list(csv.reader(f))[1:]


def _wait_for_rows(table: Path, n: int, proc: subprocess.Popen[str], timeout: float = 300.0
                   ) -> None:
    """Until ``table`` holds ``n`` whole rows (the process still running)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if table.exists() and table.read_bytes().count(b"\n") > n:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.002)
    raise AssertionError(f"{table}: not {n} rows in {timeout} s")


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An uninterrupted sweep on this machine's cores."""
    out = tmp_path_factory.mktemp("sweep") / "ref"
    done = subprocess.run(_sweep(out), capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert f"{POINTS} points: {POINTS} run now on " in done.stdout, done.stdout
    return out


def test_a_row_is_that_points_run(reference: Path) -> None:
    """Each row holds the summary of the sim of its point: the field was set, the seed too."""
    header = (reference / "sweep.csv").read_text().splitlines()[0].split(",")
    assert header == ["formation.k_a", "tracking.k1", "run.duration", "seed", *FIGURES]
    rows = _rows(reference / "sweep.csv")
    assert len(rows) == POINTS
    assert [r[:4] for r in rows[:4]] == [["0.5", "0.1", "60", "0"], ["0.5", "0.1", "60", "1"],
                                         ["0.5", "0.1", "60", "2"], ["0.5", "0.4", "60", "0"]]
    with CONFIG.open("rb") as f:
        doc: dict[str, Any] = tomllib.load(f)
    doc["formation"]["k_a"], doc["tracking"]["k1"] = 1, 0.4
    doc["run"]["duration"], doc["run"]["seed"] = 60, 2
    (row,) = [r for r in rows if r[:4] == ["1", "0.4", "60", "2"]]
    assert row[4:] == figures_of(summarize(simulate(parse_config(doc))))
    # the gains matter: the nine (k_a, k1) pairs give nine different runs
    assert len({tuple(r[4:]) for r in rows}) == 9


def test_a_killed_sweep_resumes_to_the_same_rows(reference: Path, tmp_path: Path) -> None:
    """SIGKILL once 2 rows exist (its worker dies with it), SIGINT once 2 more do, then the
    same command: the table is the uninterrupted one's, byte for byte, and no point ran
    twice. One worker, so the sweep is far from done when it is stopped."""
    out = tmp_path / "s"
    table = out / "sweep.csv"
    kept = 0
    for sig in (signal.SIGKILL, signal.SIGINT):
        proc = subprocess.Popen(_sweep(out, "--jobs", "1"), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        _wait_for_rows(table, kept + 2, proc)
        workers = psutil.Process(proc.pid).children(recursive=True)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
        if sig == signal.SIGINT:
            assert proc.returncode == 130 and "the same command resumes the sweep" in err, err
        _, alive = psutil.wait_procs(workers, timeout=30)
        assert not alive, alive
        assert table.read_bytes().endswith(b"\n")
        rows = _rows(table)
        assert kept + 2 <= len(rows) < POINTS, len(rows)
        assert all(len(r) == 4 + len(FIGURES) for r in rows)
        kept = len(rows)
    done = subprocess.run(_sweep(out, "--jobs", "1"), capture_output=True, text=True,
                          check=False)
    assert done.returncode == 0, done.stderr
    assert f"{POINTS - kept} run now" in done.stdout and f"{kept} done before" in done.stdout
    assert table.read_bytes() == (reference / "sweep.csv").read_bytes()


def test_a_dask_cluster_gives_the_same_rows(reference: Path, tmp_path: Path) -> None:
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        done = subprocess.run(_sweep(tmp_path / "d", "--cluster", cluster.scheduler_address),
                              capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert f"on the cluster {cluster.scheduler_address}" in done.stdout
    assert (tmp_path / "d" / "sweep.csv").read_bytes() == (reference / "sweep.csv").read_bytes()


def test_a_plot_per_swept_field(reference: Path) -> None:
    """One PNG per field with several values (run.duration, one value, is a setting)."""
    import matplotlib.image

    plots = sorted(p.name for p in (reference / "plots").iterdir())
    assert plots == ["formation.k_a.png", "tracking.k1.png"]
    for name in plots:
        image = matplotlib.image.imread(reference / "plots" / name)
        assert image.shape[0] > 500 and image.shape[1] > 800
        assert image[..., :3].std() > 0.05  # drawn on, not blank


def test_a_finished_sweep_rerun_runs_nothing(reference: Path) -> None:
    before = (reference / "sweep.csv").read_bytes()
    assert main([*SWARM[3:], *DURATION, "-o", str(reference)]) == 0
    assert (reference / "sweep.csv").read_bytes() == before


@pytest.mark.parametrize(("args", "line"), [
    (["--set", "formation.k_z=1,2"], "error: formation.k_z=1, seed 0: formation.k_z: unknown "
                                     "key (did you mean k_g?)"),
    (["--set", "formation.k_a=0.5,-1"], "error: formation.k_a=-1, seed 0: formation.k_a: Input "
                                        "should be greater than 0"),
    (["--set", "robots[3].start=[0,0,0]"], "error: robots[3].start: robots[3] does not exist "
                                           "(robots has 3 entries)"),
    (["--set", "formation.k_a=1", "--jobs", "2", "--cluster", "tcp://127.0.0.1:9"],
     "error: --jobs: not with --cluster"),
    (["--set", "formation.k_a=1", "--cluster", "tcp://127.0.0.1:9"],
     "error: --cluster tcp://127.0.0.1:9: cannot connect"),
    ([], "error: nothing to sweep: give --set, --points or --seeds"),
])
def test_bad_input_is_one_line_exit_2_nothing_written(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], line: str) -> None:
    out = tmp_path / "s"
    seeds = ["--seeds", "1"] if args and args[0] == "--set" and "cluster" not in str(args) else []
    assert main(["sweep", str(CONFIG), *args, *seeds, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(line) and err.count("\n") == 1, err
    assert not out.exists()


def test_a_directory_of_another_sweep_is_refused(reference: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    before = {p.name: p.stat().st_mtime_ns for p in reference.iterdir()}
    assert main(["sweep", str(CONFIG), "--seeds", "2", "-o", str(reference)]) == 2
    assert capsys.readouterr().err == (f"error: -o {reference}: holds another sweep (other "
                                       "points or columns); give a new directory to start "
                                       "this one\n")
    assert {p.name: p.stat().st_mtime_ns for p in reference.iterdir()} == before


def test_the_pool_uses_every_core_by_default(reference: Path, tmp_path: Path) -> None:
    done = subprocess.run([*SWARM[:5], "--seeds", "2", "--set", "run.duration=1", "-o",
                           str(tmp_path / "s")], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert f"run now on {len(os.sched_getaffinity(0))} processes" in done.stdout
