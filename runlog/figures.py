"""The paper's figures of a run, as matplotlib Figures, from any Trajectory (a log's, a ``swarm
sim`` .npz's, a run in memory).

Each function returns a :class:`~matplotlib.figure.Figure` made without pyplot, so nothing
here selects, or changes, the caller's backend (an inline notebook keeps showing figures);
the command line saves them (:mod:`runlog.plot`). Lengths are drawn in ``unit``: the values
are converted (× :func:`unit_factor`), never only the labels. Several runs given together are
overlaid (the first solid, the next dashed, ...), e.g. ``swarm sim`` against ``swarm up``.

- :func:`trajectory_figure` — robots and virtual leaders in the plane (Figs. 6 and 8), with
  formation snapshots at chosen times: each robot a triangle pointing along its heading
  R(θ) = [−sin θ, cos θ] of eq. (1) (θ = 0 along +y), its bonded links, the leaders;
- :func:`distance_figure` — the bonded pairs' distances (all pairs on request), each labelled,
  with r_d, the residual band and the barrier c (Figs. 7 and 9);
- :func:`tracking_figure` — each follower's |E_p| of eq. (16);
- :func:`orientation_figure` — with two leaders, the followers' baseline against theirs;
- :func:`potential_figure` — V of eq. (3);
- :func:`timing_figure` — a realtime run's state → command latency.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from swarm.analysis.metrics import orientation_error, tracking_errors
from swarm.analysis.potential import total_potential
from swarm.config.obstacles import outline
from swarm.sim.trajectory import Trajectory

from .drawing import FigureError, bonded_pairs, robot_triangle, sample_at, unit_factor
from .topics import CommandTiming

__all__ = ["SIZES", "FigureError", "Runs", "all_figures", "bonded_pairs", "distance_figure",
           "orientation_figure", "potential_figure", "robot_triangle", "sample_at",
           "timing_figure", "tracking_figure", "trajectory_figure", "unit_factor"]

SIZES: dict[str, tuple[tuple[float, float], float]] = {
    "screen": ((8.0, 4.5), 10.0),
    "page": ((7.0, 4.2), 9.0),
    "column": ((3.5, 2.6), 7.0),
}
"""A figure's size in inches and its font size in points: on screen, across a page (a paper's
text width), in one column of a two-column paper."""

_LINESTYLES = ("-", "--", ":", "-.")
_LEADER_GREYS = ("0.1", "0.5", "0.7")
_LABELLED_IN_LEGEND = 10
"""Pairs up to which the distance plot names them in its legend; beyond, at each line's end."""
_NAMED_IN_LEGEND = 8
"""Robots up to which the trajectory plot names them in its legend; beyond, at each end."""
_NARROW = 5.0
"""A figure narrower than this (in) has no room beside its axes for a legend."""

Runs = Trajectory | Sequence[Trajectory]
"""One run, or several to overlay (the first is the reference: its config sets r_d, c, ...)."""


def _runs(runs: Runs) -> list[Trajectory]:
    out = [runs] if isinstance(runs, Trajectory) else list(runs)
    if not out:
        raise FigureError("no run to plot")
    return out


def _labels(runs: list[Trajectory], labels: Sequence[str] | None) -> list[str]:
    if labels is None:
        return [f"run {k + 1}" for k in range(len(runs))] if len(runs) > 1 else [""]
    if len(labels) != len(runs):
        raise FigureError(f"{len(labels)} labels for {len(runs)} runs")
    return list(labels)


@dataclass(frozen=True)
class _Frame:
    """What every figure of one call shares: its runs, their labels, the unit, the size."""

    runs: list[Trajectory]
    labels: list[str]
    unit: str
    factor: float
    size: tuple[float, float]
    font: float

    @classmethod
    def of(cls, runs: Runs, labels: Sequence[str] | None, unit: str | None,
           size: str | tuple[float, float], *, lengths: bool = True) -> _Frame:
        """``lengths``: the figure draws lengths (so overlaid runs need one unit)."""
        rs = _runs(runs)
        if isinstance(size, str):
            if size not in SIZES:
                raise FigureError(f"size {size!r}: one of {', '.join(SIZES)} (or inches "
                                  "(width, height))")
            inches, font = SIZES[size]
        else:
            inches, font = (float(size[0]), float(size[1])), SIZES["screen"][1]
        factor = unit_factor(rs[0], unit)
        for r in rs[1:]:
            unit_factor(r, unit)
        if lengths and unit is None and any(
                r.config.run.length_unit != rs[0].config.run.length_unit for r in rs):
            raise FigureError("the runs have different length units: give a unit to draw "
                              "them in")
        return cls(rs, _labels(rs, labels), unit or rs[0].config.run.length_unit, factor,
                   inches, font)

    def factor_of(self, traj: Trajectory) -> float:
        return unit_factor(traj, self.unit)

    def figure(self) -> tuple[Figure, Axes]:
        fig = Figure(figsize=self.size, layout="constrained")
        return fig, fig.add_subplot()

    def finish(self, fig: Figure) -> Figure:
        """The size's fonts on every text (tick labels are made when drawn, so a style
        context at creation would not reach them)."""
        _fonts(fig, self.font)
        return fig

    def style(self, k: int) -> str:
        return _LINESTYLES[k % len(_LINESTYLES)]

    def suffix(self, k: int) -> str:
        return f" ({self.labels[k]})" if self.labels[k] else ""

    def run_legend(self, ax: Axes) -> None:
        """Overlaid runs: which line style is which run."""
        if len(self.runs) > 1:
            for k, label in enumerate(self.labels):
                ax.plot([], [], self.style(k), color="k", label=label)


def _fonts(fig: Figure, size: float) -> None:
    """Title, labels and ticks at ``size``; legends and annotations smaller."""
    for ax in fig.axes:
        ax.title.set_fontsize(size * 1.1)
        ax.xaxis.label.set_fontsize(size)
        ax.yaxis.label.set_fontsize(size)
        ax.tick_params(labelsize=size * 0.9)
        if (legend := ax.get_legend()) is not None:
            for text in legend.get_texts():
                text.set_fontsize(size * 0.8)
        for text in ax.texts:
            text.set_fontsize(size * 0.7)


def _spread(ys: Sequence[float], top: float) -> list[float]:
    """Label heights near ``ys`` (a line's label beside its end, where many ends meet), in
    the same order, at least 3 % of ``top`` apart (less if there are too many), within
    [0, top]."""
    gap = min(0.03 * top, 0.95 * top / max(len(ys), 1))
    order = sorted(range(len(ys)), key=lambda i: ys[i])
    out = [0.0] * len(ys)
    last = -np.inf
    for i in order:
        out[i] = last = max(ys[i], last + gap)
    over = max(0.0, max(out, default=0.0) - 0.98 * top)
    return [y - over for y in out]


def _colors(n: int) -> list[str]:
    from matplotlib import rcParams

    cycle = rcParams["axes.prop_cycle"].by_key()["color"]
    return [cycle[i % len(cycle)] for i in range(n)]


def _snapshot(ax: Axes, traj: Trajectory, k: int, f: float, size: float,
              colors: list[str]) -> None:
    p = traj.poses[k]
    for a, b in bonded_pairs(traj, k):
        ax.plot([f * p[a, 0], f * p[b, 0]], [f * p[a, 1], f * p[b, 1]], color="0.45", lw=0.8,
                zorder=3, gid="link")
    for col in range(len(traj.robot_ids)):
        ax.add_patch(Polygon(robot_triangle(f * p[col, 0], f * p[col, 1], float(p[col, 2]),
                                            size), closed=True, fc=colors[col], ec="k", lw=0.5,
                             zorder=4, gid="robot"))
    for m in range(len(traj.leader_ids)):
        q = traj.leaders[k, m]
        ax.plot(f * q[0], f * q[1], "*", color="k", ms=7, zorder=4, gid="leader")
    top = int(np.argmax(p[:, 1]))
    ax.annotate(f"t = {traj.t[k]:g} s", (f * p[top, 0], f * p[top, 1]), xytext=(0, 8),
                textcoords="offset points", ha="center", fontsize="small", zorder=5)


def trajectory_figure(runs: Runs, *, labels: Sequence[str] | None = None,
                      unit: str | None = None, size: str | tuple[float, float] = "screen",
                      snapshots: Sequence[float] = ()) -> Figure:
    """Robots' and virtual leaders' paths in the plane, start (○) and end (■) marked, and at
    each time of ``snapshots`` (s) the formation: robots as triangles along R(θ) of eq. (1),
    bonded links grey, leaders ★."""
    fr = _Frame.of(runs, labels, unit, size)
    fig, ax = fr.figure()
    ref = fr.runs[0]
    colors = _colors(len(ref.robot_ids))
    named = len(ref.robot_ids) <= _NAMED_IN_LEGEND  # else each id beside its path's end
    span = fr.factor * float(np.ptp(ref.poses[:, :, :2])) if ref.poses.size else 1.0
    for k, traj in enumerate(fr.runs):
        f, ls = fr.factor_of(traj), fr.style(k)
        for col, rid in enumerate(traj.robot_ids.tolist()):
            c = colors[col % len(colors)]
            p = f * traj.poses[:, col, :2]
            ax.plot(p[:, 0], p[:, 1], ls, color=c, lw=1.2, gid=f"robot {rid}",
                    label=f"robot {rid}" if k == 0 and named else None)
            ax.plot(p[0, 0], p[0, 1], "o", color=c, mfc="white", ms=5)
            ax.plot(p[-1, 0], p[-1, 1], "s", color=c, ms=4)
            if k == 0 and not named:
                ax.annotate(str(rid), (p[-1, 0], p[-1, 1]), xytext=(3, 3), color=c,
                            textcoords="offset points")
        for m, lid in enumerate(traj.leader_ids.tolist()):
            q = f * traj.leaders[:, m, :2]
            ax.plot(q[:, 0], q[:, 1], ls, color=_LEADER_GREYS[m % len(_LEADER_GREYS)], lw=0.8,
                    gid=f"leader {lid}",
                    label=(f"leader {lid} (→ robot {int(traj.followers[m])})" if k == 0
                           else None))
        for t in snapshots:
            _snapshot(ax, traj, sample_at(traj, t), f, 0.035 * max(span, 1e-9), colors)
    _obstacles(ax, ref, fr.factor_of(ref))
    ax.plot([], [], "o", color="k", mfc="white", label="start")
    ax.plot([], [], "s", color="k", label="end")
    if snapshots:
        ax.plot([], [], "^", color="0.6", mec="k", label="robot at a snapshot (heading)")
        ax.plot([], [], "*", color="k", label="leader at a snapshot")
    fr.run_legend(ax)
    ax.set_xlabel(f"x ({fr.unit})")
    ax.set_ylabel(f"y ({fr.unit})")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    if fr.size[0] < _NARROW:  # one column: the legend below, not beside
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.25), ncols=2, borderaxespad=0)
    else:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0)
    n_l = len(ref.leader_ids)
    ax.set_title(f"Trajectories, {len(ref.robot_ids)} robots, {n_l} virtual "
                 f"leader{'s' if n_l != 1 else ''}")
    return fr.finish(fig)


def _obstacles(ax: Axes, traj: Trajectory, factor: float) -> None:
    """The run's obstacles (``[[obstacles]]``), filled, their outlines scaled to the plot's
    unit."""
    for k, ob in enumerate(traj.config.obstacles):
        xy = factor * np.array(outline(ob))
        ax.fill(xy[:, 0], xy[:, 1], color="0.6", alpha=0.6, lw=0, gid=f"obstacle {k}",
                label="obstacles" if k == 0 else None)


def _time_axes(ax: Axes, fr: _Frame, ylabel: str, title: str, *, from_zero: bool = False,
               legend: bool = True) -> None:
    """The common frame of every time plot: t in s over the whole run, a grid."""
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.set_xlim(min(float(r.t[0]) for r in fr.runs), max(float(r.t[-1]) for r in fr.runs))
    if from_zero:
        ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    if legend and ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best")
    ax.set_title(title)


def distance_figure(runs: Runs, *, labels: Sequence[str] | None = None,
                    unit: str | None = None, size: str | tuple[float, float] = "screen",
                    pairs: str = "bonded") -> Figure:
    """Distances between robots over time: the pairs bonded at the end (closer than
    BOND_FACTOR r_d, the summary's), or ``pairs="all"``; each labelled ``i–j``. r_d, the
    residual band and the barrier c are drawn in the same unit."""
    if pairs not in ("bonded", "all"):
        raise FigureError(f"pairs {pairs!r}: bonded or all")
    fr = _Frame.of(runs, labels, unit, size)
    fig, ax = fr.figure()
    ref = fr.runs[0]
    ids = ref.robot_ids.tolist()
    n = len(ids)
    chosen = (bonded_pairs(ref) if pairs == "bonded" else
              [(a, b) for a in range(n) for b in range(a + 1, n)])
    colors = _colors(len(chosen))
    in_legend = len(chosen) <= _LABELLED_IN_LEGEND
    ends: list[tuple[str, float, float, str]] = []
    """Beyond the legend's pairs: each line's name, end and colour, labelled beside it."""
    for k, traj in enumerate(fr.runs):
        f, cols = fr.factor_of(traj), traj.robot_ids.tolist()
        for (a, b), c in zip(chosen, colors, strict=True):
            if ids[a] not in cols or ids[b] not in cols:
                continue
            pa, pb = traj.poses[:, cols.index(ids[a]), :2], traj.poses[:, cols.index(ids[b]), :2]
            d = f * np.hypot(*(pa - pb).T)
            name = f"{ids[a]}–{ids[b]}"
            ax.plot(traj.t, d, fr.style(k), color=c, lw=1.0, gid=f"pair {name}",
                    label=f"‖r_{ids[a]} − r_{ids[b]}‖" if in_legend and k == 0 else None)
            if not in_legend and k == 0:
                ends.append((name, float(traj.t[-1]), float(d[-1]), c))
    pot, f = ref.config.potential, fr.factor
    band = pot.band_halfwidth
    ax.axhline(f * pot.r_d, color="k", lw=0.8, gid="r_d", label=f"r_d = {f * pot.r_d:g} {fr.unit}")
    ax.axhspan(f * (pot.r_d - band), f * (pot.r_d + band), color="0.85", alpha=0.5, gid="band",
               label=f"band r_d ± {f * band:g} {fr.unit}")
    ax.axhline(f * pot.c, color="tab:red", ls=":", lw=0.8, gid="c",
               label=f"c = {f * pot.c:g} {fr.unit} (barrier)")
    fr.run_legend(ax)
    what = "bonded pairs" if pairs == "bonded" else "all pairs"
    _time_axes(ax, fr, f"distance ({fr.unit})", f"Distances between robots ({what})",
               from_zero=True)
    if ends:  # each line named in a column right of the run's end, inside the axes
        span = float(ref.t[-1] - ref.t[0])
        ax.set_xlim(float(ref.t[0]), float(ref.t[-1]) + 0.1 * span)
        heights = _spread([y for _, _, y, _ in ends], ax.get_ylim()[1])
        for (name, t, y, c), h in zip(ends, heights, strict=True):
            ax.annotate(name, (t, y), xytext=(t + 0.03 * span, h), color=c, va="center",
                        arrowprops={"arrowstyle": "-", "color": c, "lw": 0.4, "relpos": (0, 0.5)})
    return fr.finish(fig)


def tracking_figure(runs: Runs, *, labels: Sequence[str] | None = None,
                    unit: str | None = None, size: str | tuple[float, float] = "screen"
                    ) -> Figure:
    """Each follower's distance |E_p| to its virtual leader, eq. (16)."""
    fr = _Frame.of(runs, labels, unit, size)
    fig, ax = fr.figure()
    colors = _colors(len(fr.runs[0].leader_ids))
    for k, traj in enumerate(fr.runs):
        f = fr.factor_of(traj)
        for (lid, fid, e), c in zip(tracking_errors(traj), colors, strict=False):
            ax.plot(traj.t, f * e, fr.style(k), color=c, lw=1.0, gid=f"leader {lid}",
                    label=f"leader {lid} → robot {fid}" if k == 0 else None)
    fr.run_legend(ax)
    _time_axes(ax, fr, f"|E_p| ({fr.unit})", "Tracking errors, eq. (16)", from_zero=True)
    return fr.finish(fig)


def orientation_figure(runs: Runs, *, labels: Sequence[str] | None = None,
                       size: str | tuple[float, float] = "screen") -> Figure | None:
    """With two leaders: the angle from the leaders' baseline to their followers' (deg);
    None with fewer."""
    fr = _Frame.of(runs, labels, None, size, lengths=False)
    ref = fr.runs[0]
    if orientation_error(ref) is None:
        return None
    fig, ax = fr.figure()
    for k, traj in enumerate(fr.runs):
        err = orientation_error(traj)
        if err is not None:
            ax.plot(traj.t, np.degrees(err), fr.style(k), lw=1.0, color="tab:purple",
                    gid="orientation")
    ax.axhline(0.0, color="k", lw=0.8)
    f0, f1 = (int(f) for f in ref.followers[:2])
    fr.run_legend(ax)
    _time_axes(ax, fr, "orientation error (deg)",
               f"Formation orientation: robots {f0}→{f1} vs leaders "
               f"{int(ref.leader_ids[0])}→{int(ref.leader_ids[1])}")
    return fr.finish(fig)


def potential_figure(runs: Runs, *, labels: Sequence[str] | None = None,
                     size: str | tuple[float, float] = "screen") -> Figure:
    """V of eq. (3) over time. V is a number computed from lengths in the run's own unit
    (J of eq. (29) takes a logarithm of d − c), so no unit converts it: the axis says which
    unit its lengths are in."""
    fr = _Frame.of(runs, labels, None, size, lengths=False)
    fig, ax = fr.figure()
    for k, traj in enumerate(fr.runs):
        stride = max(1, len(traj.t) // 2000)
        v = [total_potential(p[:, :2], traj.config.potential) for p in traj.poses[::stride]]
        ax.plot(traj.t[::stride], v, fr.style(k), lw=1.0, color="tab:green", gid="V")
    fr.run_legend(ax)
    unit = fr.runs[0].config.run.length_unit
    _time_axes(ax, fr, f"V, eq. (3) (lengths in {unit})", "Formation potential")
    return fr.finish(fig)


def timing_figure(samples: Sequence[CommandTiming], period_ms: float, *,
                  size: str | tuple[float, float] = "screen") -> Figure:
    """A realtime run's state → command latency per robot over sim time, one control period
    marked (a command above it came after the robot had driven a whole period on the
    previous one)."""
    inches, font = SIZES[size] if isinstance(size, str) else (size, SIZES["screen"][1])
    fig = Figure(figsize=inches, layout="constrained")
    ax = fig.add_subplot()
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
    ax.legend(loc="best")
    ax.set_title("Realtime control: each command's latency from its state")
    _fonts(fig, font)
    return fig


def all_figures(runs: Runs, *, labels: Sequence[str] | None = None, unit: str | None = None,
                size: str | tuple[float, float] = "screen", snapshots: Sequence[float] = (),
                pairs: str = "bonded") -> dict[str, Figure]:
    """Every figure the runs have, by name (``trajectories``, ``distances``, ``potential``
    with two robots or more, ``tracking`` with a leader, ``orientation`` with two)."""
    ref = _runs(runs)[0]
    out = {"trajectories": trajectory_figure(runs, labels=labels, unit=unit, size=size,
                                             snapshots=snapshots)}
    if len(ref.robot_ids) > 1:
        out["distances"] = distance_figure(runs, labels=labels, unit=unit, size=size,
                                           pairs=pairs)
        out["potential"] = potential_figure(runs, labels=labels, size=size)
    if len(ref.leader_ids):
        out["tracking"] = tracking_figure(runs, labels=labels, unit=unit, size=size)
    if (fig := orientation_figure(runs, labels=labels, size=size)) is not None:
        out["orientation"] = fig
    return out
