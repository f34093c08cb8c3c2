"""`swarm recorder` and `swarm replay` as real processes on a real Zenoh router."""

from __future__ import annotations

import re
import signal
import subprocess
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
import zenoh

from runlog.logfile import LogReadout, read_log
from swarm.wire.codec import decode_any, encode
from swarm.wire.keys import Keys, new_run_id
from swarm.wire.messages import Pose

from ..conftest import ROOT, SWARM
from .conftest import RecorderProc, Scenario, publish, wait_for_log, wire_count, write_log


def _all_wire(n: int) -> Any:
    return lambda log: wire_count(log) >= n


def _untimed(value: Any) -> Any:
    """A Foxglove message without its timestamps (which carry the recording's time base)."""
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items() if k != "timestamp"}
    if isinstance(value, list):
        return [_untimed(v) for v in value]
    return value


def _comparable(log: LogReadout) -> list[tuple[str, int, Any]]:
    """Every message but the liveliness diagnostics (which name the recorders themselves),
    with log times relative to the recording's time base (its start, a wall time)."""
    base = int(log.metadata["swarm.recording"]["log_time_base_ns"])
    return [(m.topic, m.log_time - base,
             _untimed(m.json()) if m.schema_name.startswith("foxglove.") else m.data)
            for m in log.messages if m.topic != "/diagnostics/liveliness"]


def test_record_read_compare(tmp_path: Path, scenario: Scenario, router: Any,
                             start_recorder: Any):
    session, _ = router
    out = tmp_path / "run.mcap"
    rec = start_recorder(scenario.config_path, out)
    rec.wait_line(r"recording swarm/\w+/\*\* to .*run\.mcap \(lockstep")
    publish(session, rec.run_id, scenario.messages)
    wait_for_log(out, _all_wire(len(scenario.messages)))
    assert rec.stop(signal.SIGINT) == 0, rec.text
    log = read_log(out)
    assert log.finished
    assert [(m.topic, m.data) for m in log.messages if not m.topic.startswith("/")] == [
        (t, encode(m)) for t, m in scenario.messages]
    assert log.metadata["swarm.recording"]["run_id"] == rec.run_id
    assert log.metadata["swarm.recording.end"]["stopped_by"] == "SIGINT"
    members = [m.json() for m in log.messages if m.topic == "/diagnostics/liveliness"]
    assert {"role": "recorder", "id": "0", "alive": True} in [
        {k: v for k, v in m.items() if k in ("role", "id", "alive")} for m in members]
    # The derived channels are the same as those of the offline recording of the same input.
    ref = read_log(write_log(tmp_path / "ref.mcap", scenario))
    assert _comparable(log) == _comparable(ref)


def test_replay_into_a_second_recorder_gives_the_same_messages_in_order(
        tmp_path: Path, scenario: Scenario, router: Any, start_recorder: Any):
    _, endpoint = router
    src = write_log(tmp_path / "src.mcap", scenario)
    rid = new_run_id()
    out = tmp_path / "again.mcap"
    rec = start_recorder(scenario.config_path, out, run_id=rid)
    done = subprocess.run(
        [*SWARM, "replay", str(src), "--speed", "2", "--connect", endpoint, "--run-id", rid,
         "--wait-for", "1"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr
    took = float(re.search(r"in ([\d.]+) s", done.stdout).group(1))  # type: ignore[union-attr]
    assert took >= 0.7  # 1.5 s of sim time at speed 2
    wait_for_log(out, _all_wire(len(scenario.messages)))
    assert rec.stop(signal.SIGTERM) == 0, rec.text
    again = read_log(out)
    assert again.finished
    assert again.metadata["swarm.recording.end"]["stopped_by"] == "SIGTERM"
    assert _comparable(again) == _comparable(read_log(src))


def test_sigkilled_recorder_leaves_a_readable_file_that_recover_finishes(
        tmp_path: Path, scenario: Scenario, router: Any, start_recorder: Any):
    session, _ = router
    out = tmp_path / "killed.mcap"
    rec = start_recorder(scenario.config_path, out)
    publish(session, rec.run_id, scenario.messages)
    # Everything published is on disk within a flush interval, without any signal.
    wait_for_log(out, _all_wire(len(scenario.messages)))
    assert rec.stop(signal.SIGKILL) == -signal.SIGKILL
    info = subprocess.run([*SWARM, "log", "info", str(out)], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert info.returncode == 0, info.stderr
    assert "finished: NO" in info.stdout and "swarm log recover" in info.stdout
    assert "robot/1/state" in info.stdout and "summary:" in info.stdout
    fixed = tmp_path / "fixed.mcap"
    rc = subprocess.run([*SWARM, "log", "recover", str(out), str(fixed)], capture_output=True,
                        text=True, cwd=ROOT, timeout=120)
    assert rc.returncode == 0, rc.stderr
    log = read_log(fixed)
    assert log.finished and wire_count(log) == len(scenario.messages)
    info = subprocess.run([*SWARM, "log", "info", str(fixed)], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert "finished: yes" in info.stdout


def test_garbage_on_a_key_is_counted_and_recording_goes_on(
        tmp_path: Path, scenario: Scenario, router: Any, start_recorder: Any):
    session, _ = router
    out = tmp_path / "garbage.mcap"
    rec = start_recorder(scenario.config_path, out)
    root = Keys(rec.run_id).root
    block = zenoh.CongestionControl.BLOCK
    session.put(f"{root}/robot/1/state", b"\x89PNG\x00garbage", congestion_control=block)
    session.put(f"{root}/robot/2/cmd", b'{"id": "two"}', congestion_control=block)
    publish(session, rec.run_id, scenario.messages[:100])
    wait_for_log(out, lambda log: wire_count(log) >= 100
                 and log.counts["/diagnostics/malformed"] == 2)
    assert rec.proc.poll() is None
    assert rec.stop() == 0
    log = read_log(out)
    bad = [m.json() for m in log.messages if m.topic == "/diagnostics/malformed"]
    assert [b["key"] for b in bad] == ["robot/1/state", "robot/2/cmd"]
    assert log.metadata["swarm.recording.end"]["malformed"] == "2"
    rec.wait_line(r"wrote \d+ messages .*\(2 malformed\)")


def test_forged_messages_are_refused_as_every_role_refuses_them(
        tmp_path: Path, scenario: Scenario, router: Any, start_recorder: Any):
    """What robot 2's credentials may put on robot 2's own keys but no role takes (a pose
    that says it is robot 3, a pose past the run's end) is kept only as a diagnostic, with
    why, counted by key and reason, and reported on the recorder's output."""
    session, _ = router
    out = tmp_path / "forged.mcap"
    rec = start_recorder(scenario.config_path, out)
    keys, steps = Keys(rec.run_id), scenario.cfg.steps
    block = zenoh.CongestionControl.BLOCK
    forged = [Pose(id=3, tick=k, t=k * 0.01, x=1e3, y=1e3, theta=0.0) for k in range(5)]
    forged.append(Pose(id=2, tick=steps + 1, t=(steps + 1) * 0.01, x=0.0, y=0.0, theta=0.0))
    for pose in forged:
        session.put(keys.pose((0, 0), 2), encode(pose), congestion_control=block)
    publish(session, rec.run_id, scenario.messages)
    wait_for_log(out, lambda log: wire_count(log) >= len(scenario.messages))
    assert rec.stop() == 0
    # Reported by key and reason, at most once a second: the counts of all its lines add up.
    reported: Counter[tuple[str, str]] = Counter()
    for n, key, why in re.findall(r"^recorder 0: refused (\d+) on (\S+) \((.+?)\): ", rec.text,
                                  re.MULTILINE):
        reported[key, why] += int(n)
    assert reported == {("pose/0/0/2", "wrong id for its key"): 5,
                        ("pose/0/0/2", "tick past the run's end"): 1}, rec.text
    assert "Pose of id 3 on the key of id 2" in rec.text
    assert f"tick {steps + 1} is beyond the run's last ({steps})" in rec.text
    log = read_log(out)
    assert wire_count(log) == len(scenario.messages)  # the run's messages, nothing forged
    poses = [m.json() for m in log.messages if m.topic.startswith("pose/")]
    assert all(p["id"] == int(m.topic.rsplit("/", 1)[1]) and p["tick"] <= steps
               for p, m in zip(poses, (m for m in log.messages if m.topic.startswith("pose/")),
                               strict=True))
    bad = [m.json() for m in log.messages if m.topic == "/diagnostics/malformed"]
    assert [b["key"] for b in bad] == ["pose/0/0/2"] * 6
    end = log.metadata["swarm.recording.end"]
    assert end["malformed"] == "6"
    assert decode_any(end["refused"]) == {"pose/0/0/2 (tick past the run's end)": 1,
                                          "pose/0/0/2 (wrong id for its key)": 5}
    info = subprocess.run([*SWARM, "log", "info", str(out)], capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert "refused by the recorder: 6, by key (reason):" in info.stdout, info.stdout


@pytest.mark.parametrize("output, why", [
    ("/proc/no-such-dir/x.mcap", "cannot write"),
    ("/dev/full", "No space left on device"),
])
def test_unwritable_output_is_one_line_and_nonzero_before_the_run(
        scenario: Scenario, output: str, why: str):
    out = subprocess.run(
        [*SWARM, "recorder", str(scenario.config_path), "--connect", "tcp/127.0.0.1:9",
         "--run-id", new_run_id(), "--output", output],
        capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert out.returncode == 1
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and why in lines[0], out.stderr
    assert "Traceback" not in out.stderr and out.stdout == ""


def test_replay_opens_its_own_router_and_waits_for_the_recorder(
        tmp_path: Path, scenario: Scenario, good_log: Path, recorders: list[RecorderProc]):
    replay = subprocess.Popen(
        [*SWARM, "replay", str(good_log), "--speed", "0", "--wait-for", "1"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, cwd=ROOT)
    try:
        assert replay.stdout is not None
        first = replay.stdout.readline()
        m = re.match(r"replay: listening on (tcp/\S+), run id (\w+), (\d+) messages", first)
        assert m, first
        endpoint, rid = m.group(1), m.group(2)
        assert rid == "offline"  # the log's own run id by default
        out = tmp_path / "own.mcap"
        rec = RecorderProc(scenario.config_path, endpoint, rid, out)
        recorders.append(rec)
        rest, _ = replay.communicate(timeout=120)
        assert replay.returncode == 0, first + rest
        wait_for_log(out, lambda log: wire_count(log) >= len(scenario.messages))
        assert rec.stop() == 0, rec.text
    finally:
        if replay.poll() is None:
            replay.kill()
            replay.wait()
    assert _comparable(read_log(out)) == _comparable(read_log(good_log))
