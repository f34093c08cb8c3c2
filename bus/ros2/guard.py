"""The ROS 2 plant's guard: zero velocity to every robot once the bridge is gone, however.

A SIGKILLed bridge runs no code, so it cannot stop the robots it drove. The bridge starts this
small process (``python -m bus.ros2.guard``, its task one JSON line on stdin) and keeps a pipe
to it: the guard declares its own publishers on every robot's command topic (node
``<node>_guard``), says ``ready`` with its session ids, and blocks on the pipe. When the pipe
closes — released at the bridge's end, or closed by the kernel as the bridge died — it sends
every robot one zero velocity and exits. SIGINT and SIGTERM are ignored: its job is what is
left after them. Not covered: SIGKILL of the whole process group (a base's own command
timeout is the last line there; ``turtlebot3_node`` has none).
"""

from __future__ import annotations

import json
import select
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from bus.session import SessionError

from .messages import encode, twist
from .node import Ros2Node

__all__ = ["Guard", "GuardTask", "main"]


@dataclass(frozen=True)
class GuardTask:
    """What the guard is to stop: the robots' routers, its node's name, every command topic."""

    connect: list[str]
    domain_id: int
    node: str
    commands: list[tuple[str, str, int]]
    """(topic, ROS 2 type, router: an index into ``connect``) of every robot's velocity
    command."""
    frame_id: str = ""
    settings: dict[str, Any] = field(default_factory=dict)


class Guard:
    """The bridge's handle on its guard process."""

    def __init__(self, proc: subprocess.Popen[bytes], zids: list[str]) -> None:
        self._proc = proc
        self.zids = zids
        """Its sessions' ids: its publishers are this run's, not another driver."""

    @classmethod
    def start(cls, task: GuardTask, timeout: float) -> Guard:
        """Start the guard and wait until its publishers are declared; raises
        :class:`bus.session.SessionError` if it is not ready within ``timeout`` s."""
        proc = subprocess.Popen([sys.executable, "-m", "bus.ros2.guard"],
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        assert proc.stdin is not None and proc.stdout is not None
        proc.stdin.write(json.dumps(asdict(task)).encode() + b"\n")
        proc.stdin.flush()
        ready, _, _ = select.select([proc.stdout], [], [], timeout)
        line = proc.stdout.readline() if ready else b""
        said = line.decode(errors="replace").split()
        if said[:1] != ["ready"]:
            proc.kill()
            proc.wait()
            raise SessionError(f"the ROS 2 guard did not start within {timeout:g} s "
                               f"({' '.join(said) or 'no answer'})")
        return cls(proc, said[1:])

    def release(self, timeout: float = 5.0) -> None:
        """Close the pipe (the guard sends its zeros) and wait for it to end."""
        assert self._proc.stdin is not None
        self._proc.stdin.close()
        try:
            self._proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()


def main(argv: Sequence[str] | None = None) -> int:
    """The guard process: its publishers, ``ready``, the pipe's end, the zeros."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    task = GuardTask(**json.loads(sys.stdin.buffer.readline()))
    try:
        node = Ros2Node.open(task.connect, task.domain_id, f"{task.node}_guard",
                             settings=task.settings)
    except SessionError as err:
        print(f"error: {err}", flush=True)
        return 1
    with node:
        pubs = [(node.publisher(topic, ros_type, via=via), ros_type)
                for topic, ros_type, via in task.commands]
        for ros_type in {t for _, t, _ in task.commands}:
            # rosbags generates a type's serializer at its first use (half a second): not
            # when the robots are waiting for their zeros.
            encode(twist(0.0, 0.0, ros_type), ros_type)
        print("ready", *node.zids, flush=True)
        while sys.stdin.buffer.read(4096):
            pass  # nothing else is ever written: this waits for the pipe's end
        for pub, ros_type in pubs:
            pub.put(twist(0.0, 0.0, ros_type, frame_id=task.frame_id, stamp_ns=time.time_ns()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
