"""A sweep's output directory: ``sweep.json`` (which sweep it is) and ``sweep.csv`` (its rows).

Resumable by construction:

- each finished point is appended to ``sweep.csv`` as one ``os.write`` of its whole line
  (the main process is the only writer; a write to a regular file is not split by a signal),
  so the file holds whole rows in the order they finished;
- a rerun reads the rows back and skips their points. A last line without its newline (the
  disk filled mid-write) is cut off first, so no half row is ever counted;
- the points' keys are a lazy sequence (:class:`sweep.grid.Points`): nothing here holds one
  entry per point, only the finished rows;
- when every point is done the file is rewritten in the sweep's own order (into a temporary
  file, then renamed), so a sweep killed any number of times gives the same bytes as one
  that never was.

``sweep.json`` names the config (its SHA-256), the columns and the points (their SHA-256):
a rerun with another config or other points is refused rather than mixed in. An exclusive
lock on the directory keeps a second sweep from writing the same directory at once.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import hashlib
import io
import json
import os
import tempfile
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from types import TracebackType

from .grid import SweepError

__all__ = ["SweepStore"]

Key = tuple[str, ...]
"""A row's swept-value and seed cells: which point it is."""


def _line(cells: Sequence[str]) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cells)
    return buf.getvalue()


def _replace(path: Path, text: str) -> None:
    """Write ``path`` whole or not at all: a temporary file beside it, then renamed."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


class SweepStore:
    """The directory's rows: which points are done, one more row, the final table."""

    SPEC = "sweep.json"
    TABLE = "sweep.csv"

    def __init__(self, out: Path, config_bytes: bytes, header: Sequence[str],
                 keys: Sequence[Key], points_sha256: str | None = None) -> None:
        """``points_sha256`` names the points (:meth:`sweep.grid.Points.digest`, which costs
        nothing per point); None: the SHA-256 of every key's line."""
        self.out = out
        self.header = list(header)
        self.keys = keys
        self.width = len(keys[0]) if keys else 0
        if points_sha256 is None:
            points = hashlib.sha256()
            for k in self.keys:
                points.update(_line(k).encode())
            points_sha256 = points.hexdigest()
        self.spec = {
            "config_sha256": hashlib.sha256(config_bytes).hexdigest(),
            "columns": self.header,
            "points": len(self.keys),
            "points_sha256": points_sha256,
        }
        self.rows: dict[Key, list[str]] = {}
        self._fd: int | None = None
        self._lock: int | None = None

    @property
    def table(self) -> Path:
        return self.out / self.TABLE

    def check(self) -> None:
        """Refuse, writing nothing, a directory this sweep may not use."""
        spec = self.out / self.SPEC
        if self.out.exists() and not self.out.is_dir():
            raise SweepError(f"-o {self.out}: not a directory")
        if not self.out.exists():
            if not self.out.parent.is_dir():
                raise SweepError(f"-o {self.out}: its directory {self.out.parent} does not "
                                 "exist")
            return
        if not spec.exists():
            if any(self.out.iterdir()):
                raise SweepError(f"-o {self.out}: not empty and holds no sweep ({self.SPEC}); "
                                 "give a new or empty directory")
            return
        try:
            found = json.loads(spec.read_text(encoding="utf-8"))
        except (OSError, ValueError) as err:
            raise SweepError(f"-o {self.out}: cannot read its {self.SPEC} ({err})") from None
        if found != self.spec:
            what = ("another config" if found.get("config_sha256") != self.spec["config_sha256"]
                    else "other points or columns")
            raise SweepError(f"-o {self.out}: holds another sweep ({what}); give a new "
                             "directory to start this one")

    def __enter__(self) -> SweepStore:
        """Make or resume the directory; ``self.rows`` holds the rows already done."""
        self.check()
        self.out.mkdir(exist_ok=True)
        self._lock = os.open(self.out, os.O_RDONLY)
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self._lock)
            raise SweepError(f"-o {self.out}: another sweep is writing it") from None
        try:
            if not (self.out / self.SPEC).exists():
                _replace(self.out / self.SPEC, json.dumps(self.spec, indent=1) + "\n")
            if self.table.exists():
                self._resume()
            else:
                _replace(self.table, _line(self.header))
            self._fd = os.open(self.table, os.O_WRONLY | os.O_APPEND)
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def __exit__(self, kind: type[BaseException] | None, err: BaseException | None,
                 tb: TracebackType | None) -> None:
        for fd in (self._fd, self._lock):
            if fd is not None:
                os.close(fd)
        self._fd = self._lock = None

    def _resume(self) -> None:
        data = self.table.read_bytes()
        if not data.endswith(b"\n"):  # a torn last row: cut it off
            data = data[: data.rfind(b"\n") + 1]
            os.truncate(self.table, len(data))
        rows = list(csv.reader(io.StringIO(data.decode("utf-8"), newline="")))
        if not rows or rows[0] != self.header:
            raise SweepError(f"{self.table}: its header is not this sweep's columns")
        for n, row in enumerate(rows[1:], start=2):
            if len(row) != len(self.header):
                raise SweepError(f"{self.table}, line {n}: not a row of this sweep")
            self.rows[tuple(row[: self.width])] = row

    def add(self, row: Sequence[str]) -> None:
        """Append one finished point's row, whole."""
        assert self._fd is not None, "add() outside the store's with-block"
        data = _line(row).encode("utf-8")
        if os.write(self._fd, data) != len(data):
            raise OSError(f"{self.table}: short write")
        self.rows[tuple(row[: self.width])] = list(row)

    def todo(self) -> Iterator[int]:
        """The indices (into ``keys``) of the points not done yet, as they are reached."""
        return (i for i, k in enumerate(self.keys) if k not in self.rows)

    def finish(self) -> None:
        """Every point is done: the table in the sweep's order, atomically. A row of the
        table that is no point of this sweep (the file edited) is refused."""
        rows = list(self.ordered())
        if len(rows) - 1 != len(self.rows):
            raise SweepError(f"{self.table}: {len(self.rows) - len(rows) + 1} of its rows are "
                             "not points of this sweep")
        _replace(self.table, "".join(_line(r) for r in rows))

    def ordered(self) -> Iterable[list[str]]:
        yield self.header
        yield from (self.rows[k] for k in self.keys if k in self.rows)
