"""Zenoh key expressions of a run, all under ``swarm/<run_id>/`` (DESIGN.md, Keys)."""

from __future__ import annotations

import math
import secrets

__all__ = ["Keys", "cell_of", "cell_size", "new_run_id"]


def new_run_id() -> str:
    return secrets.token_hex(4)


def cell_of(x: float, y: float, size: float) -> tuple[int, int]:
    """The spatial cell (cx, cy) = floor((x, y) / s) a pose is published under."""
    return math.floor(x / size), math.floor(y / size)


class Keys:
    """Key builders for one run id."""

    def __init__(self, run_id: str) -> None:
        self.run_id = run_id
        self.root = f"swarm/{run_id}"

    @property
    def everything(self) -> str:
        return f"{self.root}/**"

    def state(self, i: int | str) -> str:
        return f"{self.root}/robot/{i}/state"

    def cmd(self, i: int | str) -> str:
        return f"{self.root}/robot/{i}/cmd"

    def pose(self, cell: tuple[int, int], i: int | str) -> str:
        return f"{self.root}/pose/{cell[0]}/{cell[1]}/{i}"

    def pose_cell(self, cell: tuple[int, int]) -> str:
        """Every robot's pose in one cell: what an agent subscribes to, cell by cell."""
        return self.pose(cell, "*")

    @property
    def all_poses(self) -> str:
        return f"{self.root}/pose/*/*/*"

    def ref(self, leader: int | str) -> str:
        return f"{self.root}/leader/{leader}/ref"

    @property
    def clock(self) -> str:
        return f"{self.root}/world/clock"

    def status(self, i: int | str) -> str:
        return f"{self.root}/status/agent/{i}"

    def event(self, role: str, i: int | str) -> str:
        return f"{self.root}/event/{role}/{i}"

    def alive(self, role: str, i: int | str) -> str:
        return f"{self.root}/alive/{role}/{i}"

    def alive_all(self, role: str = "*") -> str:
        return f"{self.root}/alive/{role}/*"

    @staticmethod
    def last_chunk_int(key: str) -> int:
        return int(str(key).rsplit("/", 1)[1])

    @staticmethod
    def id_after(key: str, marker: str) -> int:
        """The integer chunk following ``marker`` in ``key`` (e.g. 'robot' -> i)."""
        parts = str(key).split("/")
        return int(parts[parts.index(marker) + 1])


def cell_size(R_s: float, v_max: float, dt: float) -> float:
    """Cell edge s: R_s plus a margin of 4 v_max dt (the lockstep argument in agents.cells)."""
    return R_s + 4 * v_max * dt

