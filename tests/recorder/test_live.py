"""The live view (recorder/live.py): the derived channels over foxglove.websocket.v1.

A protocol client here plays Foxglove Studio (serverInfo, advertise, subscribe, binary message
data); the last test connects the real Studio 1.48 web build (tests/runlog/test_viewer.py's
harness) to a live role fed at the run's pace and compares two screenshots.
"""

from __future__ import annotations

import json
import re
import struct
import subprocess
import sys
import threading
import time
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("foxglove_websocket", reason="the live view needs foxglove-websocket")

from websockets.sync.client import ClientConnection, connect

from recorder.live import PROTOCOL, LiveFeed, LiveServer
from runlog.recording import decode_sample
from swarm.config.model import parse_config
from swarm.sim.run import simulate
from swarm.wire.codec import encode
from swarm.wire.keys import TOPICS, Keys, new_run_id
from swarm.wire.messages import Message, WorldClock
from tests.runlog.viewer_harness import (
    LEADER_RGB,
    ROBOT_RGB,
    check,
    count_pixels,
    shots_dir,
)
from tests.synthetic import runtime_messages

from ..conftest import ROOT
from .conftest import Scenario, publish, short_config, wait_for_token


class Client:
    """A minimal foxglove.websocket.v1 client: what Studio does on connect."""

    def __init__(self, url: str) -> None:
        # max_queue=None: frames the test leaves unread must not stop the reader, or close()
        # waits its whole timeout for a close frame queued behind them.
        self.ws: ClientConnection = connect(url, subprotocols=[PROTOCOL], open_timeout=10,
                                            max_queue=None)
        assert self.ws.subprotocol == PROTOCOL
        self.channels: dict[str, dict[str, Any]] = {}
        self.subs: dict[int, str] = {}
        info = json.loads(self.ws.recv(timeout=10))
        assert info["op"] == "serverInfo"

    def _text(self, raw: str) -> None:
        msg = json.loads(raw)
        if msg["op"] == "advertise":
            self.channels.update({c["topic"]: c for c in msg["channels"]})

    def subscribe(self, topic: str, timeout: float = 30.0) -> None:
        until = time.monotonic() + timeout
        while topic not in self.channels:
            raw = self.ws.recv(timeout=max(0.01, until - time.monotonic()))
            if isinstance(raw, str):
                self._text(raw)
        sid = len(self.subs) + 1
        self.subs[sid] = topic
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": sid, "channelId": self.channels[topic]["id"]}]}))

    def messages(self, n: int, timeout: float = 30.0) -> list[tuple[str, int, Any]]:
        """The next ``n`` message-data frames: (topic, timestamp ns, JSON payload)."""
        out: list[tuple[str, int, Any]] = []
        until = time.monotonic() + timeout
        while len(out) < n:
            raw = self.ws.recv(timeout=max(0.01, until - time.monotonic()))
            if isinstance(raw, str):
                self._text(raw)
                continue
            assert raw[0] == 0x01, raw[:1]   # opcode: message data
            sid, ts = struct.unpack_from("<IQ", raw, 1)
            out.append((self.subs[sid], ts, json.loads(raw[13:])))
        return out

    def close(self) -> None:
        self.ws.close()


def _samples(messages: list[tuple[str, Message]]) -> Iterator[Any]:
    for topic, msg in messages:
        yield decode_sample(topic, encode(msg), time.time_ns())


def test_the_server_speaks_foxglove_websocket_v1_with_the_logs_channels(scenario: Scenario):
    feed = LiveFeed(scenario.cfg, started_ns=1_700_000_000_400_000_000)
    assert feed.time_base_ns == 1_700_000_000_000_000_000
    server = LiveServer(port=0)
    port = server.start()
    client = Client(f"ws://127.0.0.1:{port}")
    try:
        samples = list(_samples(scenario.messages))
        for s in samples[:200]:
            server.publish(feed.feed(s))
        client.subscribe("/tf")
        client.subscribe("/scene/links")
        assert client.channels["/tf"]["schemaName"] == "foxglove.FrameTransforms"
        assert client.channels["/tf"]["encoding"] == "json"
        schema = json.loads(client.channels["/scene/links"]["schema"])
        assert schema["title"] == "foxglove.SceneUpdate"
        assert server.wait_subscribed("/tf") and server.wait_subscribed("/scene/links")
        for s in samples[200:]:
            server.publish(feed.feed(s))
        server.publish(feed.finish())
        got = client.messages(20)
    finally:
        client.close()
        server.close()
    states = {(m.id, m.tick): m for t, m in scenario.messages if t.endswith("/state")}
    tf = [(ts, p) for topic, ts, p in got if topic == "/tf"]
    assert tf and {topic for topic, _, _ in got} == {"/tf", "/scene/links"}
    for ts, payload in tf:
        k = round((ts - feed.time_base_ns) / 1e9 / scenario.cfg.run.dt)
        for tr in payload["transforms"]:
            if tr["child_frame_id"] == "robot_1":
                assert tr["translation"]["x"] == states[(1, k)].x * 0.01   # metres
        assert payload["transforms"][0]["timestamp"]["sec"] == ts // 1_000_000_000
    assert server.dropped == 0


def test_realtime_live_time_is_the_wall_clock(scenario: Scenario):
    cfg = scenario.cfg.model_copy(update={"run": scenario.cfg.run.model_copy(
        update={"mode": "realtime"})})
    feed = LiveFeed(cfg)
    out = []
    for n, (topic, msg) in enumerate(scenario.messages[:200]):
        out += feed.feed(decode_sample(topic, encode(msg), 1_800_000_000_000_000_000 + n))
    assert feed.time_base_ns == 0 and out
    assert all(r.log_time >= 1_800_000_000_000_000_000 for r in out)


def _final(messages: list[tuple[str, Message]], cfg: Any) -> list[tuple[str, Message]]:
    return [*messages, (TOPICS.clock, WorldClock(tick=cfg.steps, t=cfg.steps * cfg.run.dt,
                                                  live=list(cfg.robot_ids), final=True))]


class LiveProc:
    """`python -m recorder.live` as a real process on the test's router."""

    def __init__(self, config: Path, endpoint: str, run_id: str, *extra: str) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "recorder.live", str(config), "--connect", endpoint,
             "--run-id", run_id, "--port", "0", *extra],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
        assert self.proc.stdout is not None
        self.lines: list[str] = []
        for line in self.proc.stdout:
            self.lines.append(line.rstrip())
            found = re.search(r"on (ws://[\d.]+:\d+)", line)
            if found:
                self.url = found.group(1)
                break
        else:
            raise AssertionError("live role did not start:\n" + "\n".join(self.lines))

    def finish(self, timeout: float = 60.0) -> str:
        out, _ = self.proc.communicate(timeout=timeout)
        return "\n".join(self.lines) + "\n" + out

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.communicate(timeout=10)


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_the_live_role_serves_a_run_and_ends_with_it(scenario: Scenario, router: Any,
                                                     tmp_path: Path, mode: str):
    session, endpoint = router
    rid = new_run_id()
    config = short_config(tmp_path / f"{mode}.toml", mode=mode)
    before = time.time_ns()
    live = LiveProc(config, endpoint, rid)
    try:
        wait_for_token(session, Keys(rid).alive("live", 0))
        client = Client(live.url)
        publish(session, rid, scenario.messages[:300])
        client.subscribe("/robots/2/pose")
        publish(session, rid, _final(scenario.messages[300:], scenario.cfg))
        got = client.messages(5)
        assert all(topic == "/robots/2/pose" for topic, _, _ in got)
        assert got[0][2]["frame_id"] == "world"
        stamps = [ts for _, ts, _ in got]
        if mode == "realtime":   # the wall clock at receipt
            assert all(before <= ts <= time.time_ns() for ts in stamps)
        else:                    # the live role's start (a whole second) + sim time
            base = stamps[0] - stamps[0] % 1_000_000_000
            assert before - 1_000_000_000 <= base <= time.time_ns()
            assert stamps == sorted(stamps) and stamps[1] - stamps[0] == 10_000_000
        client.close()
        out = live.finish()
        assert live.proc.returncode == 0, out
        assert re.search(r"live: served \d+ records \(0 batches dropped", out), out
    finally:
        live.kill()


@pytest.mark.slow  # a browser (Foxglove Studio in Chromium) on a live run
def test_foxglove_studio_shows_the_live_run_moving(tmp_path: Path, router: Any,
                                                   viewer_modules: Path):
    cfg_path = short_config(tmp_path / "live.toml", duration=60.0)
    cfg = parse_config(tomllib.loads(cfg_path.read_text()))
    messages = _final(list(runtime_messages(simulate(cfg))), cfg)
    session, endpoint = router
    rid = new_run_id()
    live = LiveProc(cfg_path, endpoint, rid)
    stop = threading.Event()
    pacer = threading.Thread(target=publish, args=(session, rid, messages, cfg.run.dt, stop),
                             daemon=True)
    try:
        wait_for_token(session, Keys(rid).alive("live", 0))
        pacer.start()
        res = check(viewer_modules, shots_dir(tmp_path, "live"), "--ws", live.url,
                    "--shots", "2", "--interval", "5")
    finally:
        stop.set()
        pacer.join(timeout=30)
        live.kill()
    print(f"live viewer: {res['url']}\nscreenshots: {res['screenshots']}")
    assert "error" not in res, res["error"]
    assert res["problems"] == [] and res["console_problems"] == [], res
    first, second = (Path(p) for p in res["screenshots"])
    for png in (first, second):
        assert count_pixels(png, ROBOT_RGB, 0.6) > 200
        assert count_pixels(png, LEADER_RGB, 0.6) > 100
    assert _moved(first, second) > 500, "the robots did not move between the screenshots"


def _moved(a: Path, b: Path) -> int:
    """Pixels of the 3D panel that differ between two screenshots."""
    from PIL import Image, ImageChops

    with Image.open(a) as ia, Image.open(b) as ib:
        w, h = ia.size
        box = (60, 30, int(w * 0.6), h - 80)
        diff = ImageChops.difference(ia.convert("RGB").crop(box), ib.convert("RGB").crop(box))
        return sum(1 for px in diff.convert("L").getdata() if px > 40)
