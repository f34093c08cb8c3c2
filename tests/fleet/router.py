"""A robot computer's ``rmw_zenohd``, as a stand-in: a Zenoh router (mode router, multicast
off, as rmw_zenoh's ``DEFAULT_RMW_ZENOH_ROUTER_CONFIG.json5``) on the Zenoh of the robots'
side. ``python -m tests.fleet.router LISTEN [CONNECT ...]``: it prints ``router: LISTEN`` once
it listens, and runs until SIGTERM or SIGINT."""

from __future__ import annotations

import json
import signal
import sys
import threading
from importlib.metadata import version

import zenoh


def main() -> int:
    listen, connect = sys.argv[1], sys.argv[2:]
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    conf = zenoh.Config()
    conf.insert_json5("mode", '"router"')
    conf.insert_json5("listen/endpoints", json.dumps([listen]))
    conf.insert_json5("connect/endpoints", json.dumps(connect))
    conf.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(conf):
        print(f"router: {listen} (eclipse-zenoh {version('eclipse-zenoh')})", flush=True)
        stop.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
