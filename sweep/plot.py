"""A sweep's figures: one PNG per swept field (matplotlib Figures without pyplot: the
caller's backend is never changed).

Six panels (:data:`sweep.figures.PLOTTED`: band width, settle time, minimum distance,
|E_p|, and Theorem 1's residuals ‖∇V‖ and |e_3|) against the field's values. Each
combination of the other fields' values is one line: the median over the seeds, with the
band from their minimum to their maximum shaded. A field whose values are not all numbers
(a start pose, a mode) is drawn at evenly spaced positions labelled with its values. A point
whose figure is empty (settle time: never) is left out of that panel's median and band, and
so is a point whose run left the formation (its ``formation`` cell: its band and tracking
figures describe no formation), from every panel but the minimum distance; the title says
how many.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from pathlib import Path

from matplotlib.axes import Axes
from matplotlib.figure import Figure

from swarm.config.overrides import Value, cell_text

from .figures import PLOTTED
from .grid import Point

__all__ = ["plot_sweep"]

_DPI = 110
_MOST_LINES = 12
"""Lines per panel beyond which the legend is left out (it would hide the panel)."""


def _numeric(values: Sequence[Value]) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) for v in values)


def _panel(ax: Axes, xs: list[float], groups: dict[str, list[list[float]]], label: str) -> None:
    for name, per_x in groups.items():
        keep = sorted((x, ys) for x, ys in zip(xs, per_x, strict=True) if ys)  # by x: a list
        # may give a field's values in any order
        if not keep:
            continue
        x = [k[0] for k in keep]
        med = [statistics.median(ys) for _, ys in keep]
        line, = ax.plot(x, med, marker="o", ms=4, lw=1.5, label=name)
        ax.fill_between(x, [min(ys) for _, ys in keep], [max(ys) for _, ys in keep],
                        color=line.get_color(), alpha=0.2, lw=0)
    ax.set_ylabel(label)
    ax.grid(True, alpha=0.3)


def plot_sweep(title: str, paths: Sequence[str], points: Sequence[Point],
               figures: Sequence[dict[str, str]], out: Path, unit: str) -> list[Path]:
    """The PNGs of a sweep whose point ``points[i]`` gave the figures ``figures[i]``
    (column -> cell), written into ``out``; their paths. A field given one value only (a
    shorter ``run.duration`` for every point) is a setting, not swept: named in the titles,
    given no plot of its own. Lengths are in ``unit``."""
    out.mkdir(exist_ok=True)
    values = [list(dict.fromkeys(p.values[j] for p in points)) for j in range(len(paths))]
    swept = [j for j in range(len(paths)) if len(values[j]) > 1]
    fixed = ", ".join(f"{paths[j]}={cell_text(values[j][0])}" for j in range(len(paths))
                      if j not in swept)
    seeds = len({p.seed for p in points})
    spread = f"median and min-max over {seeds} seeds" if seeds > 1 else "one seed"
    if left := sum(row["formation"] == "left" for row in figures):
        spread += f"; {left} of {len(figures)} points left the formation, drawn in minimum " \
                  "distance only"
    files = []
    for j in swept:
        path = paths[j]
        at = {cell_text(v): k for k, v in enumerate(values[j])}
        numeric = _numeric(values[j])
        xs = ([float(v) for v in values[j]] if numeric
              else [float(k) for k in range(len(values[j]))])
        others = [k for k in swept if k != j]
        fig = Figure(figsize=(11, 10.5))
        axes = fig.subplots(3, 2, sharex=True)
        for ax, (column, label) in zip(axes.flat, PLOTTED.items(), strict=True):
            groups: dict[str, list[list[float]]] = {}
            for p, row in zip(points, figures, strict=True):
                name = ", ".join(f"{paths[k]}={cell_text(p.values[k])}" for k in others) or path
                per_x = groups.setdefault(name, [[] for _ in values[j]])
                if row[column] != "" and (row["formation"] != "left"
                                          or column == "min_distance"):
                    per_x[at[cell_text(p.values[j])]].append(float(row[column]))
            _panel(ax, xs, groups, label.format(unit=unit))
            if not numeric:
                ax.set_xticks(xs, [cell_text(v) for v in values[j]], rotation=20)
        for ax in axes[-1]:
            ax.set_xlabel(path)
        if len(groups) <= _MOST_LINES:
            axes[0, 0].legend(fontsize=8)
        fig.suptitle(f"{title}: {path} ({spread}" + (f"; {fixed})" if fixed else ")"))
        fig.tight_layout()
        files.append(out / f"{path}.png")
        fig.savefig(files[-1], dpi=_DPI)
    return files
