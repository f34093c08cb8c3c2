"""The real viewer on an exported bag: a fresh `swarm up` log exported with `swarm log export
--ros2 --layout`, the bag's MCAP opened in Foxglove Studio 1.48 (tests/runlog/viewer_harness.py)
with that layout and zero problems; its 3D panel draws ``/tf``'s frames and
``/formation/markers``: the robots' blue and the leaders' orange arrows, which are in the
``robot<i>`` and ``leader<l>`` frames (drawn where they are only through ``/tf``), and the
links between robots (green near r_d). The screenshot is in the test's output directory
(``$SWARM_VIEWER_SHOTS`` to keep it).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from ..conftest import ROOT
from .viewer_harness import (
    LEADER_RGB,
    ROBOT_RGB,
    check,
    count_pixels,
    fresh_run,
    rfc3339,
    shots_dir,
)

pytestmark = pytest.mark.slow  # a `swarm up` process tree, then Foxglove Studio in Chromium


def test_an_exported_bag_loads_in_foxglove_and_draws_tf_and_markers(tmp_path: Path,
                                                                     viewer_modules: Path):
    from rosbags.rosbag2 import Reader

    run = fresh_run(tmp_path)
    bag = tmp_path / "bag"
    layout = tmp_path / "bag_layout.json"
    done = subprocess.run([sys.executable, "-m", "launcher.cli", "log", "export",
                           str(run / "log.mcap"), "--ros2", str(bag), "--layout", str(layout)],
                          cwd=ROOT,
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    with Reader(bag) as reader:
        end = reader.end_time
        topics = set(reader.topics)
    assert {"/tf", "/formation/markers"} <= topics
    # check.mjs takes the last --layout given: the bag's, not the log's shipped one
    res = check(viewer_modules, shots_dir(tmp_path, "bag"), "--log", str(bag / "bag.mcap"),
                "--layout", str(layout), "--time", rfc3339(end - 20_000_000))
    print(f"viewer: {res['url']}\nscreenshots: {res['screenshots']}")
    assert "error" not in res, res["error"]
    assert res["problems"] == [] and res["console_problems"] == [], res
    assert res["page_errors"] == [], res["page_errors"]
    assert res["exit"] == 0
    png = Path(res["screenshots"][0])
    assert count_pixels(png, ROBOT_RGB, 1.0) > 200
    assert count_pixels(png, LEADER_RGB, 1.0) > 100
    assert count_pixels(png, (0x00, 0xFF, 0x00), 1.0) > 200  # the links
