"""`swarm animate`: as many frames as the run's time at the speed and frame rate asks, that
long, each the robots where the trajectory has them; refusals are one line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

from runlog.animation import _Scene, animate, frame_samples
from runlog.figures import FigureError, robot_triangle

from .conftest import ROOT, Scenario


def test_frame_times(scenario: Scenario):
    traj = scenario.traj  # 1.5 s at dt = 0.01
    k = frame_samples(traj, speed=0.5, fps=10)
    assert len(k) == 31  # 1.5 s / 0.5 = 3 s of video at 10 frames/s, both ends
    np.testing.assert_allclose(traj.t[k], np.arange(31) * 0.05, atol=1e-9)
    assert len(frame_samples(traj, speed=3, fps=10)) == 6
    with pytest.raises(FigureError, match="speed"):
        frame_samples(traj, speed=0, fps=10)


def test_a_frame_draws_the_robots_where_they_are(scenario: Scenario):
    traj = scenario.traj
    scene = _Scene(traj, "m", 1.0)
    k = 75
    pixels = scene.draw(k)
    assert pixels.shape == (540, 960, 3)
    for col, robot in enumerate(scene.robots):
        x, y, theta = traj.poses[k, col]
        np.testing.assert_allclose(robot.get_xy()[:3],
                                   robot_triangle(0.01 * x, 0.01 * y, theta, scene.size))
    assert scene.clock.get_text().strip().startswith("t =    0.75 s")
    assert not np.array_equal(pixels, scene.draw(0))


def test_mp4_frame_count_and_duration(scenario: Scenario, tmp_path: Path):
    out = animate(scenario.traj, tmp_path / "run.mp4", speed=0.5, fps=10)
    frames = imageio_ffmpeg.read_frames(str(out))
    meta = next(frames)
    count = sum(1 for _ in frames)
    assert count == 31
    assert meta["size"] == (960, 540) and meta["fps"] == 10
    assert meta["duration"] == pytest.approx(3.1, abs=0.11)
    assert [p.name for p in tmp_path.iterdir()] == ["run.mp4"]


def test_gif_frame_count_and_duration(scenario: Scenario, tmp_path: Path):
    out = animate(scenario.traj, tmp_path / "run.gif", speed=1.5, fps=10)
    with Image.open(out) as im:
        assert im.n_frames == 11
        durations = []
        for i in range(im.n_frames):
            im.seek(i)
            durations.append(im.info["duration"])
    assert durations == [100] * 11


def test_animate_command_and_its_refusals(scenario: Scenario, tmp_path: Path):
    scenario.traj.save(tmp_path / "t.npz")
    swarm = [sys.executable, "-m", "launcher.cli", "animate", str(tmp_path / "t.npz")]
    done = subprocess.run([*swarm, "-o", str(tmp_path / "a.gif"), "--speed", "3", "--fps", "4"],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout == f"wrote {tmp_path / 'a.gif'}\n"
    for args, line in ((["-o", str(tmp_path / "a.avi")], "a video is .mp4 or .gif"),
                       (["-o", str(tmp_path / "b.gif"), "--unit", "ell"], "not a length unit"),
                       (["-o", str(tmp_path / "no" / "b.gif")], "does not exist")):
        bad = subprocess.run([*swarm, *args], capture_output=True, text=True, cwd=ROOT,
                             timeout=300)
        assert bad.returncode == 1 and line in bad.stderr and bad.stderr.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif", "t.npz"]
