"""The real viewer: a fresh `swarm up` log opened in Foxglove Studio 1.48 (the open-source web
build, npm ``@foxglove/studio-base``, served on this machine) in headless Chromium, through
``tools/foxglove/check.mjs``. Every channel loads with zero problems, and the 3D panel draws
the robots and the virtual leaders (their arrows' colours are in the screenshot). What it
needs, and how it is installed: tests/runlog/viewer_harness.py.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from runlog.logfile import LogWriter, read_log

from .schema_rules import foxglove_problems
from .viewer_harness import (
    LEADER_RGB,
    ROBOT_RGB,
    check,
    count_pixels,
    fresh_run,
    rfc3339,
    shots_dir,
)

pytestmark = pytest.mark.slow  # Foxglove Studio installed from npm, driven in Chromium


def test_a_fresh_log_loads_in_foxglove_with_zero_problems(tmp_path: Path,
                                                          viewer_modules: Path):
    run = fresh_run(tmp_path)
    log = read_log(run / "log.mcap")
    names = set(log.topic_schema().values())
    assert {"swarm.AgentStatus", "swarm.Event", "foxglove.SceneUpdate"} <= names
    for sch in log.schemas.values():
        assert foxglove_problems(json.loads(sch.data)) == [], sch.name
    assert log.last_time is not None
    res = check(viewer_modules, shots_dir(tmp_path, "log"), "--log", str(run / "log.mcap"),
                "--time", rfc3339(log.last_time - 20_000_000))
    print(f"viewer: {res['url']}\nscreenshots: {res['screenshots']}")
    assert "error" not in res, res["error"]
    assert res["problems"] == [] and res["console_problems"] == [], res
    assert res["exit"] == 0
    assert res["page_errors"] == [], res["page_errors"]
    png = Path(res["screenshots"][0])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # The 3D panel (the left 60 % of the window) draws the robots' and leaders' arrows.
    assert count_pixels(png, ROBOT_RGB, 0.6) > 200
    assert count_pixels(png, LEADER_RGB, 0.6) > 100


def test_the_viewer_check_sees_a_channel_foxglove_drops(tmp_path: Path, viewer_modules: Path):
    """The check is not vacuous: a schema through $ref is reported as a problem."""
    bad = tmp_path / "bad.mcap"
    writer = LogWriter(bad)
    schema = {"title": "bad", "type": "object", "$defs": {"K": {"type": "string"}},
              "properties": {"kind": {"$ref": "#/$defs/K"}}}
    cid = writer.channel("/bad", "bad", json.dumps(schema).encode())
    for k in range(3):
        writer.write(cid, 1_000_000_000 * (k + 1), b'{"kind":"a"}', 1_000_000_000 * (k + 1))
    writer.finish()
    res = check(viewer_modules, shots_dir(tmp_path, "bad"), "--log", str(bad))
    assert res["exit"] == 1
    assert any("/bad" in p and "Unsupported type undefined for kind" in p
               for p in res["problems"]), res
