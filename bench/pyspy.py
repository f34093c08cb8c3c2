"""py-spy recordings of running roles, and what they say (when py-spy is installed).

``py-spy record --nonblocking --gil -f raw`` on several processes at once; each raw file is
summarised as the share of samples per function, inclusive and self. Without py-spy (not a
dependency of the project) every recording is reported as an error, and the rest of the
benchmark goes on.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from .results import Profiled, PySpySummary

_REPO = re.escape(str(Path(__file__).resolve().parent.parent)) + "/"
"""The checkout's own path, as a frame's file names it."""


def per_tick(p: Profiled, ticks_per_s: float | None) -> None:
    """Fill in the GIL time per tick, given the run's tick rate while profiled."""
    for s in p.roles.values():
        if s.busy_fraction_of_one_core is not None and ticks_per_s:
            s.gil_us_per_tick = 1e6 * s.busy_fraction_of_one_core / ticks_per_s


def _short(frame: str) -> str:
    """ "func (path/to/file.py:123)" -> "func (file.py:123)" (relative to the venv/repo)."""
    if not (m := re.match(r"(.*) \((.*?)(?::(\d+))?\)$", frame)):
        return frame
    fn, path, line = m.groups()
    for prefix in (r".*/site-packages/", _REPO, r".*/lib/python3\.\d+/"):
        path = re.sub(prefix, "", path)
    return f"{fn} ({path}{':' + line if line else ''})"


def summarize_raw(path: Path, seconds: float, rate: int, top: int = 14) -> PySpySummary:
    """A py-spy raw profile as the functions that held the most samples (self and inclusive) and
    the busy fraction of one core."""
    selfc, incl, threads = Counter[str](), Counter[str](), Counter[str]()
    for line in path.read_text().splitlines():
        stack, _, count = line.rpartition(" ")
        if not stack or not count.isdigit():
            continue
        frames = stack.split(";")
        threads[frames[0]] += int(count)
        # inclusive: function and file, without the line number, once per stack
        for key in dict.fromkeys(re.sub(r":\d+\)$", ")", _short(f)) for f in frames[1:]):
            incl[key] += int(count)
        selfc[_short(frames[-1])] += int(count)
    total = sum(threads.values())

    def shares(c: Counter[str], n: int) -> list[tuple[str, int, float]]:
        return [(k, v, round(100 * v / total, 1) if total else 0.0) for k, v in c.most_common(n)]

    return PySpySummary(samples=total, busy_fraction_of_one_core=total / (seconds * rate)
                        if seconds * rate else None, threads=dict(threads.most_common(6)),
                        self_=shares(selfc, top), inclusive=shares(incl, top + 10),
                        file=str(path))


@dataclass(frozen=True)
class PySpyProfiler:
    """py-spy on the world, the lowest-id agent and the launcher of a run, all at once."""

    seconds: float
    outdir: Path
    tag: str
    rate: int = 250

    def __call__(self, roles: dict[int, str], others: dict[int, str]) -> Profiled:
        out = Profiled(mode="--gil", rate=self.rate, seconds=self.seconds)
        pyspy = shutil.which("py-spy", path=str(Path(sys.executable).parent)) or \
            shutil.which("py-spy")
        if pyspy is None:
            out.errors["py-spy"] = "py-spy not installed (pip install py-spy into the venv)"
            return out
        pids = {"world": next((p for p, r in roles.items() if r == "world"), None),
                "agent": next((p for p, r in sorted(roles.items()) if r == "agent"), None),
                "launcher": next((p for p, r in others.items() if r.startswith("launcher")),
                                 None)}
        running = []
        for name, pid in ((k, v) for k, v in pids.items() if v):
            dest = self.outdir / f"pyspy_{self.tag}_{name}.txt"
            running.append((name, dest, subprocess.Popen(
                [pyspy, "record", "-p", str(pid), "-d", str(int(self.seconds)), "-r",
                 str(self.rate), "--nonblocking", "-f", "raw", "-o", str(dest), "--gil"],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE)))
        for name, dest, proc in running:
            try:
                _, err = proc.communicate(timeout=self.seconds + 30)
            except subprocess.TimeoutExpired:
                proc.kill()
                _, err = proc.communicate()
            if dest.exists():
                out.roles[name] = summarize_raw(dest, self.seconds, self.rate)
            else:
                out.errors[name] = err.decode(errors="replace")[-400:]
        return out
