"""The robots' side's Python: its own virtual environment on the Zenoh Jazzy's rmw_zenoh vendors.

Jazzy's ``rmw_zenoh_cpp`` 0.2.9 builds against Zenoh 1.6.2 (its ``zenoh_cpp_vendor``); the
project runs 1.10. So the stand-in's routers and robots run on ``eclipse-zenoh==1.6.2`` in an
environment of their own, made here with pip the first time and kept (CI makes it in its
first ROS 2 test: about 30 s with pip's cache warm, measured on this machine).
"""

from __future__ import annotations

import subprocess
import sys
import venv
from pathlib import Path

ROBOT_SIDE = ("eclipse-zenoh==1.6.2", "rosbags>=0.11", "xxhash>=3", "numpy>=1.26")
"""What a robot process needs: its Zenoh, the Jazzy message definitions, rmw_zenoh's GID hash."""


def robot_python(where: Path) -> Path:
    """The interpreter of an environment at ``where`` holding :data:`ROBOT_SIDE`, made if it
    is not there yet (or was made for other requirements)."""
    python = where / "bin" / "python"
    stamp = where / "requirements.txt"
    wanted = "\n".join(ROBOT_SIDE) + "\n"
    if python.exists() and stamp.exists() and stamp.read_text() == wanted:
        return python
    venv.EnvBuilder(clear=True, with_pip=True).create(where)
    subprocess.run([str(python), "-m", "pip", "install", "-q", *ROBOT_SIDE], check=True)
    stamp.write_text(wanted)
    return python


if __name__ == "__main__":
    print(robot_python(Path(sys.argv[1])))
