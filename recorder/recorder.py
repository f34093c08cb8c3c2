"""The recorder process: a role that writes the run's whole key space to one file.

It hears the run through its Role's raw subscription: every payload passes the same checks
as in every other role (:meth:`bus.role.Role.admit`: decoded, its id the key's and the run's,
its tick within the run) and the same fault gates, and arrives with its bytes; a refused one
is kept on ``/diagnostics/malformed`` with why, counted by key and reason, and reported on
stderr at most once a second (:meth:`bus.role.Role.log_refusals`). The callbacks only
enqueue (the Zenoh docs forbid blocking in them); the main thread is the writer loop, which
derives and writes. Readiness: the liveliness token
``alive/recorder/<id>`` is declared only after the data and liveliness subscribers, so
whoever sees the token knows the recorder hears everything published from then on. SIGINT
and SIGTERM only set the role's stop flag: the loop then undeclares the subscribers, drains
the queue, derives what is pending and finishes the file (summary and footer). Chunks are
flushed every FLUSH_INTERVAL, so even SIGKILL leaves a file that ``swarm log recover`` can
finish.

With ROS 2 robots (``[plant] kind = "ros2"``) it also listens on the robots' router, a
second session as the world's plant holds (:class:`bus.ros2.node.Ros2Node`, read only: nothing
of the run is declared there): every message on each robot's pose and command topic is kept
as its CDR bytes on the channel named by the topic (:class:`runlog.recording.RosSample`).
"""

from __future__ import annotations

import argparse
import queue
import sys
import time
from collections.abc import Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import TYPE_CHECKING

from bus.args import role_main
from bus.role import Role
from bus.session import SessionError
from runlog.logfile import LogError, LogWriter
from runlog.recording import FLUSH_INTERVAL, Liveliness, Recording, RosSample, Sample
from swarm.config.model import Config
from swarm.config.ros2 import PlantKind
from swarm.sim.trajectory import NoStates
from swarm.wire.messages import Message

if TYPE_CHECKING:
    from bus.ros2.node import Ros2Node

__all__ = ["main", "record"]

Inbox = queue.SimpleQueue[Sample | Liveliness | RosSample]
"""What the callbacks hand the writer loop."""

_QUIET = 0.2
_GRACE = 2.0


def _error(line: str) -> int:
    print(f"error: {line}", file=sys.stderr, flush=True)
    return 1


def _drain(inbox: Inbox, rec: Recording) -> None:
    """After a stop signal, keep writing until the run has been quiet for _QUIET seconds
    (at most _GRACE): the roles are being stopped at the same moment, and what they sent
    last is still on its way."""
    until = time.monotonic() + _GRACE
    while time.monotonic() < until:
        try:
            rec.add(inbox.get(timeout=_QUIET))
        except queue.Empty:
            return


def _await_last_commands(inbox: Inbox, rec: Recording, limit: float) -> None:
    """After the final clock (lockstep), keep writing until the last tick's command of every
    live robot is in the log (:attr:`Recording.last_commands_missing`), at most ``limit`` s
    (a command the world missed its deadline for never comes)."""
    until = time.monotonic() + limit
    while rec.last_commands_missing and (left := until - time.monotonic()) > 0:
        try:
            rec.add(inbox.get(timeout=left))
        except queue.Empty:
            return


def _open_log(cfg: Config, args: argparse.Namespace, stack: ExitStack) -> str | None:
    """Before any session: the log file (its header written, with the config's bytes as the
    role checked and read them), so a bad output path is reported before the run. If the role
    then cannot start, the file goes."""
    config_text: bytes = args.config_bytes
    try:
        writer = LogWriter(args.output)
    except LogError as err:
        return str(err)
    try:
        args.recording = Recording(writer, cfg, run_id=args.run_id, config_text=config_text,
                                   config_path=str(args.config), endpoint=args.connect,
                                   keep_trajectory=args.trajectory is not None,
                                   overrides=[o.text for o in args.set])
    except LogError as err:
        writer.close()
        return str(err)
    stack.callback(_discard_unrecorded, writer)
    return None


def _discard_unrecorded(writer: LogWriter) -> None:
    """Nothing was recorded (Zenoh unreachable): leave no empty log behind."""
    if writer.messages == 0 and not writer.finished:
        writer.close()
        if writer.path.is_file():  # never a device such as /dev/null
            writer.path.unlink()


def _listen_to_robots(cfg: Config, inbox: Inbox) -> Ros2Node | None:
    """With ROS 2 robots: a session on their router hearing each robot's pose topic and
    command topic (what the robots said, what they were told), every message as its bytes.
    Raises :class:`SessionError` when the router cannot be reached."""
    real = cfg.robot_ids_on(PlantKind.ROS2)  # a mixed run's virtual robots have no topics
    if not real:
        return None
    from bus.ros2.messages import TYPESTORE  # rosbags' typestore: only a ROS 2 run loads it
    from bus.ros2.node import Ros2Node
    from bus.ros2.preflight import sendable

    r = cfg.ros2
    node = Ros2Node.open(r.connect, r.domain_id, f"{r.node}_recorder", settings=r.zenoh)
    for i in real:
        # With cmd_type "auto" the world chooses per robot: both types are listened to, and
        # only the one it sends carries anything.
        for topic, ros_type in ((r.pose_topic_of(i), r.pose.ros_type),
                                *((r.cmd_topic_of(i), t) for t in sendable(r))):
            definition = TYPESTORE.generate_msgdef(ros_type, ros_version=2)[0].encode()

            def on_raw(data: bytes, stamp: int | None, topic: str = topic,
                       ros_type: str = ros_type, definition: bytes = definition) -> None:
                inbox.put(RosSample(topic, ros_type, definition, data, time.time_ns(), stamp))

            node.listen(topic, ros_type, on_raw)
    return node


def record(role: Role, args: argparse.Namespace) -> int:
    """Record until the world's final clock or SIGINT/SIGTERM; 0 once the file is finished,
    1 on any error."""
    keys = role.keys
    rec: Recording = args.recording
    writer = rec.writer
    inbox: Inbox = queue.SimpleQueue()

    def on_raw(topic: str, payload: bytes, msg: Message | None, refused: str | None,
               stamp: int | None) -> None:
        inbox.put(Sample(topic, payload, time.time_ns(), msg, refused, stamp))

    def on_token(topic: str, alive: bool) -> None:
        inbox.put(Liveliness(topic, alive, time.time_ns()))

    data_sub = role.subscribe_raw(keys.everything, on_raw)
    live_sub = role.watch_tokens(on_token)
    try:
        robots = _listen_to_robots(role.cfg, inbox)
    except SessionError as err:
        return _error(f"the robots' ROS 2 router: {err}")
    role.announce()
    print(f"recorder: recording {keys.everything} to {writer.path} "
          f"({role.cfg.run.mode.value}; log time = {'sim' if rec.lockstep else 'wall'} time)",
          flush=True)
    stopped_by = "stop"
    try:
        while not role.stopping.is_set():
            try:
                item = inbox.get(timeout=FLUSH_INTERVAL / 2)
            except queue.Empty:
                rec.maybe_flush()
                role.log_refusals()
                continue
            ended = rec.add(item)
            rec.maybe_flush()
            role.log_refusals()
            if ended:
                stopped_by = "end of run"
                _await_last_commands(inbox, rec, role.cfg.lockstep.deadline)
                break
        else:
            stopped_by = role.stopped_by or stopped_by
            _drain(inbox, rec)
        data_sub.undeclare()
        live_sub.undeclare()
        if robots is not None:
            robots.close()
        while True:
            try:
                rec.add(inbox.get_nowait())
            except queue.Empty:
                break
        role.log_refusals(force=True)
        rec.finish(stopped_by, refused={f"{topic} ({why.value})": n
                                        for (topic, why), n in role.refusals.items()})
    except LogError as err:
        writer.close()
        return _error(str(err))
    print(f"recorder: wrote {writer.messages} messages to {writer.path} "
          f"({rec.counts['malformed']} malformed)", flush=True)
    return _save_trajectory(rec, args.trajectory)


def _save_trajectory(rec: Recording, path: Path | None) -> int:
    """What the finished log's states, commands and references describe (as `swarm log info`
    reads them back), saved whole or not at all."""
    if path is None or rec.trajectory is None:
        return 0
    try:
        rec.trajectory.build(rec.cfg, rec.overrides).save(path)
    except NoStates:
        return _error(f"{rec.writer.path}: no robot/<i>/state messages: no trajectory")
    except OSError as err:
        return _error(f"{path}: cannot write ({err.strerror})")
    print(f"recorder: its trajectory in {path}", flush=True)
    return 0


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", required=True, metavar="PATH.mcap",
                   help="the MCAP log to write (its directory must exist; not an input)")
    p.add_argument("--trajectory", type=Path, metavar="PATH.npz",
                   help="also save the recorded run's trajectory here, once the log is finished")


def main(argv: Sequence[str] | None = None) -> int:
    return role_main("recorder", record, argv, add_arguments=_add_arguments, prepare=_open_log,
                     description="record a run's whole key space into one MCAP file")
