"""``swarm log plot``: the paper's figures from a log (matplotlib, Agg backend).

- ``trajectories.png`` — robots and virtual leaders in the plane, start (○) and end (■, with
  the final heading) marked: Figs. 6 and 8;
- ``distances.png`` — every pair's distance over time, with r_d and the residual band
  r_d ± band dashed: Figs. 7 and 9;
- ``tracking.png`` — each follower's |E_p| (eq. (16)) to its virtual leader;
- ``orientation.png`` — with two leaders, the angle between the followers' baseline and the
  leaders' baseline (the formation orientation the paper says is kept);
- ``potential.png`` — the formation potential V of eq. (3).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from swarm.analysis.metrics import BOND_FACTOR, orientation_error, tracking_errors
from swarm.analysis.potential import total_potential
from swarm.config.model import Config
from swarm.config.obstacles import outline
from swarm.sim.trajectory import Trajectory

from .topics import CommandTiming

__all__ = ["draw_obstacles", "plot_trajectory"]

_ALL_PAIRS_UP_TO = 6
"""Robots up to which every pair's distance is drawn; beyond, only the bonded pairs."""
_DPI = 120
_LEADER_STYLES = ("--", ":", "-.")


def _save(fig: Figure, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=_DPI)
    plt.close(fig)
    return path


def _heading(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R(θ) = [-sin θ, cos θ] of eq. (1)."""
    return -np.sin(theta), np.cos(theta)


def _trajectories(traj: Trajectory, out: Path, unit: str) -> Path:
    fig, ax = plt.subplots(figsize=(9, 6))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    span = float(np.ptp(traj.poses[:, :, :2])) if traj.poses.size else 1.0
    arrow = 0.04 * max(span, 1e-9)
    for col, rid in enumerate(traj.robot_ids.tolist()):
        c = colors[col % len(colors)]
        p = traj.poses[:, col]
        ax.plot(p[:, 0], p[:, 1], color=c, lw=1.5, label=f"robot {rid}")
        ax.plot(p[0, 0], p[0, 1], "o", color=c, mfc="white", ms=8)
        ax.plot(p[-1, 0], p[-1, 1], "s", color=c, ms=7)
        hx, hy = _heading(p[-1:, 2])
        ax.arrow(p[-1, 0], p[-1, 1], arrow * hx[0], arrow * hy[0], color=c,
                 width=arrow * 0.08, length_includes_head=True)
    for m, lid in enumerate(traj.leader_ids.tolist()):
        q = traj.leaders[:, m]
        ax.plot(q[:, 0], q[:, 1], _LEADER_STYLES[m % len(_LEADER_STYLES)], color="0.25", lw=1.0,
                label=f"virtual leader {lid} (→ robot {int(traj.followers[m])})")
        ax.plot(q[0, 0], q[0, 1], "o", color="0.3", mfc="white", ms=6)
        ax.plot(q[-1, 0], q[-1, 1], "s", color="0.3", ms=5)
    draw_obstacles(ax, traj.config)
    ax.plot([], [], "o", color="k", mfc="white", label="start")
    ax.plot([], [], "s", color="k", label="end (arrow: heading)")
    ax.set_xlabel(f"x ({unit})")
    ax.set_ylabel(f"y ({unit})")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, borderaxespad=0)
    n_l = len(traj.leader_ids)
    ax.set_title(f"Trajectories, {len(traj.robot_ids)} robots, {n_l} virtual "
                 f"leader{'s' if n_l != 1 else ''}")
    return _save(fig, out / "trajectories.png")


def draw_obstacles(ax: Axes, cfg: Config) -> None:
    """The config's obstacles, filled, on a plot in the config's frame and unit."""
    for k, ob in enumerate(cfg.obstacles):
        xy = np.array(outline(ob))
        ax.fill(xy[:, 0], xy[:, 1], color="0.6", alpha=0.6, lw=0,
                label="obstacles" if k == 0 else None)


def _pairs(traj: Trajectory) -> list[tuple[int, int]]:
    n = len(traj.robot_ids)
    iu = np.triu_indices(n, k=1)
    if n <= _ALL_PAIRS_UP_TO:
        return list(zip(iu[0].tolist(), iu[1].tolist(), strict=True))
    final = np.linalg.norm(traj.poses[-1, iu[0], :2] - traj.poses[-1, iu[1], :2], axis=-1)
    keep = final < BOND_FACTOR * traj.config.potential.r_d
    return list(zip(iu[0][keep].tolist(), iu[1][keep].tolist(), strict=True))


def _time_axes(ax: Axes, traj: Trajectory, ylabel: str, title: str, *,
               from_zero: bool = False, legend: bool = False) -> None:
    """The common frame of every time plot: t in s over the whole run, a grid."""
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.set_xlim(float(traj.t[0]), float(traj.t[-1]))
    if from_zero:
        ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    if legend:
        ax.legend(loc="best", fontsize=8)
    ax.set_title(title)


def _distances(traj: Trajectory, out: Path, unit: str) -> Path:
    pot = traj.config.potential
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ids = traj.robot_ids.tolist()
    pairs = _pairs(traj)
    for a, b in pairs:
        d = np.linalg.norm(traj.poses[:, a, :2] - traj.poses[:, b, :2], axis=-1)
        ax.plot(traj.t, d, lw=1.2, label=f"‖r_{ids[a]} − r_{ids[b]}‖" if len(pairs) <= 10
                else None)
    band = pot.band_halfwidth
    ax.axhline(pot.r_d, color="k", lw=0.8, label=f"r_d = {pot.r_d:g} {unit}")
    ax.axhline(pot.r_d - band, color="k", ls="--", lw=0.8,
               label=f"residual band r_d ± {band:g}")
    ax.axhline(pot.r_d + band, color="k", ls="--", lw=0.8)
    ax.axhspan(pot.r_d - band, pot.r_d + band, color="0.85", alpha=0.4)
    ax.axhline(pot.c, color="tab:red", ls=":", lw=0.8, label=f"c = {pot.c:g} (barrier)")
    _time_axes(ax, traj, f"distance ({unit})", "Distances between robots", from_zero=True,
               legend=True)
    return _save(fig, out / "distances.png")


def _tracking(traj: Trajectory, out: Path, unit: str) -> Path:
    fig, ax = plt.subplots(figsize=(8, 4))
    for lid, fid, e in tracking_errors(traj):
        ax.plot(traj.t, e, lw=1.2, label=f"leader {lid} → robot {fid}")
    _time_axes(ax, traj, f"tracking error |E_p| ({unit})", "Tracking errors, eq. (16)",
               from_zero=True, legend=True)
    return _save(fig, out / "tracking.png")


def _orientation(traj: Trajectory, err: np.ndarray, out: Path) -> Path:
    f0, f1 = (int(f) for f in traj.followers[:2])
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(traj.t, np.degrees(err), lw=1.2, color="tab:purple")
    ax.axhline(0.0, color="k", lw=0.8)
    _time_axes(ax, traj, "orientation error (deg)",
               f"Formation orientation: baseline robots {f0}→{f1} vs leaders "
               f"{int(traj.leader_ids[0])}→{int(traj.leader_ids[1])}")
    return _save(fig, out / "orientation.png")


def _potential(traj: Trajectory, out: Path) -> Path:
    pot = traj.config.potential
    stride = max(1, len(traj.t) // 2000)
    t = traj.t[::stride]
    v = np.array([total_potential(p[:, :2], pot) for p in traj.poses[::stride]])
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(t, v, lw=1.2, color="tab:green")
    _time_axes(ax, traj, "V, eq. (3)", "Formation potential")
    return _save(fig, out / "potential.png")


def plot_trajectory(
    traj: Trajectory, out_dir: str | Path, *, unit: str | None = None
) -> list[Path]:
    """Write the figures into ``out_dir``; return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    unit = unit or traj.config.run.length_unit
    files = [_trajectories(traj, out, unit)]
    if len(traj.robot_ids) > 1:
        files.append(_distances(traj, out, unit))
        files.append(_potential(traj, out))
    if len(traj.leader_ids):
        files.append(_tracking(traj, out, unit))
    err = orientation_error(traj)
    if err is not None:
        files.append(_orientation(traj, err, out))
    return files


def plot_timing(samples: list[CommandTiming], period_ms: float, out_dir: str | Path) -> Path:
    """A realtime run's state -> command latency per robot over sim time, with one control
    period marked (a command above it came after the robot had driven a whole period on the
    previous one)."""
    out = Path(out_dir)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i in sorted({s.id for s in samples}):
        mine = [s for s in samples if s.id == i and s.latency_ms >= 0]
        ax.plot([s.t for s in mine], [s.latency_ms for s in mine], ".", ms=2.5,
                label=f"robot {i}")
    ax.axhline(period_ms, color="tab:red", ls="--", lw=0.8,
               label=f"one control period ({period_ms:g} ms)")
    ax.set_yscale("log")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("state → command (ms, wall)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    ax.set_title("Realtime control: each command's latency from its state")
    return _save(fig, out / "timing.png")
