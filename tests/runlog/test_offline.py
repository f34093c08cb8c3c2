"""The recording pipeline without Zenoh: messages -> Recording -> MCAP -> read back."""

from __future__ import annotations

import json
import math
import struct
import subprocess
import time
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
import pytest

from runlog import foxglove as fg
from runlog.derive import Deriver
from runlog.logfile import LogError, LogWriter, read_log
from runlog.loginfo import describe, recover
from runlog.readback import config_of, trajectory_of
from runlog.recording import Recording, decode_sample
from runlog.topics import trajectory_topic
from runlog.verify import verify_log
from swarm.analysis.metrics import summarize
from swarm.analysis.potential import total_potential
from swarm.wire.codec import decode, encode, model_schema_bytes, schema_name
from swarm.wire.keys import model_for
from swarm.wire.messages import Event, WheelCommand

from ..conftest import ROOT, SWARM
from .conftest import Scenario, write_log
from .schema_rules import validate

# -- round trip --------------------------------------------------------------------------

def test_round_trip_keeps_every_wire_message_in_order(good_log: Path, scenario: Scenario):
    log = read_log(good_log)
    assert log.finished and log.truncated is None
    wire = [(m.topic, m.data) for m in log.messages if not m.topic.startswith("/")]
    assert wire == [(t, encode(m)) for t, m in scenario.messages]
    # Lockstep: log time is the recording's start (a whole second) plus the message's sim time.
    base = int(log.metadata["swarm.recording"]["log_time_base_ns"])
    assert base % 1_000_000_000 == 0
    assert 0 <= int(log.metadata["swarm.recording"]["started_wall_ns"]) - base < 1_000_000_000
    for m in log.messages[:200]:
        model = model_for(m.topic)
        if model is not None:
            assert m.log_time == base + round(decode(model, m.data, m.topic).t * 1e9)
    sch = {s.name: s for s in log.schemas.values()}
    assert sch["swarm.RobotState"].encoding == "jsonschema"
    assert json.loads(sch["swarm.WheelCommand"].data)["properties"].keys() >= {
        "w_left", "w_right", "neighbours"}
    assert all(ch.message_encoding == "json" for ch in log.channels.values())


def test_file_carries_config_version_run_id_and_mode(good_log: Path, scenario: Scenario):
    log = read_log(good_log)
    assert log.attachment("config.toml") == scenario.config_path.read_bytes()
    rec = log.metadata["swarm.recording"]
    assert rec["run_id"] == "offline" and rec["mode"] == "lockstep"
    assert rec["log_time"] == "start_plus_sim_time_ns" and rec["software_version"]
    assert rec["length_unit"] == "cm" and rec["metres_per_length_unit"] == "0.01"
    assert rec["units_3d"].startswith("/tf, /robots/<i>/pose, /leaders/<l>/pose, /scene/links: m")
    assert "cm" in rec["units_raw"]
    assert log.metadata["swarm.config"]["potential.r_d"] == "80.0"
    assert log.metadata["swarm.recording.end"]["stopped_by"] == "test"
    assert config_of(log) == scenario.cfg


def test_trajectory_rebuilt_from_log_equals_the_simulation(good_log: Path, scenario: Scenario):
    log = read_log(good_log, keep=trajectory_topic)
    traj = trajectory_of(log, config_of(log))
    ref = scenario.traj
    for name in ("t", "poses", "u", "omega", "leaders", "robot_ids", "leader_ids", "followers"):
        np.testing.assert_array_equal(getattr(traj, name), getattr(ref, name), err_msg=name)
    assert summarize(traj) == summarize(ref)


# -- derived channels ----------------------------------------------------------------------

def test_foxglove_channels_carry_foxglove_schemas_as_published(good_log: Path):
    log = read_log(good_log)
    names = log.topic_schema()
    assert names["/tf"] == "foxglove.FrameTransforms"
    assert names["/robots/1/pose"] == names["/leaders/2/pose"] == "foxglove.PoseInFrame"
    assert names["/scene/links"] == "foxglove.SceneUpdate"
    stored = {s.name: s.data for s in log.schemas.values()}
    vendored = ROOT / "runlog" / "foxglove_schemas"
    for name in fg.SCHEMAS:
        assert stored[name] == (vendored / f"{name}.json").read_bytes()  # byte for byte
    parsed = {n: json.loads(d) for n, d in stored.items()}
    checked = 0
    for m in log.messages:
        if names[m.topic] in fg.SCHEMAS:
            validate(m.json(), parsed[names[m.topic]], m.topic)
            checked += 1
    assert checked > 500
    frames = {t["child_frame_id"] for t in next(m for m in log.messages
                                                  if m.topic == "/tf").json()["transforms"]}
    assert frames == {"robot_1", "robot_2", "robot_3", "leader_1", "leader_2"}


def test_3d_channels_are_in_metres_and_the_raw_ones_in_config_units(good_log: Path,
                                                                    scenario: Scenario):
    log = read_log(good_log)
    base = int(log.metadata["swarm.recording"]["log_time_base_ns"])
    states = {(m.json()["id"], m.json()["tick"]): m.json() for m in log.messages
              if m.topic.endswith("/state")}
    k = 100
    ns = base + round(k * scenario.cfg.run.dt * 1e9)
    tf = next(m for m in log.messages if m.topic == "/tf" and m.log_time == ns).json()
    for tr in tf["transforms"]:
        if tr["child_frame_id"].startswith("robot_"):
            st = states[(int(tr["child_frame_id"].split("_")[1]), k)]
            assert tr["translation"]["x"] == st["x"] * 0.01   # cm -> m
            assert tr["translation"]["y"] == st["y"] * 0.01
            assert fg.timestamp(ns) == tr["timestamp"]
    pose = next(m for m in log.messages if m.topic == "/robots/2/pose" and m.log_time == ns)
    assert pose.json()["pose"]["position"]["x"] == states[(2, k)]["x"] * 0.01
    links = next(m for m in log.messages if m.topic == "/scene/links" and m.log_time == ns)
    xs = {round(p["x"], 9) for p in links.json()["entities"][0]["lines"][0]["points"]}
    assert xs <= {round(states[(i, k)]["x"] * 0.01, 9) for i in (1, 2, 3)}
    dist = next(m for m in log.messages if m.topic == "/plot/distances" and m.log_time == ns)
    assert dist.json()["r_d"] == scenario.cfg.potential.r_d   # plots stay in cm


@pytest.mark.parametrize("theta", [0.0, 0.3, math.pi / 2, -2.0, 3.0])
def test_pose_arrow_points_along_the_heading_of_eq_1(theta: float):
    q = fg.quaternion_from_theta(theta)
    # Rotate +x (Foxglove's arrow) by q about z: (cos 2φ, sin 2φ) with φ = atan2(z, w).
    yaw = 2 * math.atan2(q["z"], q["w"])
    np.testing.assert_allclose([math.cos(yaw), math.sin(yaw)],
                               [-math.sin(theta), math.cos(theta)], atol=1e-12)
    assert math.isclose(q["x"] ** 2 + q["y"] ** 2 + q["z"] ** 2 + q["w"] ** 2, 1.0)


def test_plot_channels_carry_distances_tracking_errors_and_potential(good_log: Path,
                                                                     scenario: Scenario):
    log = read_log(good_log)
    pot = scenario.cfg.potential
    traj = scenario.traj
    dist = [m.json() for m in log.messages if m.topic == "/plot/distances"]
    track = [m.json() for m in log.messages if m.topic == "/plot/tracking"]
    pv = [m.json() for m in log.messages if m.topic == "/plot/potential"]
    assert len(dist) == len(track) == len(pv) == len(traj.t)
    for k in (0, 37, len(traj.t) - 1):
        p = traj.poses[k]
        assert dist[k]["r_d"] == pot.r_d
        assert dist[k]["band_high"] - dist[k]["band_low"] == 2 * pot.band_halfwidth
        assert dist[k]["d_1_2"] == math.dist(p[0, :2], p[1, :2])
        assert dist[k]["d_2_3"] == math.dist(p[1, :2], p[2, :2])
        assert track[k]["e_1"] == pytest.approx(np.hypot(*(traj.leaders[k, 0, :2] - p[0, :2])))
        assert track[k]["e_2"] == pytest.approx(np.hypot(*(traj.leaders[k, 1, :2] - p[1, :2])))
        assert "orientation_error_deg" in track[k]
        assert pv[k]["V"] == pytest.approx(total_potential(p[:, :2], pot), rel=1e-12)
    links = next(m.json() for m in log.messages if m.topic == "/scene/links")
    seg = links["entities"][0]["lines"][0]
    assert seg["type"] == fg.LINE_LIST and len(seg["points"]) == 2 * 3  # 3 pairs within R_s


def test_topology_join_and_leave_from_consecutive_neighbour_sets(scenario: Scenario):
    d = Deriver(scenario.cfg)

    def cmd(tick: int, nb: list[int]) -> WheelCommand:
        return WheelCommand(id=1, tick=tick, t=tick * 0.01, w_left=0, w_right=0, u=0, omega=0,
                            theta_d=0, neighbours=nb)

    out = []
    for k, nb in enumerate([[2], [2], [2, 3], [3], []]):
        out += d.feed(cmd(k, nb), k * 10_000_000, 0)
    sets = [json.loads(r.data) for r in out if r.topic == "/topology/neighbours"]
    assert [s["neighbours"] for s in sets] == [[2], [2], [2, 3], [3], []]
    changes = [json.loads(r.data) for r in out if r.topic == "/topology/changes"]
    assert [(c["tick"], c["kind"], c["peer"]) for c in changes] == [
        (0, "peer_join", 2), (2, "peer_join", 3), (3, "peer_leave", 2), (4, "peer_leave", 3)]


def test_malformed_and_unknown_payloads_are_counted_never_fatal(tmp_path: Path,
                                                                scenario: Scenario):
    path = write_log(tmp_path / "bad.mcap", scenario, scenario.messages[:50], extra=[
        ("robot/1/state", b"\xff\x00 not json"),
        ("robot/2/cmd", b'{"id": 2}'),
        ("leader/1/ref", b""),
        ("something/else", b'{"a": 1}'),
        ("something/binary", b"\x00\x01"),
    ])
    log = read_log(path)
    bad = [m.json() for m in log.messages if m.topic == "/diagnostics/malformed"]
    assert [b["key"] for b in bad] == ["robot/1/state", "robot/2/cmd", "leader/1/ref",
                                       "something/binary"]
    assert [b["count"] for b in bad] == [1, 2, 3, 4]
    assert "not a WheelCommand" in bad[1]["error"]
    assert log.counts["something/else"] == 1 and log.topic_schema()["something/else"] == ""
    end = log.metadata["swarm.recording.end"]
    assert end["malformed"] == "4" and end["unknown_key"] == "1"


# -- unfinished files --------------------------------------------------------------------

def test_truncated_log_reads_up_to_its_last_chunk_and_recovers(tmp_path: Path,
                                                               good_log: Path):
    data = good_log.read_bytes()
    full = read_log(good_log)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    part = read_log(cut)
    assert not part.finished and part.truncated
    assert 0 < part.message_count < full.message_count
    assert [m.data for m in part.messages] == [m.data for m in full.messages[: len(part.messages)]]
    info = describe(cut)
    assert "finished: NO" in info and "swarm log recover" in info

    fixed = tmp_path / "fixed.mcap"
    recover(cut, fixed)
    again = read_log(fixed)
    assert again.finished
    assert [(m.topic, m.data, m.log_time) for m in again.messages] == [
        (m.topic, m.data, m.log_time) for m in part.messages]
    assert again.attachment("config.toml") == full.attachment("config.toml")
    assert again.metadata["swarm.recovery"]["source_finished"] == "false"
    assert "finished: yes" in describe(fixed)


def test_reading_garbage_is_one_clear_error(tmp_path: Path):
    bad = tmp_path / "not.mcap"
    bad.write_bytes(b"hello, world" * 10)
    with pytest.raises(LogError, match="not an MCAP file"):
        read_log(bad)
    with pytest.raises(LogError, match="cannot read"):
        read_log(tmp_path / "missing.mcap")


# -- verify ------------------------------------------------------------------------------

def test_verify_passes_on_a_good_log(good_log: Path, scenario: Scenario):
    res = verify_log(read_log(good_log), scenario.cfg)
    assert res.first is None and res.checked == 3 * (len(scenario.traj.t) - 1)
    out = subprocess.run([*SWARM, "replay", str(good_log), "--verify"], capture_output=True,
                         text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    assert f"all {res.checked} commands of ticks 0 to {res.last_tick} of " in out.stdout
    assert "present once and match in every field" in out.stdout


def test_verify_finds_the_one_altered_command(tmp_path: Path, scenario: Scenario):
    msgs = list(scenario.messages)
    where = [n for n, (t, m) in enumerate(msgs) if t == "robot/2/cmd"][57]
    topic, cmd = msgs[where]
    assert isinstance(cmd, WheelCommand)
    altered = msgspec.structs.replace(cmd, w_right=float(np.nextafter(cmd.w_right, np.inf)))
    msgs[where] = (topic, altered)
    path = write_log(tmp_path / "altered.mcap", scenario, msgs)
    res = verify_log(read_log(path), scenario.cfg)
    assert res.first is not None and len(res.divergences) == 1
    assert (res.first.robot, res.first.tick, res.first.kind) == (2, cmd.tick, "differs")
    assert res.first.detail == f"w_right recomputed {cmd.w_right!r}, logged {altered.w_right!r}"
    out = subprocess.run([*SWARM, "replay", str(path), "--verify"], capture_output=True,
                         text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 1
    assert f"robot 2, tick {cmd.tick}: command differs: w_right recomputed" in out.stdout
    assert repr(altered.w_right) in out.stdout


# -- CLI errors --------------------------------------------------------------------------

def test_log_info_cli_prints_channels_counts_and_summary(good_log: Path):
    out = subprocess.run([*SWARM, "log", "info", str(good_log)], capture_output=True,
                         text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert "finished: yes" in text and "mode: lockstep" in text
    assert "robot/1/state" in text and "foxglove.FrameTransforms" in text
    assert "duration 1.500 s" in text and "settled into the band" in text


def test_cli_errors_are_one_line_without_traceback(tmp_path: Path):
    out = subprocess.run([*SWARM, "log", "info", str(tmp_path / "nope.mcap")],
                         capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert out.returncode == 1
    assert out.stderr.strip().count("\n") == 0 and "Traceback" not in out.stderr
    assert out.stderr.startswith("error: ") and "cannot read" in out.stderr


def test_struct_of_chunk_records_is_what_a_flush_promises(tmp_path: Path, scenario: Scenario):
    """After LogWriter.flush every message so far is in a complete chunk on disk."""
    writer = LogWriter(tmp_path / "live.mcap")
    rec = Recording(writer, scenario.cfg, run_id="live",
                    config_text=scenario.config_path.read_bytes())
    for topic, msg in scenario.messages[:300]:
        rec.add(decode_sample(topic, encode(msg), time.time_ns()))
    writer.flush()
    part = read_log(tmp_path / "live.mcap")
    assert not part.finished
    assert sum(n for t, n in part.counts.items() if not t.startswith("/")) == 300
    rec.finish("test")
    assert struct.unpack("<8B", (tmp_path / "live.mcap").read_bytes()[-8:])[1:4] == (77, 67, 65)


def test_realtime_log_time_is_the_wall_clock_at_receipt(tmp_path: Path, scenario: Scenario):
    from .conftest import short_config

    path = short_config(tmp_path / "rt.toml", mode="realtime")
    cfg = config_of_text(path)
    writer = LogWriter(tmp_path / "rt.mcap")
    rec = Recording(writer, cfg, run_id="rt", config_text=path.read_bytes())
    walls = []
    for n, (topic, msg) in enumerate(scenario.messages[:400]):
        wall = 1_700_000_000_000_000_000 + 1_000_000 * n
        walls.append(wall)
        # The leader keeps its own ticks in realtime: shift them, the latest ref must be used.
        if topic.startswith("leader/"):
            msg = msgspec.structs.replace(msg, tick=msg.tick + 1000)  # type: ignore[type-var]
        rec.add(decode_sample(topic, encode(msg), wall))
    rec.finish("test")
    log = read_log(tmp_path / "rt.mcap")
    assert log.metadata["swarm.recording"]["log_time"] == "wall_time_ns"
    wire = [m for m in log.messages if not m.topic.startswith("/")]
    assert [m.log_time for m in wire] == walls
    assert all(m.publish_time == m.log_time for m in wire)
    track = [m.json() for m in log.messages if m.topic == "/plot/tracking"]
    assert track and all("e_1" in t and "e_2" in t for t in track)
    assert "realtime" in describe(tmp_path / "rt.mcap")


def config_of_text(path: Path) -> Any:
    import tomllib

    from swarm.config.model import parse_config

    return parse_config(tomllib.loads(path.read_text()))


def test_info_counts_an_event_it_cannot_read_instead_of_failing(tmp_path: Path,
                                                                scenario: Scenario):
    """A log of an older schema (Event.peer null before it was typed) is described, with the
    event it cannot read counted."""
    path = tmp_path / "older.mcap"
    writer = LogWriter(path)
    rec = Recording(writer, scenario.cfg, run_id="older",
                    config_text=scenario.config_path.read_bytes())
    for topic, msg in scenario.messages:
        rec.add(decode_sample(topic, encode(msg), time.time_ns()))
    cid = writer.channel("/events/robot_lost", schema_name(Event), model_schema_bytes(Event))
    for tick, peer in ((3, "null"), (5, "2")):
        writer.write(cid, tick * 10_000_000, (
            f'{{"role":"world","id":0,"tick":{tick},"t":{tick / 100},"kind":"robot_lost",'
            f'"peer":{peer},"detail":"agent liveliness token lost"}}').encode(), time.time_ns())
    rec.finish("test")
    info = describe(path)
    assert "faults, losses and rejoins: 1 (and 1 not readable as this version's Event)" in info
    assert "robot_lost robot 2" in info
