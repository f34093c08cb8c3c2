"""``swarm animate``: a run as a video (MP4) or an animated GIF.

Each frame is the plane at one time: the leaders' whole paths (dashed) and where they are (★),
each robot's path so far and the robot as a triangle along its heading R(θ) = [−sin θ, cos θ]
of eq. (1), its links to the peers within R_s as they switch (green within the residual band
r_d ± band, orange outside it), the obstacles, and a clock. Frame j shows sim time
t₀ + j·speed/fps (the nearest sample), so the video lasts (run time)/speed seconds. Frames are
drawn on matplotlib's Agg canvas of a Figure of its own (no pyplot, no backend change); MP4 is
encoded by the ffmpeg that the ``imageio-ffmpeg`` wheel ships (nothing downloaded at run time),
GIF by Pillow. The file is written whole or not at all.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from swarm.config.obstacles import outline
from swarm.sim.neighbours import pairs_within
from swarm.sim.trajectory import Trajectory

from .drawing import FigureError, robot_triangle, unit_factor

__all__ = ["FORMATS", "animate", "frame_samples"]

FORMATS = (".mp4", ".gif")
_PIXELS = (960, 540)
"""Frame size (even, as H.264's 4:2:0 needs)."""
_DPI = 100
_TRAIL_POINTS = 1500
"""Points of a robot's path so far, at most (its samples thinned evenly, the last kept)."""


def frame_samples(traj: Trajectory, *, speed: float, fps: float) -> np.ndarray:
    """The sample shown in each frame: frame j at t₀ + j·speed/fps, up to the run's end."""
    if not (math.isfinite(speed) and speed > 0):
        raise FigureError(f"speed {speed!r}: a factor above 0 (1: real time)")
    if not (math.isfinite(fps) and fps > 0):
        raise FigureError(f"fps {fps!r}: frames per second, above 0")
    t0, t1 = float(traj.t[0]), float(traj.t[-1])
    n = math.floor((t1 - t0) / speed * fps + 1e-9) + 1
    times = t0 + np.arange(n) * (speed / fps)
    return np.minimum(np.searchsorted(traj.t, times - 1e-9), len(traj.t) - 1)


class _Scene:
    """The artists of one frame, updated in place from sample to sample."""

    def __init__(self, traj: Trajectory, unit: str | None, speed: float) -> None:
        self.traj, self.speed = traj, speed
        self.f = unit_factor(traj, unit)
        self.unit = unit or traj.config.run.length_unit
        with rc_context({"font.size": 9}):
            self.fig = Figure(figsize=(_PIXELS[0] / _DPI, _PIXELS[1] / _DPI), dpi=_DPI,
                              layout="constrained")
            self.ax = self.fig.add_subplot()
        self.canvas = FigureCanvasAgg(self.fig)
        ax, f = self.ax, self.f
        obstacles = [np.array(outline(ob)) for ob in traj.config.obstacles]
        xy = np.concatenate([traj.poses[:, :, :2].reshape(-1, 2),
                             traj.leaders[:, :, :2].reshape(-1, 2), *obstacles]) * f
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        pad = 0.08 * float(max(hi - lo)) + 1e-9
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(f"x ({self.unit})")
        ax.set_ylabel(f"y ({self.unit})")
        ax.grid(True, alpha=0.3)
        self.size = 0.03 * float(max(hi - lo) + 2 * pad)
        colors = [c["color"] for c, _ in zip(_cycle(), range(len(traj.robot_ids)), strict=False)]
        for m in range(len(traj.leader_ids)):
            q = f * traj.leaders[:, m, :2]
            ax.plot(q[:, 0], q[:, 1], "--", color="0.55", lw=0.8)
        for k, ring in enumerate(obstacles):  # still: drawn once, under what moves
            ax.fill(f * ring[:, 0], f * ring[:, 1], color="0.6", alpha=0.6, lw=0,
                    label="obstacles" if k == 0 else None)
        self.links = LineCollection([], lw=0.9, zorder=2)
        ax.add_collection(self.links)
        self.trails = [ax.plot([], [], color=c, lw=1.0, zorder=3)[0] for c in colors]
        self.robots = [Polygon(np.zeros((3, 2)), closed=True, fc=c, ec="k", lw=0.5, zorder=4)
                       for c in colors]
        for robot in self.robots:
            ax.add_patch(robot)
        self.leaders = ax.plot([], [], "*", color="k", ms=9, zorder=5)[0]
        self.clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top",
                             family="monospace")
        pot = traj.config.potential
        band, reach = f * pot.band_halfwidth, f * pot.R_s
        ax.plot([], [], color="tab:green", label=f"link in band r_d ± {band:g}")
        ax.plot([], [], color="tab:orange", label=f"link out of the band (within R_s = {reach:g})")
        ax.plot([], [], "*", color="k", label="virtual leader")
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7)  # off the field
        ax.set_title(f"{len(traj.robot_ids)} robots, r_d = {f * pot.r_d:g} {self.unit}")
        # What moves is drawn over a copy of what does not (blitting): a frame then costs its
        # few moving artists, not the whole figure.
        self.moving = [self.links, *self.trails, *self.robots, self.leaders, self.clock]
        for art in self.moving:
            art.set_animated(True)
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)

    def draw(self, k: int) -> np.ndarray:
        """The frame at sample ``k`` as RGB pixels."""
        traj, f = self.traj, self.f
        p = traj.poses[k]
        pot = traj.config.potential
        a, b = pairs_within(p[:, :2], pot.R_s)
        d = np.hypot(*(p[a, :2] - p[b, :2]).T)
        self.links.set_segments(list(f * np.stack([p[a, :2], p[b, :2]], axis=1)))
        in_band = np.abs(d - pot.r_d) <= pot.band_halfwidth
        self.links.set_color(["tab:green" if ok else "tab:orange" for ok in in_band.tolist()])
        upto = np.unique(np.append(np.arange(0, k + 1, max(1, (k + 1) // _TRAIL_POINTS)), k))
        for col, (trail, robot) in enumerate(zip(self.trails, self.robots, strict=True)):
            trail.set_data(f * traj.poses[upto, col, 0], f * traj.poses[upto, col, 1])
            robot.set_xy(robot_triangle(f * p[col, 0], f * p[col, 1], float(p[col, 2]),
                                        self.size))
        q = f * traj.leaders[k, :, :2]
        self.leaders.set_data(q[:, 0], q[:, 1])
        self.clock.set_text(f"t = {traj.t[k]:7.2f} s  (×{self.speed:g})")
        self.canvas.restore_region(self.background)
        for art in self.moving:
            self.ax.draw_artist(art)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def _cycle() -> Iterator[dict[str, str]]:
    from matplotlib import rcParams

    while True:
        yield from rcParams["axes.prop_cycle"]


def animate(traj: Trajectory, path: str | Path, *, speed: float = 1.0, fps: float = 25.0,
            unit: str | None = None, progress: bool = False) -> Path:
    """Write the run as ``path`` (``.mp4`` or ``.gif``) at ``speed`` × real time, ``fps``
    frames per second; the path. FigureError (one line) for another suffix, a speed or fps
    not above 0, an unknown unit; OSError if it cannot be written (nothing is left)."""
    out = Path(path)
    if out.suffix.lower() not in FORMATS:
        raise FigureError(f"{out}: a video is .mp4 or .gif")
    samples = frame_samples(traj, speed=speed, fps=fps)
    scene = _Scene(traj, unit, speed)
    tmp = out.with_name(f".{out.stem}.partial{out.suffix}")
    from tqdm import tqdm

    frames = tqdm(samples, desc="frames", unit="frame", disable=not progress, leave=False)
    write = _write_mp4 if out.suffix.lower() == ".mp4" else _write_gif
    try:
        write(tmp, (scene.draw(int(k)) for k in frames), fps)
        tmp.replace(out)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return out


def _write_mp4(path: Path, frames: Iterator[np.ndarray], fps: float) -> None:
    import imageio_ffmpeg

    writer: Callable[..., object] = imageio_ffmpeg.write_frames
    gen = writer(str(path), _PIXELS, fps=fps, codec="libx264", pix_fmt_out="yuv420p",
                 macro_block_size=2, quality=7, ffmpeg_log_level="error")
    gen.send(None)  # type: ignore[attr-defined]
    try:
        for frame in frames:
            gen.send(frame)  # type: ignore[attr-defined]
    finally:
        gen.close()  # type: ignore[attr-defined]


def _write_gif(path: Path, frames: Iterator[np.ndarray], fps: float) -> None:
    from PIL import Image

    images = [Image.fromarray(f).quantize(colors=128) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], loop=0,
                   duration=round(1000 / fps), optimize=False)
