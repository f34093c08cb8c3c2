"""py-spy recordings of running roles, and what they say (when py-spy is installed).

``py-spy record --nonblocking --gil -f raw`` on several processes at once; each raw file is
summarised as the share of samples per function, inclusive and self. Without py-spy (it is
not a dependency of the project) every recording is reported as an error, and the rest of
the benchmark goes on.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["Profiled", "PySpyProfiler", "PySpySummary", "find_pyspy", "summarize_raw"]


def find_pyspy() -> str | None:
    """py-spy beside this interpreter (the venv), else on PATH."""
    return shutil.which("py-spy", path=str(Path(sys.executable).parent)) or shutil.which("py-spy")


@dataclass
class PySpySummary:
    samples: int
    busy_fraction_of_one_core: float | None
    """Samples (holding the GIL, with ``--gil``) / (seconds x rate)."""
    threads: dict[str, int]
    self_: list[tuple[str, int, float]]
    """(function (file:line), samples, % of samples) where the sample was taken."""
    inclusive: list[tuple[str, int, float]]
    """(function (file), samples, % of samples) on the stack."""
    file: str = ""
    gil_us_per_tick: float | None = None


@dataclass
class Profiled:
    """The recordings of one run, by what was profiled ("world", "agent", "launcher")."""

    mode: str = ""
    rate: int = 0
    seconds: float = 0.0
    roles: dict[str, PySpySummary] = field(default_factory=dict)
    errors: dict[str, str] = field(default_factory=dict)

    def per_tick(self, ticks_per_s: float | None) -> None:
        """Fill in the GIL time per tick, given the run's tick rate while profiled."""
        for s in self.roles.values():
            if s.busy_fraction_of_one_core is not None and ticks_per_s:
                s.gil_us_per_tick = 1e6 * s.busy_fraction_of_one_core / ticks_per_s


def _short(frame: str) -> str:
    """ "func (path/to/file.py:123)" -> "func (file.py:123)" (relative to the venv/repo)."""
    m = re.match(r"(.*) \((.*?)(?::(\d+))?\)$", frame)
    if not m:
        return frame
    fn, path, line = m.groups()
    path = re.sub(r".*/site-packages/", "", path)
    path = re.sub(r".*/work/main/", "", path)
    path = re.sub(r".*/lib/python3\.\d+/", "", path)
    return f"{fn} ({path}{':' + line if line else ''})"


def summarize_raw(path: Path, seconds: float, rate: int, top: int = 14) -> PySpySummary:
    selfc: Counter[str] = Counter()
    incl: Counter[str] = Counter()
    threads: Counter[str] = Counter()
    total = 0
    for line in path.read_text().splitlines():
        stack, _, count = line.rpartition(" ")
        if not stack or not count.isdigit():
            continue
        c = int(count)
        frames = stack.split(";")
        total += c
        threads[frames[0]] += c
        seen = set()
        for f in frames[1:]:  # inclusive: function + file, without the line number
            key = re.sub(r":\d+\)$", ")", _short(f))
            if key not in seen:
                incl[key] += c
                seen.add(key)
        selfc[_short(frames[-1])] += c
    possible = seconds * rate

    def share(v: int) -> float:
        return round(100 * v / total, 1) if total else 0.0

    return PySpySummary(
        samples=total, busy_fraction_of_one_core=total / possible if possible else None,
        threads=dict(threads.most_common(6)),
        self_=[(k, v, share(v)) for k, v in selfc.most_common(top)],
        inclusive=[(k, v, share(v)) for k, v in incl.most_common(top + 10)],
        file=str(path))


def _start(pyspy: str, pid: int, seconds: float, dest: Path, rate: int,
           gil: bool) -> subprocess.Popen[bytes]:
    cmd = [pyspy, "record", "-p", str(pid), "-d", str(int(seconds)), "-r", str(rate),
           "--nonblocking", "-f", "raw", "-o", str(dest)]
    if gil:
        cmd.append("--gil")
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


@dataclass(frozen=True)
class PySpyProfiler:
    """py-spy on the world, the lowest-id agent and the launcher of a run, all at once."""

    seconds: float
    outdir: Path
    tag: str
    rate: int = 250
    gil: bool = True

    def __call__(self, roles: dict[int, str], others: dict[int, str]) -> Profiled:
        out = Profiled(mode="--gil" if self.gil else "all threads", rate=self.rate,
                       seconds=self.seconds)
        pyspy = find_pyspy()
        if pyspy is None:
            out.errors["py-spy"] = "py-spy not installed (pip install py-spy into the venv)"
            return out
        world = next((p for p, r in roles.items() if r == "world"), None)
        agent = next((p for p, r in sorted(roles.items()) if r == "agent"), None)
        launcher = next((p for p, r in others.items() if r.startswith("launcher")), None)
        running = []
        for name, pid in (("world", world), ("agent", agent), ("launcher", launcher)):
            if pid:
                dest = self.outdir / f"pyspy_{self.tag}_{name}.txt"
                running.append((name, dest, _start(pyspy, pid, self.seconds, dest, self.rate,
                                                   self.gil)))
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
