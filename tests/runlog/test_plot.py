"""`swarm plot` and `swarm log plot`: the figures of a log, an .npz or a run directory are
written, in each format, with a sane size; a refusal is one line and writes nothing."""

from __future__ import annotations

import struct
import subprocess
from pathlib import Path

import pytest

from ..conftest import ROOT, SWARM


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n", f"{path} is not a PNG"
    width, height = struct.unpack(">II", head[16:24])
    return width, height


def test_plot_writes_every_figure(good_log: Path, tmp_path: Path):
    out = tmp_path / "figs"
    done = subprocess.run([*SWARM, "log", "plot", str(good_log), "-o", str(out)],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    names = {"trajectories.png", "distances.png", "tracking.png", "orientation.png",
             "potential.png"}
    assert {p.name for p in out.iterdir()} == names
    for name in names:
        path = out / name
        assert f"wrote {path}" in done.stdout
        assert 10_000 < path.stat().st_size < 2_000_000, name
        w, h = _png_size(path)
        assert 600 <= w <= 2000 and 300 <= h <= 1500, (name, w, h)


def test_plot_into_an_unwritable_directory_is_one_line(good_log: Path):
    done = subprocess.run([*SWARM, "log", "plot", str(good_log), "-o", "/proc/no/such/dir"],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 1
    assert done.stderr.startswith("error: ") and done.stderr.count("\n") == 1
    assert "Traceback" not in done.stderr


def _plot(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*SWARM, "plot", *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=120)


def test_plot_of_a_trajectory_npz_and_of_a_run_directory(scenario, tmp_path: Path):
    run = tmp_path / "runs" / "r1"
    run.mkdir(parents=True)
    scenario.traj.save(run / "trajectory.npz")
    for source in (run / "trajectory.npz", run):
        out = tmp_path / f"figs-{source.name}"
        done = _plot(str(source), "-o", str(out), "--format", "svg", "--unit", "m",
                     "--snapshots", "0,1")
        assert done.returncode == 0, done.stderr
        assert {p.name for p in out.iterdir()} == {
            "trajectories.svg", "distances.svg", "tracking.svg", "orientation.svg",
            "potential.svg"}
        assert "y (m)" in (out / "trajectories.svg").read_text()


def test_plot_of_a_log_overlaid_on_its_npz(scenario, good_log: Path, tmp_path: Path):
    scenario.traj.save(tmp_path / "sim.npz")
    done = _plot(str(good_log), str(tmp_path / "sim.npz"), "--label", "up", "--label", "sim",
                 "-o", str(tmp_path / "figs"), "--format", "pdf", "--size", "column")
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "figs" / "distances.pdf").read_bytes().startswith(b"%PDF")


@pytest.mark.parametrize(("args", "line"), [
    (["--unit", "banana"], "error: unit 'banana': not a length unit"),
    (["--snapshots", "500"], "error: snapshot at t = 500 s: outside the run"),
])
def test_plot_refusals_are_one_line_and_write_nothing(good_log: Path, tmp_path: Path,
                                                      args: list[str], line: str):
    done = _plot(str(good_log), "-o", str(tmp_path / "figs"), *args)
    assert done.returncode == 1
    assert done.stderr.startswith(line) and done.stderr.count("\n") == 1, done.stderr
    assert not (tmp_path / "figs").exists()


def test_plot_of_an_npz_that_is_not_a_trajectory(tmp_path: Path):
    import numpy as np

    np.savez(tmp_path / "other.npz", a=np.zeros(3))
    (tmp_path / "text.npz").write_text("hello")
    for name, why in (("other.npz", "not a trajectory .npz (no t, robot_ids"),
                      ("text.npz", "neither a log (MCAP) nor a trajectory (.npz)")):
        done = _plot(str(tmp_path / name), "-o", str(tmp_path / "figs"))
        assert done.returncode == 1
        assert why in done.stderr and done.stderr.count("\n") == 1, done.stderr
        assert "Traceback" not in done.stderr
    assert not (tmp_path / "figs").exists()
