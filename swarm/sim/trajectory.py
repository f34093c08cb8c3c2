"""The trajectory file: a NumPy ``.npz`` archive anyone can open with ``numpy.load``.

Arrays (K ticks, N robots in id order, M virtual leaders in id order):

====================  ==============  =====================================================
``t``                 (K+1,)          sim time of each sample (s)
``robot_ids``         (N,)            robot ids, the order of every robot axis
``poses``             (K+1, N, 3)     x, y, θ of each robot (config units; θ in rad,
                                      unwrapped, 0 along +y: heading [−sin θ, cos θ])
``u``, ``omega``      (K, N)          (u, ω) applied over tick k, after the wheel limit
``leader_ids``        (M,)            virtual leader ids
``followers``         (M,)            id of the robot that tracks each leader
``leaders``           (K+1, M, 3)     x, y, θ of each virtual leader (θ as ``poses``)
``config_json``       ()              the validated config, as JSON text
``overrides``         (S,)            the ``--set PATH=VALUE`` overrides applied to the
                                      config file, as given (``config_json`` has them)
``theta``             ()              θ's convention, in words (:data:`THETA_CONVENTION`)
``sensed``            (K+1, N, 3)     with ``[realism]`` sensing only: the pose each robot
                                      was told (``poses`` is then the true one)
``safety``            (K, N) int8     with ``[safety]`` only: the filter's verdict on each
                                      command (0 passed, 1 intervened, 2 stopped: the
                                      ``swarm.law.safety`` constants; -1: none heard)
====================  ==============  =====================================================
"""

from __future__ import annotations

import zipfile
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from swarm.config.model import Config
from swarm.law.params import Body
from swarm.law.physics import applied_over
from swarm.law.safety import INTERVENED, PASSED, STOPPED
from swarm.wire.messages import LeaderRef, Message, RobotState, TruePose, WheelCommand

__all__ = ["NO_COMMAND", "THETA_CONVENTION", "NoStates", "NotATrajectory", "Trajectory",
           "TrajectoryBuilder", "trajectory_bytes", "verdict_of"]

THETA_CONVENTION = ("theta: radians, unwrapped; theta = 0 points along +y and the heading is "
                    "R(theta) = [-sin theta, cos theta] (the paper's eq. (1)), counter-clockwise "
                    "positive")
"""θ's convention, carried in every ``.npz`` (``theta``) so the file says it itself."""


class NotATrajectory(ValueError):
    """A file that is not a trajectory ``.npz`` (:meth:`Trajectory.load`); one line."""


F64 = NDArray[np.float64]
I64 = NDArray[np.int64]
I8 = NDArray[np.int8]

NO_COMMAND = -1
"""``Trajectory.safety`` where no command was heard."""


def verdict_of(cmd: WheelCommand) -> int:
    """The safety filter's verdict a command records (:mod:`swarm.law.safety`)."""
    return STOPPED if cmd.stopped else INTERVENED if cmd.intervened else PASSED


def trajectory_bytes(cfg: Config) -> int:
    """What a run's arrays take (in memory and in the file, uncompressed), in bytes: 8 per
    number of the table above, the config's text aside."""
    k, n, m = cfg.steps, len(cfg.robots), len(cfg.leaders)
    verdicts = k * n if cfg.safety is not None else 0
    return 8 * ((k + 1) * (1 + 3 * n + 3 * m) + 2 * k * n + n + 2 * m) + verdicts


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
    sensed: F64 | None = None
    safety: I8 | None = None
    overrides: tuple[str, ...] = ()
    """The ``--set PATH=VALUE`` overrides the config was loaded with (``config`` has them)."""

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
        """Uncompressed: simulated doubles barely compress (1000 robots, 20 s: 74 MB against
        80), and deflating them took 3.5 s against 0.07."""
        arrays: dict[str, Any] = {
            "t": self.t, "robot_ids": self.robot_ids, "poses": self.poses, "u": self.u,
            "omega": self.omega, "leader_ids": self.leader_ids, "followers": self.followers,
            "leaders": self.leaders, "config_json": np.array(self.config.model_dump_json()),
            "overrides": np.array(self.overrides, dtype=str), "theta": np.array(THETA_CONVENTION)}
        if self.sensed is not None:
            arrays["sensed"] = self.sensed
        if self.safety is not None:
            arrays["safety"] = self.safety
        np.savez(path, **arrays)

    @classmethod
    def of_run(cls, cfg: Config, poses: F64, u: F64, omega: F64, leaders: F64,
               sensed: F64 | None = None, safety: I8 | None = None) -> Trajectory:
        """A simulated run of ``cfg``: every tick of dt, robots and leaders in id order
        (``safety``, the filter's verdicts, kept only with ``[safety]``)."""
        lvs = sorted(cfg.leaders, key=lambda lv: lv.id)
        return cls(
            t=np.arange(len(poses), dtype=np.float64) * cfg.run.dt,
            robot_ids=np.array(cfg.robot_ids),
            poses=poses, u=u, omega=omega,
            leader_ids=np.array([lv.id for lv in lvs], dtype=np.int64),
            followers=np.array([lv.follower for lv in lvs], dtype=np.int64),
            leaders=leaders, config=cfg, sensed=sensed if cfg.realism.senses else None,
            safety=safety if cfg.safety is not None else None,
        )

    @classmethod
    def from_samples(
        cls, cfg: Config, t: F64, robot_ids: list[int], poses: F64, w_left: F64, w_right: F64,
        leader_ids: list[int], leaders: F64, truth: tuple[F64, F64, F64] | None = None,
        safety: I8 | None = None,
    ) -> Trajectory:
        """A Trajectory from what was heard on the wire (NaN where a sample was not).

        A missing pose keeps the last one before it (the first after it at the start): the
        world holds a robot whose agent is gone where it stopped and stops publishing it.
        (u, ω) are the wheel speeds as the world applies them: saturated, then eq. (2) —
        or, with ``truth`` (the true poses and the applied u, ω the world logged with
        ``[realism]``), those; ``poses`` are then the readings (``sensed``).
        """
        if truth is None:
            u, omega = applied_over(w_left, w_right, Body.of(cfg))
            true_poses, sensed = poses, None
        else:
            true_poses, u, omega = truth
            sensed = _ffill(poses) if cfg.realism.senses else None
        follower = {lv.id: lv.follower for lv in cfg.leaders}
        return cls(
            t=t, robot_ids=np.array(robot_ids, dtype=np.int64), poses=_ffill(true_poses), u=u,
            omega=omega, leader_ids=np.array(leader_ids, dtype=np.int64),
            followers=np.array([follower[i] for i in leader_ids], dtype=np.int64),
            leaders=_ffill(leaders), config=cfg, sensed=sensed,
            safety=safety if cfg.safety is not None else None,
        )

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read a file :meth:`save` wrote. Raises OSError if it cannot be read, and
        NotATrajectory (one line) for anything but a trajectory."""
        try:
            z = np.load(path, allow_pickle=False)
        except (ValueError, EOFError, zipfile.BadZipFile) as err:
            raise NotATrajectory(f"{path}: not a trajectory .npz ({err})") from None
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise NotATrajectory(f"{path}: a single numpy array, not a trajectory .npz")
        with z:
            missing = [k for k in _ARRAYS if k not in z.files]
            if missing:
                raise NotATrajectory(f"{path}: not a trajectory .npz (no {', '.join(missing)})")
            try:
                traj = cls(
                    t=z["t"], robot_ids=z["robot_ids"], poses=z["poses"], u=z["u"],
                    omega=z["omega"], leader_ids=z["leader_ids"], followers=z["followers"],
                    leaders=z["leaders"], config=Config.model_validate_json(str(z["config_json"])),
                    sensed=z["sensed"] if "sensed" in z.files else None,
                    safety=z["safety"] if "safety" in z.files else None,
                    overrides=tuple(str(o) for o in z["overrides"]) if "overrides" in z.files
                    else ())
            except (ValueError, zipfile.BadZipFile) as err:  # pydantic's errors among them
                first = str(err).splitlines()[0]
                raise NotATrajectory(f"{path}: not a trajectory .npz ({first})") from None
        k, n = len(traj.t), len(traj.robot_ids)
        if traj.poses.shape != (k, n, 3) or traj.leaders.shape[::2] != (k, 3):
            raise NotATrajectory(f"{path}: not a trajectory .npz (poses {traj.poses.shape} "
                                 f"for {k} samples of {n} robots)")
        return traj


_ARRAYS = ("t", "robot_ids", "poses", "u", "omega", "leader_ids", "followers", "leaders",
           "config_json")
"""The arrays every trajectory .npz has."""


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


class NoStates(ValueError):
    """A trajectory with no robot state at all."""


class TrajectoryBuilder:
    """What a Trajectory is assembled from, kept compact as the messages come: per tick, each
    robot's state, command and each leader's reference (the latest of each). The recorder
    fills one as it records, so the run's trajectory needs no reading back of its log."""

    def __init__(self) -> None:
        self.states: dict[int, dict[int, tuple[float, float, float, float]]] = defaultdict(dict)
        """tick -> robot -> (t, x, y, θ)."""
        self.cmds: dict[int, dict[int, tuple[float, float, int]]] = defaultdict(dict)
        """tick -> robot -> (ω_e, ω_d, the safety filter's verdict)."""
        self.refs: dict[int, dict[int, tuple[float, float, float]]] = defaultdict(dict)
        self.truth: dict[int, dict[int, tuple[float, float, float, float, float]]] = (
            defaultdict(dict))
        """tick -> robot -> (x, y, θ, u, ω), the true pose and the (u, ω) that led to it."""

    def add(self, msg: Message) -> None:
        if isinstance(msg, RobotState):
            self.states[msg.tick][msg.id] = (msg.t, msg.x, msg.y, msg.theta)
        elif isinstance(msg, WheelCommand):
            self.cmds[msg.tick][msg.id] = (msg.w_left, msg.w_right, verdict_of(msg))
        elif isinstance(msg, LeaderRef):
            self.refs[msg.tick][msg.id] = (msg.x, msg.y, msg.theta)
        elif isinstance(msg, TruePose):
            self.truth[msg.tick][msg.id] = (msg.x, msg.y, msg.theta, msg.u, msg.omega)

    def build(self, cfg: Config, overrides: Sequence[str] = ()) -> Trajectory:
        """Samples are the ticks with a state of some robot (a last tick with fewer states
        than the one before was cut short, and is dropped); a robot or leader missing at some
        tick keeps its last pose (the world stops publishing a robot it has lost).
        ``overrides``: the ``--set`` texts ``cfg`` was loaded with, for the record."""
        states = self.states
        robot_ids = sorted({i for tk in states.values() for i in tk})
        if not robot_ids:
            raise NoStates("no robot states")
        ks = sorted(k for k, tk in states.items() if tk)
        if len(ks) > 1 and len(states[ks[-1]]) < len(states[ks[-2]]):
            ks.pop()  # the last tick was cut short (the writer stopped mid-tick)
        lvs = sorted((lv for lv in cfg.leaders if any(lv.id in self.refs.get(k, ()) for k in ks)),
                     key=lambda lv: lv.id)
        n, m, kk = len(robot_ids), len(lvs), len(ks)
        poses = np.full((kk, n, 3), np.nan)
        leaders = np.full((kk, m, 3), np.nan)
        wl = np.full((max(kk - 1, 0), n), np.nan)
        wr = np.full_like(wl, np.nan)
        verdicts = np.full(wl.shape, NO_COMMAND, dtype=np.int8)
        t = np.empty(kk)
        truth = self._truth(ks, robot_ids) if self.truth else None
        for row, k in enumerate(ks):
            tk, cmds, refs = states[k], self.cmds.get(k, {}), self.refs.get(k, {})
            t[row] = next(iter(tk.values()))[0]
            for col, i in enumerate(robot_ids):
                s = tk.get(i)
                if s is not None:
                    poses[row, col] = s[1:]
                c = cmds.get(i)
                if c is not None and row < kk - 1:
                    wl[row, col], wr[row, col], verdicts[row, col] = c
            for col, lv in enumerate(lvs):
                r = refs.get(lv.id)
                if r is not None:
                    leaders[row, col] = r
        traj = Trajectory.from_samples(cfg, t, robot_ids, poses, wl, wr,
                                       [lv.id for lv in lvs], leaders.reshape(kk, m, 3), truth,
                                       verdicts)
        return replace(traj, overrides=tuple(overrides))

    def _truth(self, ks: list[int], robot_ids: list[int]) -> tuple[F64, F64, F64]:
        """The true poses at ticks ``ks`` and the (u, ω) applied from each to the next."""
        true = np.full((len(ks), len(robot_ids), 5), np.nan)
        for row, k in enumerate(ks):
            tk = self.truth.get(k, {})
            for col, i in enumerate(robot_ids):
                if (s := tk.get(i)) is not None:
                    true[row, col] = s
        # A sample's (u, ω) led to it: the tick before's, as u[k] is tick k's.
        return true[..., :3], true[1:, :, 3], true[1:, :, 4]
