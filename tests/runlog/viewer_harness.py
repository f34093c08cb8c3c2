"""The harness of the real-viewer tests: Chromium, Node and the pinned Foxglove Studio build
(installed on demand; skips, saying why, only when they cannot be installed), and
``tools/foxglove/check.mjs``, which opens a log or a live server in Studio, reads the data
source's problems and takes screenshots.

Chromium is Debian's ``chromium``, Node is ``nodejs``/``npm``: a missing one is installed with
apt-get when the tests run as root. The npm packages (pinned by
``tools/foxglove/package-lock.json``) are installed once into a cache directory:
``$SWARM_VIEWER_CACHE``, default ``~/.cache/swarm/viewer``. Screenshots go to
``$SWARM_VIEWER_SHOTS`` when it is set (default: the test's tmp dir).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pytest

from runlog.layout import shipped_layout_path

from ..conftest import ROOT

__all__ = ["LEADER_RGB", "ROBOT_RGB", "check", "count_pixels", "fresh_run", "rfc3339",
           "shots_dir", "viewer_modules"]

TOOL = ROOT / "tools" / "foxglove"
CHROMIUM = Path("/usr/bin/chromium")
ROBOT_RGB = (0x3F, 0xA9, 0xF5)   # runlog/layout.py's arrow colours
LEADER_RGB = (0xFF, 0x8C, 0x1A)


def _apt_install(*packages: str) -> str | None:
    """Install Debian packages (as root); None on success, else why not."""
    if os.geteuid() != 0 or shutil.which("apt-get") is None:
        return "not root, or no apt-get"
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    for cmd in (["apt-get", "install", "-y", "-q", *packages],
                ["apt-get", "update", "-q"], ["apt-get", "install", "-y", "-q", *packages]):
        done = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900,
                              check=False)
        if done.returncode == 0 and cmd[1] == "install":
            return None
    return done.stderr.strip().splitlines()[-1] if done.stderr.strip() else "apt-get failed"


def _need(ok: Any, packages: tuple[str, ...], what: str) -> None:
    if ok():
        return
    why = _apt_install(*packages)
    if why is not None or not ok():
        pytest.skip(f"{what} is missing and cannot be installed ({why}): "
                    f"apt-get install -y {' '.join(packages)}")


def viewer_modules() -> Path:
    """node_modules with the pinned Studio build, React and playwright-core (cached)."""
    _need(lambda: CHROMIUM.exists(), ("chromium",), "Chromium (/usr/bin/chromium)")
    _need(lambda: shutil.which("node") and shutil.which("npm"), ("nodejs", "npm"),
          "Node.js with npm")
    lock = (TOOL / "package-lock.json").read_bytes()
    cache = Path(os.environ.get("SWARM_VIEWER_CACHE",
                                Path.home() / ".cache" / "swarm" / "viewer"))
    home = cache / hashlib.sha256(lock).hexdigest()[:16]
    modules = home / "node_modules"
    if not (modules / "@foxglove" / "studio-base" / "assets" / "index.js").exists():
        home.mkdir(parents=True, exist_ok=True)
        for name in ("package.json", "package-lock.json"):
            shutil.copy(TOOL / name, home / name)
        done = subprocess.run(["npm", "ci", "--no-audit", "--no-fund", "--loglevel=error"],
                              cwd=home, capture_output=True, text=True, timeout=900,
                              check=False)
        if done.returncode != 0:
            pytest.skip(f"cannot install the viewer's npm packages into {home}: "
                        f"{done.stderr.strip()[-500:]}")
    return modules


def check(modules: Path, out: Path, *args: str) -> dict[str, Any]:
    """Run tools/foxglove/check.mjs (with the shipped layout) on ``--log FILE`` or
    ``--ws URL`` given in ``args``; its JSON result, with ``exit`` its exit code."""
    out.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(
        ["node", str(TOOL / "check.mjs"), "--modules", str(modules),
         "--layout", str(shipped_layout_path()), "--out", str(out), *args],
        capture_output=True, text=True, timeout=300, check=False)
    lines = [ln for ln in done.stdout.splitlines() if ln.startswith("{")]
    assert lines, f"check.mjs printed no result (exit {done.returncode}):\n{done.stderr}"
    result: dict[str, Any] = json.loads(lines[-1])
    result["exit"] = done.returncode
    return result


def fresh_run(tmp_path: Path) -> Path:
    """A 3 s `swarm up` of the §6.2 run into ``tmp_path / "run"`` (its log is ``log.mcap``)."""
    from .conftest import short_config

    cfg = short_config(tmp_path / "short.toml", duration=3.0)
    run = tmp_path / "run"
    up = subprocess.run([sys.executable, "-m", "launcher.cli", "up", str(cfg), "--out",
                         str(run), "--no-progress"], cwd=ROOT, capture_output=True,
                        text=True, timeout=300, check=False)
    assert up.returncode == 0, up.stdout + up.stderr
    return run


def shots_dir(tmp_path: Path, name: str) -> Path:
    root = os.environ.get("SWARM_VIEWER_SHOTS")
    return Path(root) / name if root else tmp_path / name


def rfc3339(ns: int) -> str:
    return datetime.fromtimestamp(ns / 1e9, tz=UTC).isoformat(timespec="milliseconds") \
        .replace("+00:00", "Z")


def count_pixels(png: Path, rgb: tuple[int, int, int], width_share: float) -> int:
    """Pixels within a small distance of ``rgb`` in the left ``width_share`` of ``png``."""
    from PIL import Image

    with Image.open(png) as im:
        img = im.convert("RGB")
        w, h = img.size
        crop = img.crop((60, 30, int(w * width_share), h - 80))
        return sum(n for n, (r, g, b) in crop.getcolors(maxcolors=1 << 20) or []
                   if abs(r - rgb[0]) + abs(g - rgb[1]) + abs(b - rgb[2]) < 60)
