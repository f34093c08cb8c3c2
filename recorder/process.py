"""The recorder process: a Zenoh client that writes the run's whole key space to one file.

Zenoh callbacks only decode and enqueue (the Zenoh docs forbid blocking in them); the main
thread is the writer loop. Readiness: the liveliness token ``alive/recorder/0`` is declared
only after the data and liveliness subscribers, so whoever sees the token knows the recorder
hears everything published from then on. SIGINT and SIGTERM only set a flag: the loop then
undeclares the subscribers, drains the queue, derives what is pending and finishes the file
(summary and footer). Chunks are flushed every FLUSH_INTERVAL, so even SIGKILL leaves a file
that ``swarm log recover`` can finish.
"""

from __future__ import annotations

import queue
import signal
import sys
import threading
import time
from pathlib import Path
from types import FrameType

import zenoh

from bus.session import SessionError, open_session, zenoh_config
from swarm.config import Config
from swarm.keys import Keys
from swarm.messages import WorldClock

from .logfile import LogError, LogWriter
from .recording import FLUSH_INTERVAL, Liveliness, Recording, Sample, decode_sample

__all__ = ["record"]

_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
_QUIET = 0.2
_GRACE = 2.0


def _error(line: str) -> int:
    print(f"error: {line}", file=sys.stderr, flush=True)
    return 1


def _is_end_of_run(item: Sample | Liveliness) -> bool:
    """The world's final clock: it publishes nothing after it, so the log is complete."""
    return (isinstance(item, Sample) and isinstance(item.message, WorldClock)
            and item.message.final)


def _drain(inbox: queue.SimpleQueue[Sample | Liveliness], rec: Recording) -> None:
    """After a stop signal, keep writing until the run has been quiet for _QUIET seconds
    (at most _GRACE): the roles are being stopped at the same moment, and what they sent
    last is still on its way."""
    until = time.monotonic() + _GRACE
    while time.monotonic() < until:
        try:
            rec.add(inbox.get(timeout=_QUIET))
        except queue.Empty:
            return


def record(
    cfg: Config,
    config_path: str | Path,
    *,
    endpoint: str,
    run_id: str,
    output: str | Path,
    role_id: int = 0,
    zenoh_config_file: str | Path | None = None,
) -> int:
    """Record until SIGINT/SIGTERM; 0 once the file is finished, 1 on any error."""
    keys = Keys(run_id)
    prefix = keys.root + "/"
    try:
        config_text = Path(config_path).read_bytes()
    except OSError as err:
        return _error(f"{config_path}: cannot read ({err.strerror})")

    try:
        writer = LogWriter(output)
    except LogError as err:
        return _error(str(err))
    try:
        rec = Recording(writer, cfg, run_id=run_id, config_text=config_text,
                        config_path=str(config_path), endpoint=endpoint)
    except LogError as err:
        writer.close()
        return _error(str(err))

    stop = threading.Event()
    stopped_by: list[str] = []

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stopped_by.append(signal.Signals(signum).name)
        stop.set()

    previous = {s: signal.signal(s, on_signal) for s in _STOP_SIGNALS}
    inbox: queue.SimpleQueue[Sample | Liveliness] = queue.SimpleQueue()

    def on_sample(sample: zenoh.Sample) -> None:
        wall = time.time_ns()
        topic = str(sample.key_expr).removeprefix(prefix)
        inbox.put(decode_sample(topic, sample.payload.to_bytes(), wall))

    def on_token(sample: zenoh.Sample) -> None:
        wall = time.time_ns()
        topic = str(sample.key_expr).removeprefix(prefix)
        inbox.put(Liveliness(topic, sample.kind == zenoh.SampleKind.PUT, wall))

    try:
        conf = zenoh_config(mode="client", endpoint=endpoint, overrides=cfg.zenoh,
                            config_file=zenoh_config_file)
        session = open_session(conf)
    except SessionError as err:
        writer.close()
        if writer.path.is_file():  # never a device such as /dev/null
            writer.path.unlink()  # nothing was recorded: leave no empty log behind
        return _error(str(err))

    code = 0
    try:
        data_sub = session.declare_subscriber(keys.everything, on_sample)
        live_sub = session.liveliness().declare_subscriber(f"{keys.root}/alive/**", on_token,
                                                           history=True)
        token = session.liveliness().declare_token(keys.alive("recorder", role_id))
        print(f"recorder: recording {keys.everything} to {writer.path} "
              f"({cfg.run.mode.value}; log time = "
              f"{'sim' if rec.lockstep else 'wall'} time)", flush=True)
        try:
            while not stop.is_set():
                try:
                    item = inbox.get(timeout=FLUSH_INTERVAL / 2)
                except queue.Empty:
                    rec.maybe_flush()
                    continue
                rec.add(item)
                rec.maybe_flush()
                if _is_end_of_run(item):
                    stopped_by.append("end of run")
                    break
            else:
                _drain(inbox, rec)
            data_sub.undeclare()
            live_sub.undeclare()
            while True:
                try:
                    rec.add(inbox.get_nowait())
                except queue.Empty:
                    break
            rec.finish(stopped_by[0] if stopped_by else "stop")
            print(f"recorder: wrote {writer.messages} messages to {writer.path} "
                  f"({rec.counts['malformed']} malformed)", flush=True)
        except LogError as err:
            writer.close()
            code = _error(str(err))
        token.undeclare()
    finally:
        session.close()
        for s, h in previous.items():
            signal.signal(s, h)
    return code
