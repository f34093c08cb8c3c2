"""`swarm log plot`: the paper-style figures are written, are PNGs and have a sane size."""

from __future__ import annotations

import struct
import subprocess
from pathlib import Path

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
