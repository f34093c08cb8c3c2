"""The run summary every front end prints: ``swarm sim``, ``swarm up``, ``swarm log info``.

Computed from a :class:`~swarm.sim.trajectory.Trajectory` alone, so a log gives the same figures
as the run that wrote it.

Which distances count: the *bonded* pairs, those whose final distance is below 1.5 r_d.
In the paper's three-robot triangle that is every pair; in a larger swarm it is the first
shell of neighbours (a planar lattice's second shell sits at √3 r_d ≈ 1.73 r_d), since pairs
further apart inside R_s settle wherever the whole formation's minimum puts them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swarm.analysis.obstacles import ObstacleSummary, obstacle_summary
from swarm.analysis.per_row import per_row
from swarm.analysis.residuals import Residuals, residuals
from swarm.law.control import wrap
from swarm.law.safety import INTERVENED, STOPPED
from swarm.sim.neighbours import doubling_spans, pair_order, pairs_within, verlet_spans
from swarm.sim.trajectory import Trajectory

__all__ = ["SafetyCounts", "Summary", "format_summary", "orientation_error", "safety_counts",
           "summarize", "tracking_errors"]

BOND_FACTOR = 1.5
_LISTED_PAIRS = 10  # beyond this many bonded pairs only their spread is printed


@dataclass(frozen=True)
class SafetyCounts:
    """What the safety filter did over a run (``[safety]``)."""

    radius: float
    """How close the filter lets two robots' centres come."""
    per_robot: list[tuple[int, int, int]]
    """(robot id, commands the filter changed, of which stops), for every robot, in id order."""

    @property
    def intervened(self) -> int:
        return sum(n for _, n, _ in self.per_robot)

    @property
    def stopped(self) -> int:
        return sum(s for _, _, s in self.per_robot)


@dataclass(frozen=True)
class Summary:
    r_d: float
    c: float
    band: float
    pairs: list[tuple[int, int, float]]
    """Bonded pairs (id_a, id_b, final distance)."""
    settle_time: float | None
    """Time after which every bonded pair stays in r_d ± band (None: never)."""
    min_distance: float
    min_pair: tuple[int, int]
    min_time: float
    tracking: list[tuple[int, int, float, float]]
    """Per leader: (leader id, follower id, final |E_p|, max |E_p| over the last quarter)."""
    orientation_error: tuple[float, float] | None
    """Two or more leaders: (final, max over the last quarter) of the angle between the
    first two followers' baseline and their leaders' baseline (rad)."""
    duration: float
    robots: int
    residuals: Residuals
    """Theorem 1's: ‖∇V‖, |e_1|, |e_3| over the last quarter (:mod:`swarm.analysis.residuals`)."""
    tail_band: tuple[float, float] | None
    """The smallest and largest bonded distance over the last quarter: the residual band the
    distances chatter in (None: no bonded pair)."""
    safety: SafetyCounts | None = None
    """The safety filter's interventions (None: no ``[safety]``, or no verdicts recorded)."""
    obstacles: ObstacleSummary | None = None
    """The closest approach to an obstacle and the contacts (None: no obstacle)."""


def _rows(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x and y of every robot as contiguous rows over the ticks: (robots, ticks) each."""
    return np.ascontiguousarray(poses[:, :, 0].T), np.ascontiguousarray(poses[:, :, 1].T)


def _row_distances(x: np.ndarray, y: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """d_ab of the pairs (a, b) over the ticks of the rows: (pairs, ticks)."""
    dx = x[a] - x[b]
    dy = y[a] - y[b]
    return np.sqrt(dx * dx + dy * dy)


def _pair_distances(poses: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """d_ab of the pairs (a, b) at every tick of ``poses``: (ticks, pairs); the callers
    bound ticks x pairs (:data:`_CHUNK`)."""
    dx = poses[:, a, 0] - poses[:, b, 0]
    dy = poses[:, a, 1] - poses[:, b, 1]
    return np.sqrt(dx * dx + dy * dy)


Closest = tuple[float, int, int, int]
"""(d, tick, a, b): a distance, where it occurs first (earliest tick, then lowest pair a < b)."""
_NONE: Closest = (math.inf, 0, 0, 1)
_CHUNK = 2_000_000
"""Pair distances computed at once (ticks x pairs), to bound the temporary arrays."""


def _first_min(poses: np.ndarray, a: np.ndarray, b: np.ndarray, lo: int, hi: int,
               best: Closest) -> Closest:
    """The closest of the pairs (a, b), sorted by (a, b), over ticks lo..hi-1, if closer
    than ``best`` (which an equal distance does not replace: the earlier one stays)."""
    chunk = max(1, _CHUNK // max(1, len(a)))
    for start in range(lo, hi, chunk):
        d = _pair_distances(poses[start : min(hi, start + chunk)], a, b)
        kk, pp = np.unravel_index(np.argmin(d), d.shape)
        if d[kk, pp] < best[0]:
            best = (float(d[kk, pp]), start + int(kk), int(a[pp]), int(b[pp]))
    return best


def _min_distance(poses: np.ndarray, radius: float) -> Closest:
    """Smallest distance between any two robots over the run, and where it occurs first.

    Few robots: every pair, by chunks of ticks. Many: the run's minimum is at most the last
    tick's, so only pairs that close can hold it; :func:`_min_closer` finds them without
    searching cells every tick. ``radius`` (R_s) bounds that search when no pair ends
    within it; every pair is searched if none is ever closer. The same answer either way."""
    n = poses.shape[1]
    if n < 2:
        return _NONE
    if n > _CELL_SEARCH_FROM:
        a, b = pairs_within(poses[-1, :, :2], radius)
        reach = radius
        if len(a):
            reach = float(np.nextafter(_pair_distances(poses[-1:], a, b).min(), np.inf))
        best = _min_closer(poses, reach)
        if best[0] < math.inf:
            return best
    iu = np.triu_indices(n, k=1)
    return _first_min(poses, iu[0], iu[1], 0, len(poses), _NONE)


def _min_closer(poses: np.ndarray, reach: float) -> Closest:
    """The run's closest pair if it is closer than ``reach``, else :data:`_NONE`: the
    candidates of each span of :func:`verlet_spans` (skin ``reach``), their distances over
    the whole span at once."""
    best = _NONE
    for k, end, i, j in verlet_spans(poses, reach, reach, _CHUNK):
        if len(i):
            a, b = np.minimum(i, j), np.maximum(i, j)
            order = pair_order(a, b, poses.shape[1])
            best = _first_min(poses, a[order], b[order], k, end, best)
    return best if best[0] < reach else _NONE


_CELL_SEARCH_FROM = 64
"""Robots beyond which :func:`_min_distance` searches near pairs instead of every pair."""


_PAIR_BLOCK = 256
"""Pairs whose distances over the run are looked at together (a few MB, not the run's all)."""


def _settle_time(t: np.ndarray, poses: np.ndarray, a: np.ndarray, b: np.ndarray, r_d: float,
                 band: float) -> float | None:
    """Time after which every pair (a, b) stays in r_d ± band (None: not at the end).

    Looked for backwards from the last tick, in spans doubling from 64 ticks up to
    :data:`_CHUNK` positions: only the ticks after the last one outside the band are read
    (the last alone, if it is outside), a span at a time."""

    def inside(lo: int, hi: int) -> np.ndarray:
        x, y = _rows(poses[lo:hi])
        ok = np.ones(hi - lo, dtype=bool)
        for p in range(0, len(a), _PAIR_BLOCK):
            d = _row_distances(x, y, a[p : p + _PAIR_BLOCK], b[p : p + _PAIR_BLOCK])
            ok &= (np.abs(d - r_d) <= band).all(axis=0)
        return ok

    end = len(t)
    if not inside(end - 1, end)[0]:
        return None
    most = max(64, _CHUNK // max(1, poses.shape[1]))
    for lo, hi in doubling_spans(0, end - 1, 64, most, backward=True):
        outside = np.flatnonzero(~inside(lo, hi))
        if len(outside):
            return float(t[lo + outside[-1] + 1])
    return float(t[0])


def _extent(poses: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """The smallest and largest distance of the pairs (a, b) over the ticks of ``poses``,
    :data:`_PAIR_BLOCK` pairs at a time."""
    x, y = _rows(poses)
    lo, hi = math.inf, -math.inf
    for p in range(0, len(a), _PAIR_BLOCK):
        d = _row_distances(x, y, a[p : p + _PAIR_BLOCK], b[p : p + _PAIR_BLOCK])
        lo, hi = min(lo, float(d.min())), max(hi, float(d.max()))
    return lo, hi


def tracking_errors(traj: Trajectory) -> list[tuple[int, int, np.ndarray]]:
    """Per virtual leader: (leader id, follower id, |E_p| of eq. (16) at every sample)."""
    ids = traj.robot_ids.tolist()
    return [(lid, fid, np.sqrt(((traj.leaders[:, m, :2] - traj.poses[:, ids.index(fid), :2])
                                ** 2).sum(axis=-1)))
            for m, (lid, fid) in enumerate(zip(traj.leader_ids.tolist(),
                                               traj.followers.tolist(), strict=True))]


def orientation_error(traj: Trajectory) -> np.ndarray | None:
    """With two or more leaders: the signed angle (rad, wrapped) at every sample from the
    first two leaders' baseline to their followers' baseline; None with fewer leaders."""
    if len(traj.leader_ids) < 2:
        return None
    ids = traj.robot_ids.tolist()
    r0, r1 = (ids.index(int(f)) for f in traj.followers[:2])
    f = traj.poses[:, r1, :2] - traj.poses[:, r0, :2]
    ld = traj.leaders[:, 1, :2] - traj.leaders[:, 0, :2]
    return per_row(lambda fx, fy, lx, ly: wrap(math.atan2(fy, fx) - math.atan2(ly, lx)),
                   f[:, 0], f[:, 1], ld[:, 0], ld[:, 1])


def safety_counts(traj: Trajectory) -> SafetyCounts | None:
    """Per robot, the commands the safety filter changed and stopped (None without it)."""
    sf, verdicts = traj.config.safety, traj.safety
    if sf is None or verdicts is None:
        return None
    changed = (verdicts >= INTERVENED).sum(axis=0).tolist()
    stops = (verdicts == STOPPED).sum(axis=0).tolist()
    return SafetyCounts(sf.radius, [(int(i), int(n), int(s)) for i, n, s in
                                    zip(traj.robot_ids.tolist(), changed, stops, strict=True)])


def summarize(traj: Trajectory) -> Summary:
    cfg = traj.config
    pot = cfg.potential
    ids = traj.robot_ids.tolist()
    poses, t = traj.poses, traj.t
    n = len(ids)
    tail = slice(len(t) - max(1, len(t) // 4), None)

    # The bonded pairs by a cell search at the last tick (every pair closer than 1.5 r_d,
    # in (a, b) order): no all-pairs array, which at 10,000 robots would be 50 million.
    a, b = pairs_within(poses[-1, :, :2], BOND_FACTOR * pot.r_d)
    final = _pair_distances(poses[-1:], a, b)[0]
    pairs = [(ids[i], ids[j], d)
             for i, j, d in zip(a.tolist(), b.tolist(), final.tolist(), strict=True)]
    settle = _settle_time(t, poses, a, b, pot.r_d, pot.band_halfwidth) if len(a) else None
    tail_band = _extent(poses[tail], a, b) if len(a) else None

    dmin, kmin, amin, bmin = _min_distance(poses, pot.R_s)

    tracking = [(lid, fid, float(e[-1]), float(e[tail].max()))
                for lid, fid, e in tracking_errors(traj)]
    err = orientation_error(traj)
    orientation = None if err is None else (float(abs(err[-1])), float(np.abs(err[tail]).max()))

    return Summary(
        r_d=pot.r_d, c=pot.c, band=pot.band_halfwidth, pairs=pairs, settle_time=settle,
        min_distance=dmin, min_pair=(ids[amin], ids[bmin]) if n > 1 else (ids[0], ids[0]),
        min_time=float(t[kmin]), tracking=tracking, orientation_error=orientation,
        duration=float(t[-1]), robots=n, residuals=residuals(traj), tail_band=tail_band,
        safety=safety_counts(traj), obstacles=obstacle_summary(cfg, t, poses, ids),
    )


def _safety_lines(s: Summary) -> list[str]:
    """The safety filter's counts and the closest approach against its radius."""
    sc = s.safety
    assert sc is not None
    busy = [(i, n, st) for i, n, st in sc.per_robot if n]
    listed = ", ".join(f"{i}: {n}" + (f" ({st} stops)" if st else "")
                       for i, n, st in busy[:_LISTED_PAIRS])
    more = f", and {len(busy) - _LISTED_PAIRS} more robots" if len(busy) > _LISTED_PAIRS else ""
    lines = [f"safety filter: {sc.intervened} commands changed ({sc.stopped} stops)"
             + (f"; by robot {listed}{more}" if busy else "")]
    if s.robots > 1:
        verdict = "ok" if s.min_distance >= sc.radius else "BELOW THE RADIUS"
        lines.append(f"closest approach {s.min_distance:.2f} vs safety radius {sc.radius:g}: "
                     f"{verdict}")
    return lines


def format_summary(s: Summary) -> str:
    lines = [f"{s.robots} robots, {s.duration:g} s simulated; r_d = {s.r_d:g}, "
             f"band r_d ± {s.band:g}, c = {s.c:g}"]
    if s.pairs:
        dist = np.array([p[2] for p in s.pairs])
        if len(s.pairs) <= _LISTED_PAIRS:
            listed = ", ".join(f"{a}-{b} {d:.2f}" for a, b, d in s.pairs)
            lines.append(f"final distances (bonded pairs): {listed}")
        lines.append(f"final bonded distance - r_d: min {dist.min() - s.r_d:+.2f}, "
                     f"max {dist.max() - s.r_d:+.2f} over {len(s.pairs)} pairs")
        if s.tail_band is not None:
            lo, hi = s.tail_band
            lines.append(f"bonded distances over last quarter: {lo:.2f} to {hi:.2f} "
                         f"(r_d {lo - s.r_d:+.2f} to {hi - s.r_d:+.2f})")
    else:
        lines.append("final distances: no pair within 1.5 r_d")
    lines.append("settled into the band at t = "
                 + (f"{s.settle_time:.2f} s" if s.settle_time is not None else "never (not inside "
                    "the band at the end)"))
    verdict = "COLLISION" if s.min_distance <= s.c else "ok"
    if s.robots < 2:
        lines.append("minimum distance: none (one robot: no pair to collide)")
    else:
        lines.append(f"minimum distance {s.min_distance:.2f} (robots {s.min_pair[0]}-"
                     f"{s.min_pair[1]} at t = {s.min_time:.2f} s) vs c = {s.c:g}: {verdict}")
    if s.safety is not None:
        lines += _safety_lines(s)
    for lid, fid, final, worst in s.tracking:
        lines.append(f"leader {lid} -> robot {fid}: |E_p| final {final:.2f}, "
                     f"max over last quarter {worst:.2f}")
    if s.obstacles is not None:
        o = s.obstacles
        lines.append(f"closest to an obstacle {o.clearance:.2f} from its surface (robot {o.robot}"
                     f", obstacles[{o.obstacle}] at t = {o.time:.2f} s); contacts: {o.contacts}")
    if s.orientation_error is not None:
        fin, worst = s.orientation_error
        lines.append(f"formation orientation error: final {math.degrees(fin):.2f} deg, "
                     f"max over last quarter {math.degrees(worst):.2f} deg")
    r = s.residuals
    figures = ([] if r.gradient is None else [f"|grad V| {r.gradient:.3g}"]) + (
        [] if r.e1 is None or r.e3 is None else [f"|e_1| {r.e1:.3g}", f"|e_3| {r.e3:.3g} rad"])
    if figures:
        lines.append("Theorem 1 residuals (max over last quarter): " + ", ".join(figures))
    return "\n".join(lines)
