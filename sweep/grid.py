"""A sweep's points: config fields set by dotted paths, over a grid, a list and seeds.

A *field* is a dotted path into the config's TOML document — ``formation.k_a``,
``realism.pose_sigma``, ``robots[0].start``, ``robots[0].start[2]`` — and the values it takes.
``--set PATH=V1,V2,...`` gives one field over a grid (the points are the cartesian product of
every ``--set``, in the order given, the last varying fastest); ``--points FILE.csv`` gives a
list (a header of paths, one point per row). Both together: every listed point times the grid.
``--seeds S`` sets ``run.seed`` to 0..S-1 for each (innermost). Values are TOML (``0.5``,
``[0, 125, 0]``, ``"lockstep"``; a bare word is a string): the grammar of
:mod:`swarm.config.overrides`, which ``swarm sim --set`` and the others share.

Nothing here knows a config's tables: a path is applied to the document as it is, and the
point is then validated by :func:`swarm.config.model.parse_config`, so a table another change adds
(``[realism]``) is sweepable the moment the config accepts it. Every problem is one line, a
:class:`SweepError`, before anything runs or is written.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import math
import tomllib
import typing
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from swarm.config.model import ConfigError, parse_config
from swarm.config.overrides import OverrideError, Value, cell_text, path_parts, set_path, toml_value

__all__ = ["Field", "Point", "Points", "SweepError", "axes", "cell_text", "check", "parse_set",
           "points_of", "read_points"]

class SweepError(OverrideError):
    """A sweep that cannot be run: one line per problem, each naming what is wrong (a
    malformed path or value is the :class:`~swarm.config.overrides.OverrideError` it is on
    every command)."""


@dataclass(frozen=True)
class Field:
    """A dotted path and the values a sweep gives it, in order."""

    path: str
    values: tuple[Value, ...]


@dataclass(frozen=True)
class Point:
    """One run of a sweep: a value for every swept field (in the table's column order) and the
    seed (``None``: the config's own ``run.seed``)."""

    values: tuple[Value, ...]
    seed: int | None

    def label(self, paths: Sequence[str]) -> str:
        parts = [f"{p}={cell_text(v)}" for p, v in zip(paths, self.values, strict=True)]
        return ", ".join([*parts, *([] if self.seed is None else [f"seed {self.seed}"])])


def _values(text: str, where: str) -> list[Value]:
    """``0.5,1`` or ``[0, 125, 0],[10, 125, 0]``: as a TOML array's items, else comma by
    comma (bare words allowed)."""
    try:
        values: list[Value] = tomllib.loads(f"v = [{text}]")["v"]
    except tomllib.TOMLDecodeError:
        values = [toml_value(item, where) for item in text.split(",")]
    return values


def _checked(path: str, values: Sequence[Value], where: str) -> Field:
    path_parts(path)
    if not values:
        raise SweepError(f"{where}: no values")
    texts = [cell_text(v) for v in values]
    if twice := sorted({t for t in texts if texts.count(t) > 1}):
        raise SweepError(f"{where}: {twice[0]} is listed twice")
    return Field(path, tuple(values))


def parse_set(text: str) -> Field:
    """``--set PATH=V1,V2,...`` -> the field."""
    path, sep, rhs = text.partition("=")
    path = path.strip()
    where = f"--set {text}"
    if not sep or not path:
        raise SweepError(f"--set {text!r}: expected PATH=V1,V2,... (like formation.k_a=0.5,1)")
    return _checked(path, _values(rhs, where), where)


def read_points(path: Path) -> tuple[list[str], list[tuple[Value, ...]]]:
    """``--points FILE.csv``: the header's paths and one tuple of values per row."""
    try:
        with path.open(newline="", encoding="utf-8") as f:
            rows = [r for r in csv.reader(f) if any(c.strip() for c in r)]
    except OSError as err:
        raise SweepError(f"--points {path}: cannot read ({err.strerror})") from None
    except (UnicodeDecodeError, csv.Error) as err:
        raise SweepError(f"--points {path}: not a CSV file ({err})") from None
    if len(rows) < 2:
        raise SweepError(f"--points {path}: expected a header of paths and at least one row")
    header = [h.strip() for h in rows[0]]
    for h in header:
        path_parts(h)
    if len(set(header)) < len(header):
        raise SweepError(f"--points {path}: a path is in the header twice")
    points = []
    for line, row in enumerate(rows[1:], start=2):
        where = f"--points {path}, line {line}"
        if len(row) != len(header):
            raise SweepError(f"{where}: {len(row)} cells for {len(header)} paths")
        points.append(tuple(toml_value(c, where) for c in row))
    if len({tuple(cell_text(v) for v in p) for p in points}) < len(points):
        raise SweepError(f"--points {path}: a point is listed twice")
    return header, points


class Points(Sequence[Point]):
    """Every point of a sweep, in the table's order, made one at a time from its index: the
    list's rows, then the grid's product (the last field fastest), then the seeds. Nothing
    is kept per point, so a sweep of 10⁶ points takes no more memory than one of 10."""

    def __init__(self, base: dict[str, Any], paths: list[str], rows: list[tuple[Value, ...]],
                 grid: Sequence[Field], seeds: int | None) -> None:
        self.base, self.paths, self.rows, self.grid, self.seeds = base, paths, rows, grid, seeds
        self._radix = [len(f.values) for f in grid]
        self._seed_of_base = str(base.get("run", {}).get("seed", 0))

    def __len__(self) -> int:
        return len(self.rows) * math.prod(self._radix) * (self.seeds or 1)

    @typing.overload
    def __getitem__(self, i: int) -> Point: ...
    @typing.overload
    def __getitem__(self, i: slice) -> Sequence[Point]: ...
    def __getitem__(self, i: int | slice) -> Point | Sequence[Point]:
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        if not -len(self) <= i < len(self):
            raise IndexError(i)
        i %= len(self)
        seed = None
        if self.seeds is not None:
            i, seed = divmod(i, self.seeds)
        combo: list[Value] = []
        for field, n in zip(reversed(self.grid), reversed(self._radix), strict=True):
            i, k = divmod(i, n)
            combo.append(field.values[k])
        return Point((*self.rows[i], *reversed(combo)), seed)

    def doc(self, point: Point) -> dict[str, Any]:
        """The point's TOML document: the config's, with the point's values set."""
        doc = copy.deepcopy(self.base)
        for path, value in zip(self.paths, point.values, strict=True):
            set_path(doc, path, value)
        if point.seed is not None:
            set_path(doc, "run.seed", point.seed)
        return doc

    def key(self, point: Point) -> tuple[str, ...]:
        """The point's row key: its swept values' cells and its seed's."""
        values = tuple(cell_text(v) for v in point.values)
        seed = (str(point.seed) if point.seed is not None else values[self.paths.index(
            "run.seed")] if "run.seed" in self.paths else self._seed_of_base)
        return (*values, seed)

    def digest(self) -> str:
        """The SHA-256 of what makes the points (the paths, the list's rows, every field's
        values, the seeds, the config's own seed): the same points, the same digest."""
        text = repr([self.paths, [[cell_text(v) for v in r] for r in self.rows],
                           [[cell_text(v) for v in f.values] for f in self.grid], self.seeds,
                           self._seed_of_base])
        return hashlib.sha256(text.encode()).hexdigest()

    @property
    def keys(self) -> Sequence[tuple[str, ...]]:
        """The row keys in the table's order, made as they are read."""
        return _Keys(self)


class _Keys(Sequence[tuple[str, ...]]):
    def __init__(self, points: Points) -> None:
        self._points = points

    def __len__(self) -> int:
        return len(self._points)

    @typing.overload
    def __getitem__(self, i: int) -> tuple[str, ...]: ...
    @typing.overload
    def __getitem__(self, i: slice) -> Sequence[tuple[str, ...]]: ...
    def __getitem__(self, i: int | slice) -> tuple[str, ...] | Sequence[tuple[str, ...]]:
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        return self._points.key(self._points[i])


def points_of(base: dict[str, Any], listed: tuple[list[str], list[tuple[Value, ...]]] | None,
              grid: Sequence[Field], seeds: int | None, *, checked: bool = True) -> Points:
    """The sweep's points (every path checked; SweepError for a path swept twice), and with
    ``checked`` their :func:`axes` validated (:func:`check`)."""
    list_paths, list_rows = listed if listed is not None else ([], [()])
    paths = [*list_paths, *(f.path for f in grid)]
    if twice := sorted({p for p in paths if paths.count(p) > 1}):
        raise SweepError(f"{twice[0]}: swept twice (by --points and --set, or two --set)")
    if seeds is not None and "run.seed" in paths:
        raise SweepError("run.seed: swept by --set or --points and by --seeds; give one")
    points = Points(base, paths, list(list_rows), grid, seeds)
    if checked:
        check(points, axes(points))
    return points


def axes(points: Points) -> list[Point]:
    """The points through the first one along each field: every value of every field (and
    every listed row, every seed), the others at the first point's — as many as the fields'
    values, not their product."""
    first = points[0]
    list_paths = len(points.paths) - len(points.grid)
    list_rows, grid, seeds = points.rows, points.grid, points.seeds
    out = [first] + [Point((*row, *first.values[list_paths:]), first.seed)
                     for row in list_rows[1:]]
    for j, field in enumerate(grid, start=list_paths):
        out += [Point((*first.values[:j], v, *first.values[j + 1:]), first.seed)
                for v in field.values[1:]]
    out += [Point(first.values, s) for s in range(1, seeds or 1)]
    return out


def check(points: Points, along: Iterable[Point]) -> None:
    """Validate these points by the config's own validation (:func:`axes`: before anything
    runs); SweepError naming the first point with each distinct problem (a bad value in one
    field is one line, not one per point). A problem only some combination of values has is
    found when that point runs (:func:`sweep.figures.run_point` validates it)."""
    problems: dict[str, str] = {}
    for point in along:
        doc = points.doc(point)
        try:
            parse_config(doc)
        except ConfigError as err:
            for line in err.problems:
                problems.setdefault(line, point.label(points.paths))
    if problems:
        raise SweepError("\n".join(f"{where}: {line}" for line, where in problems.items()))
