"""The trajectory file: a NumPy ``.npz`` archive anyone can open with ``numpy.load``.

Arrays (K ticks, N robots in id order, M virtual leaders in id order):

====================  ==============  =====================================================
``t``                 (K+1,)          sim time of each sample (s)
``robot_ids``         (N,)            robot ids, the order of every robot axis
``poses``             (K+1, N, 3)     x, y, θ of each robot (config units; θ unwrapped)
``u``, ``omega``      (K, N)          (u, ω) applied over tick k, after the wheel limit
``leader_ids``        (M,)            virtual leader ids
``followers``         (M,)            id of the robot that tracks each leader
``leaders``           (K+1, M, 3)     x, y, θ of each virtual leader
``config_json``       ()              the validated config, as JSON text
====================  ==============  =====================================================
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from .config import Config

__all__ = ["Trajectory"]

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]


@dataclass(frozen=True)
class Trajectory:
    t: F64
    robot_ids: I64
    poses: F64
    u: F64
    omega: F64
    leader_ids: I64
    followers: I64
    leaders: F64
    config: Config

    def save(self, path: str | Path) -> None:
        np.savez_compressed(
            path,
            t=self.t,
            robot_ids=self.robot_ids,
            poses=self.poses,
            u=self.u,
            omega=self.omega,
            leader_ids=self.leader_ids,
            followers=self.followers,
            leaders=self.leaders,
            config_json=np.array(self.config.model_dump_json()),
        )

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        with np.load(path) as z:
            return cls(
                t=z["t"],
                robot_ids=z["robot_ids"],
                poses=z["poses"],
                u=z["u"],
                omega=z["omega"],
                leader_ids=z["leader_ids"],
                followers=z["followers"],
                leaders=z["leaders"],
                config=Config.model_validate_json(str(z["config_json"])),
            )
