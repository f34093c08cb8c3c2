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
from .kinematics import saturate_wheels, wheels_to_unicycle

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
        """Write the file whole or not at all: into a temporary file, then renamed.

        Raises OSError (disk full, unwritable) with no partial file left behind.
        """
        out = Path(path)
        tmp = out.with_name(out.name + ".partial.npz")
        try:
            self._write(tmp)
            tmp.replace(out)
        except OSError:
            tmp.unlink(missing_ok=True)
            raise

    def _write(self, path: Path) -> None:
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
    def of_run(cls, cfg: Config, poses: F64, u: F64, omega: F64, leaders: F64) -> Trajectory:
        """A simulated run of ``cfg``: every tick of dt, robots and leaders in id order."""
        lvs = sorted(cfg.leaders, key=lambda lv: lv.id)
        return cls(
            t=np.arange(len(poses), dtype=np.float64) * cfg.run.dt,
            robot_ids=np.array(cfg.robot_ids),
            poses=poses, u=u, omega=omega,
            leader_ids=np.array([lv.id for lv in lvs], dtype=np.int64),
            followers=np.array([lv.follower for lv in lvs], dtype=np.int64),
            leaders=leaders, config=cfg,
        )

    @classmethod
    def from_samples(
        cls, cfg: Config, t: F64, robot_ids: list[int], poses: F64, w_left: F64, w_right: F64,
        leader_ids: list[int], leaders: F64,
    ) -> Trajectory:
        """A Trajectory from what was heard on the wire (NaN where a sample was not).

        A missing pose keeps the last one before it (the first after it at the start): the
        world holds a robot whose agent is gone where it stopped and stops publishing it.
        (u, ω) are the wheel speeds as the world applies them: saturated, then eq. (2).
        """
        m = cfg.robot
        wl, wr = saturate_wheels(w_left, w_right, m.max_wheel_speed)
        u, omega = wheels_to_unicycle(wl, wr, m.wheel_radius, m.axle_length)
        follower = {lv.id: lv.follower for lv in cfg.leaders}
        return cls(
            t=t, robot_ids=np.array(robot_ids, dtype=np.int64), poses=_ffill(poses), u=u,
            omega=omega, leader_ids=np.array(leader_ids, dtype=np.int64),
            followers=np.array([follower[i] for i in leader_ids], dtype=np.int64),
            leaders=_ffill(leaders), config=cfg,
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


def _ffill(a: F64) -> F64:
    """Fill NaN rows (axis 0) with the last valid row before them, then the first after."""
    out = a.copy()
    for j in range(out.shape[1]):
        col = out[:, j]
        ok = ~np.isnan(col).any(axis=-1)
        if not ok.any():
            continue
        idx = np.where(ok, np.arange(len(col)), 0)
        np.maximum.accumulate(idx, out=idx)
        idx[: int(np.argmax(ok))] = int(np.argmax(ok))
        out[:, j] = col[idx]
    return out
