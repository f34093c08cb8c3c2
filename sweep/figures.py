"""One sweep point's run and its row of summary figures: what a worker process computes.

The figures are :class:`swarm.analysis.metrics.Summary`'s, what ``swarm sim`` prints, flattened into
a fixed set of columns (the lists — every bonded pair's distance, every leader's |E_p| — as
one text cell each, so a sweep over a field that changes which pairs are bonded still gives
one rectangular table). Every cell is text in a form that depends only on the run: floats in
Python's shortest round-trip form, no wall-clock time, so the same point gives the same bytes
in any process. Across machines too: the sim is bit-exact on any CPU, and the summary calls
no numpy transcendental function (whose SIMD kernels differ by CPU; its angles are
``math``'s), which ``tests/swarm/sim/test_exactness.py`` checks with them made to raise; so a
cluster of mixed CPUs gives the same table.
"""

from __future__ import annotations

import math
from typing import Any

from swarm.analysis.metrics import Summary, summarize
from swarm.config.model import parse_config
from swarm.sim.run import simulate

__all__ = ["FIGURES", "PLOTTED", "figures_of", "run_point"]

FIGURES: dict[str, str] = {
    "robots": "number of robots",
    "duration": "simulated time (s)",
    "bonded_pairs": "pairs closer than 1.5 r_d at the end",
    "formation": "held: the bonded pairs join every robot into one formation and no two came "
                 "within c; left: not (the band, settling, tracking and residual figures then "
                 "describe no formation: plots leave such rows out)",
    "band_width": "max |d - r_d| over the bonded pairs at the end: the band around r_d they end in",
    "dev_min": "min (d - r_d) over the bonded pairs at the end",
    "dev_max": "max (d - r_d) over the bonded pairs at the end",
    "final_distances": "every bonded pair's final distance: 'a-b d; ...'",
    "settle_time": "time after which every bonded pair stays in r_d ± band (empty: never)",
    "min_distance": "smallest distance between two robots over the run",
    "min_pair": "the pair at that distance, 'a-b'",
    "min_time": "when it first occurs (s)",
    "collision": "min_distance <= c",
    "ep_final": "final |E_p| (eq. (16)), the worst leader's",
    "ep_tail": "max |E_p| over the last quarter, the worst leader's",
    "tracking": "every leader's |E_p|: 'leader->robot final/tail; ...'",
    "orientation_final_deg": "formation orientation error at the end (two or more leaders)",
    "orientation_tail_deg": "its max over the last quarter (deg)",
    "tail_min": "smallest bonded distance over the last quarter (the residual band's floor)",
    "tail_max": "largest bonded distance over the last quarter (its ceiling)",
    "grad_v_tail": "Theorem 1: max |grad V_i| over the robots and the last quarter",
    "e1_tail": "Theorem 1: max |e_1| (eq. (24)) over the followers and the last quarter",
    "e3_tail": "Theorem 1: max |e_3| (rad) over the followers and the last quarter",
    "safety_changed": "commands the [safety] filter changed, over every robot (empty: no filter)",
    "safety_stops": "of them, stops (no command kept every constraint)",
}
"""The row's summary columns and what each holds."""

PLOTTED = {"band_width": "band width: max |d - r_d| at the end ({unit})",
           "settle_time": "settle time (s)", "min_distance": "minimum distance ({unit})",
           "ep_tail": "|E_p|: max over the last quarter ({unit})",
           "grad_v_tail": "Theorem 1: max |grad V| over the last quarter",
           "e3_tail": "Theorem 1: max |e_3| over the last quarter (rad)"}
"""The figures a sweep plots against each field, and their axis labels ({unit}: the
config's length unit)."""


def _num(x: float | None) -> str:
    return "" if x is None else repr(float(x))


def held(s: Summary) -> bool:
    """Whether the run ends as one formation: no collision, and the bonded pairs' graph
    joins all the robots (union-find over the pairs)."""
    if s.min_distance <= s.c:
        return False
    parent: dict[int, int] = {}

    def root(i: int) -> int:
        while parent.setdefault(i, i) != i:
            i = parent[i]
        return i

    for a, b, _ in s.pairs:
        parent[root(a)] = root(b)
    return s.robots <= 1 or (len(parent) == s.robots and len({root(i) for i in parent}) == 1)


def figures_of(s: Summary) -> list[str]:
    """The cells of :data:`FIGURES`, in order."""
    dev = [d - s.r_d for _, _, d in s.pairs]
    orient = s.orientation_error
    cells: dict[str, str] = {
        "robots": str(s.robots),
        "duration": _num(s.duration),
        "bonded_pairs": str(len(s.pairs)),
        "formation": "held" if held(s) else "left",
        "band_width": _num(max(abs(x) for x in dev)) if dev else "",
        "dev_min": _num(min(dev)) if dev else "",
        "dev_max": _num(max(dev)) if dev else "",
        "final_distances": "; ".join(f"{a}-{b} {d!r}" for a, b, d in s.pairs),
        "settle_time": _num(s.settle_time),
        "min_distance": _num(s.min_distance),
        "min_pair": f"{s.min_pair[0]}-{s.min_pair[1]}",
        "min_time": _num(s.min_time),
        "collision": "true" if s.min_distance <= s.c else "false",
        "ep_final": _num(max(t[2] for t in s.tracking)) if s.tracking else "",
        "ep_tail": _num(max(t[3] for t in s.tracking)) if s.tracking else "",
        "tracking": "; ".join(f"{lid}->{fid} {fin!r}/{tail!r}"
                              for lid, fid, fin, tail in s.tracking),
        "orientation_final_deg": "" if orient is None else _num(math.degrees(orient[0])),
        "orientation_tail_deg": "" if orient is None else _num(math.degrees(orient[1])),
        "tail_min": "" if s.tail_band is None else _num(s.tail_band[0]),
        "tail_max": "" if s.tail_band is None else _num(s.tail_band[1]),
        "grad_v_tail": _num(s.residuals.gradient),
        "e1_tail": _num(s.residuals.e1),
        "e3_tail": _num(s.residuals.e3),
        "safety_changed": "" if s.safety is None else str(s.safety.intervened),
        "safety_stops": "" if s.safety is None else str(s.safety.stopped),
    }
    return [cells[name] for name in FIGURES]


def run_point(doc: dict[str, Any]) -> list[str]:
    """The fast sim of one point's (already validated) TOML document, as its figures' cells.
    Module-level, so a process pool and a Dask worker import it by name."""
    return figures_of(summarize(simulate(parse_config(doc))))
