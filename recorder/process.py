"""The recorder process: a role that writes the run's whole key space to one file.

Its Link's callbacks only enqueue (the Zenoh docs forbid blocking in them); the main thread
is the writer loop, which decodes, derives and writes. Readiness: the liveliness token
``alive/recorder/<id>`` is declared only after the data and liveliness subscribers, so
whoever sees the token knows the recorder hears everything published from then on. SIGINT
and SIGTERM only set the role's stop flag: the loop then undeclares the subscribers, drains
the queue, derives what is pending and finishes the file (summary and footer). Chunks are
flushed every FLUSH_INTERVAL, so even SIGKILL leaves a file that ``swarm log recover`` can
finish.
"""

from __future__ import annotations

import argparse
import queue
import sys
import time
from collections.abc import Sequence
from contextlib import ExitStack
from pathlib import Path

from bus.args import role_main
from bus.role import Role
from swarm.config import Config
from swarm.trajectory import NoStates

from .logfile import LogError, LogWriter
from .recording import (
    FLUSH_INTERVAL,
    Liveliness,
    Received,
    Recording,
    Sample,
    decode_sample,
)

__all__ = ["main", "record"]

_QUIET = 0.2
_GRACE = 2.0


def _error(line: str) -> int:
    print(f"error: {line}", file=sys.stderr, flush=True)
    return 1


def _decoded(item: Received | Liveliness) -> Sample | Liveliness:
    """Decoding is the writer loop's work: the Zenoh callback only stores, holding the GIL
    (and Zenoh's thread) as briefly as it can."""
    return item if isinstance(item, Liveliness) else decode_sample(*item)


def _drain(inbox: queue.SimpleQueue[Received | Liveliness], rec: Recording) -> None:
    """After a stop signal, keep writing until the run has been quiet for _QUIET seconds
    (at most _GRACE): the roles are being stopped at the same moment, and what they sent
    last is still on its way."""
    until = time.monotonic() + _GRACE
    while time.monotonic() < until:
        try:
            rec.add(_decoded(inbox.get(timeout=_QUIET)))
        except queue.Empty:
            return


def _open_log(cfg: Config, args: argparse.Namespace, stack: ExitStack) -> str | None:
    """Before any session: the config text and the log file (its header written), so a bad
    output path is reported before the run. If the role then cannot start, the file goes."""
    try:
        config_text = Path(args.config).read_bytes()
    except OSError as err:
        return f"{args.config}: cannot read ({err.strerror})"
    try:
        writer = LogWriter(args.output)
    except LogError as err:
        return str(err)
    try:
        args.recording = Recording(writer, cfg, run_id=args.run_id, config_text=config_text,
                                   config_path=str(args.config), endpoint=args.connect,
                                   keep_trajectory=args.trajectory is not None)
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


def record(role: Role, args: argparse.Namespace) -> int:
    """Record until the world's final clock or SIGINT/SIGTERM; 0 once the file is finished,
    1 on any error."""
    keys, link = role.keys, role.link
    rec: Recording = args.recording
    writer = rec.writer
    inbox: queue.SimpleQueue[Received | Liveliness] = queue.SimpleQueue()

    def on_bytes(key: str, payload: bytes) -> None:
        inbox.put((keys.topic(key), payload, time.time_ns()))

    def on_token(key: str, alive: bool) -> None:
        inbox.put(Liveliness(keys.topic(key), alive, time.time_ns()))

    data_sub = link.subscribe(keys.everything, on_bytes)
    live_sub = link.watch_tokens(keys.alive_all(), on_token)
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
                continue
            ended = rec.add(_decoded(item))
            rec.maybe_flush()
            if ended:
                stopped_by = "end of run"
                break
        else:
            stopped_by = role.stopped_by or stopped_by
            _drain(inbox, rec)
        data_sub.undeclare()
        live_sub.undeclare()
        while True:
            try:
                rec.add(_decoded(inbox.get_nowait()))
            except queue.Empty:
                break
        rec.finish(stopped_by)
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
        rec.trajectory.build(rec.cfg).save(path)
    except NoStates:
        return _error(f"{rec.writer.path}: no robot/<i>/state messages: no trajectory")
    except OSError as err:
        return _error(f"{path}: cannot write ({err.strerror})")
    print(f"recorder: its trajectory in {path}", flush=True)
    return 0


def _add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", required=True, metavar="PATH.mcap")
    p.add_argument("--trajectory", type=Path, metavar="PATH.npz",
                   help="also save the recorded run's trajectory here, once the log is finished")


def main(argv: Sequence[str] | None = None) -> int:
    return role_main("recorder", record, argv, add_arguments=_add_arguments, prepare=_open_log,
                     description="record a run's whole key space into one MCAP file")
