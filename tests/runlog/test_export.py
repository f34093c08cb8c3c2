"""``swarm log export --ros2``: a log as a rosbag2 that rosbags reads back as ROS 2 Jazzy's."""

from __future__ import annotations

import math
import subprocess
import time
from collections import Counter
from pathlib import Path
from typing import Any

import msgspec
import pytest
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.metadata import FileInformation, Metadata, TopicMetadata
from ruamel.yaml import YAML

from bus.ros2.messages import TYPESTORE
from runlog.logfile import LogError, LogWriter
from runlog.recording import Recording, decode_sample
from runlog.rosbag.export import MARKER_RATE, export
from runlog.rosbag.messages import link_colour
from swarm.analysis.metrics import summarize
from swarm.law.kinematics import saturate
from swarm.law.wheels import wheels_to_unicycle
from swarm.wire.codec import encode
from swarm.wire.messages import Event, EventKind, RobotState, TruePose, WheelCommand

from ..conftest import ROOT, SWARM
from .conftest import Scenario, write_log

CM = 0.01


def _read(bag: Path) -> tuple[dict[str, list[tuple[int, Any]]], dict[str, str]]:
    """Every message of the bag, deserialised with the Jazzy typestore, by topic; the types."""
    out: dict[str, list[tuple[int, Any]]] = {}
    types: dict[str, str] = {}
    with Reader(bag) as reader:
        for conn, stamp, raw in reader.messages():
            out.setdefault(conn.topic, []).append(
                (stamp, TYPESTORE.deserialize_cdr(raw, conn.msgtype)))
            types[conn.topic] = conn.msgtype
    return out, types


@pytest.fixture(scope="module")
def bag(good_log: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return export(good_log, tmp_path_factory.mktemp("bag") / "run").path


def _ticks(sc: Scenario) -> int:
    return len(sc.traj.t)


def test_every_message_deserialises_and_each_topic_has_its_count(bag: Path, scenario: Scenario):
    msgs, types = _read(bag)
    k = _ticks(scenario)
    period = round(1 / (MARKER_RATE * scenario.cfg.run.dt))
    ids, lids = scenario.traj.robot_ids.tolist(), scenario.traj.leader_ids.tolist()
    want = {"/tf": k, "/formation/markers": math.ceil(k / period), "/swarm/summary": 1}
    want |= {f"/robot{i}/pose": k for i in ids}
    want |= {f"/robot{i}/cmd_vel": k - 1 for i in ids}
    want |= {f"/leader{lid}/pose": k for lid in lids}
    assert {t: len(v) for t, v in msgs.items()} == want
    assert types["/tf"] == "tf2_msgs/msg/TFMessage"
    assert types["/formation/markers"] == "visualization_msgs/msg/MarkerArray"
    assert types["/robot1/cmd_vel"] == "geometry_msgs/msg/TwistStamped"
    assert types["/swarm/summary"] == "diagnostic_msgs/msg/DiagnosticArray"
    frames = {tf.child_frame_id for tf in msgs["/tf"][0][1].transforms}
    assert frames == {f"robot{i}" for i in ids} | {f"leader{lid}" for lid in lids}
    assert {tf.header.frame_id for _, m in msgs["/tf"] for tf in m.transforms} == {"world"}


def test_poses_are_the_logs_in_metres_and_rep_103_yaw_at_sim_time(bag: Path, good_log: Path,
                                                                  scenario: Scenario):
    from runlog.logfile import read_metadata

    base = int((read_metadata(good_log, "swarm.recording") or {})["log_time_base_ns"])
    msgs, _ = _read(bag)
    traj = scenario.traj
    for col, i in enumerate(traj.robot_ids.tolist()):
        poses = msgs[f"/robot{i}/pose"]
        for k, (stamp, m) in enumerate(poses):
            x, y, th = traj.poses[k, col]
            assert abs(m.pose.position.x - x * CM) <= 1e-9
            assert abs(m.pose.position.y - y * CM) <= 1e-9
            q = m.pose.orientation
            yaw = 2 * math.atan2(q.z, q.w)
            assert abs(math.remainder(yaw - (th + math.pi / 2), math.tau)) <= 1e-9
            assert stamp == base + round(traj.t[k] * 1e9)
            assert m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec == stamp
            assert m.header.frame_id == "world"
    tf = msgs["/tf"][-1][1].transforms
    t1 = next(t for t in tf if t.child_frame_id == "robot1").transform.translation
    assert (t1.x, t1.y) == pytest.approx(tuple(traj.poses[-1, 0, :2] * CM), abs=1e-12)


def test_cmd_vel_is_eq_2_of_the_limited_wheel_command(bag: Path, scenario: Scenario):

    cmds = [m for t, m in scenario.messages if isinstance(m, WheelCommand) and m.id == 2]
    msgs, _ = _read(bag)
    rb = scenario.cfg.robot
    got = msgs["/robot2/cmd_vel"]
    assert len(got) == len(cmds)
    for (_, tw), c in zip(got, cmds, strict=True):
        u, w = wheels_to_unicycle(saturate(c.w_left, rb.max_wheel_speed),
                                  saturate(c.w_right, rb.max_wheel_speed), rb.wheel_radius,
                                  rb.axle_length)
        assert tw.twist.linear.x == pytest.approx(u * CM, abs=1e-15)
        assert tw.twist.angular.z == pytest.approx(w, abs=1e-15)
        assert tw.header.frame_id == "robot2"


def test_markers_draw_robots_leaders_discs_and_links_by_distance(bag: Path,
                                                                 scenario: Scenario):
    msgs, _ = _read(bag)
    last = msgs["/formation/markers"][-1][1].markers
    by = Counter(m.ns for m in last)
    n, nl = len(scenario.cfg.robots), len(scenario.cfg.leaders)
    assert by == {"robots": n, "leaders": nl, "sensing": n, "links": 1}
    disc = next(m for m in last if m.ns == "sensing")
    assert {round(math.hypot(p.x, p.y), 12) for p in disc.points} == {
        round(scenario.cfg.potential.R_s * CM, 12)}
    assert disc.frame_locked and disc.header.frame_id.startswith("robot")
    links = next(m for m in last if m.ns == "links")
    assert len(links.points) == 2 * 3  # the triangle: every pair within R_s
    pot = scenario.cfg.potential
    assert link_colour(pot.r_d, pot.r_d, pot.band_halfwidth)[:2] == (0.0, 1.0)
    assert link_colour(pot.r_d + 2 * pot.band_halfwidth, pot.r_d, pot.band_halfwidth)[:2] == (
        1.0, 0.0)
    c = links.colors[0]
    p0, p1 = links.points[0], links.points[1]
    d = math.hypot(p1.x - p0.x, p1.y - p0.y) / CM
    assert (c.r, c.g) == pytest.approx(link_colour(d, pot.r_d, pot.band_halfwidth)[:2])


def test_metadata_yaml_is_the_rosbag2_format_rosbags_documents(bag: Path, scenario: Scenario):
    """The fields and version ``ros2 bag info`` reads: rosbags' own description of the
    format (its ``Metadata`` and ``TopicMetadata`` records, its latest version)."""
    meta = YAML(typ="safe").load((bag / "metadata.yaml").read_text())
    assert set(meta) == {"rosbag2_bagfile_information"}
    info = meta["rosbag2_bagfile_information"]
    assert set(info) == set(Metadata.__annotations__)
    assert info["version"] == Writer.VERSION_LATEST == 9
    assert info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == [f"{bag.name}.mcap"]
    assert (bag / info["relative_file_paths"][0]).read_bytes()[:8] == b"\x89MCAP0\r\n"
    assert [set(f) for f in info["files"]] == [set(FileInformation.__annotations__)]
    counts = 0
    for entry in info["topics_with_message_count"]:
        t = entry["topic_metadata"]
        assert set(t) == set(TopicMetadata.__annotations__)
        assert t["serialization_format"] == "cdr"
        assert t["type_description_hash"] == TYPESTORE.hash_rihs01(t["type"])
        counts += entry["message_count"]
    assert counts == info["message_count"] > 0
    custom = info["custom_data"]
    assert custom["swarm.config.toml"] == scenario.config_path.read_text()
    assert custom["swarm.mode"] == "lockstep" and float(custom["swarm.metres_per_unit"]) == CM


def test_events_and_summary_are_diagnostic_arrays(tmp_path: Path, scenario: Scenario):
    ev = [("event/world/0", Event(role="world", id=0, tick=5, t=0.05,
                                  kind=EventKind.MISSED_DEADLINE, peer=2, detail="late")),
          ("event/agent/1", Event(role="agent", id=1, tick=7, t=0.07,
                                  kind=EventKind.COLLISION, peer=3))]
    log = write_log(tmp_path / "ev.mcap", scenario, [*scenario.messages[:60], *ev,
                                                      *scenario.messages[60:]])
    msgs, _ = _read(export(log, tmp_path / "bag").path)
    got = [m.status[0] for _, m in msgs["/swarm/events"]]
    assert [(s.level, s.name, s.message, s.hardware_id) for s in got] == [
        (1, "world 0", "missed_deadline", "robot2"), (2, "agent 1", "collision", "robot3")]
    assert dict((kv.key, kv.value) for kv in got[0].values)["detail"] == "late"
    (_, summary), = msgs["/swarm/summary"]
    values = {kv.key: kv.value for kv in summary.status[0].values}
    s = summarize(scenario.traj)
    assert float(values["min_distance"]) == s.min_distance
    assert summary.status[0].level == 0


def _log_with_truth(path: Path, sc: Scenario, shift: float) -> Path:
    """The scenario with [realism] sensing: each state is a reading ``shift`` off the true
    pose, which the world logs beside it."""
    text = sc.config_path.read_text() + "\n[realism]\npose_sigma = 1.0\n"
    cfg_path = path.with_suffix(".toml")
    cfg_path.write_text(text)
    from swarm.config.model import load_config

    cfg = load_config(cfg_path)
    assert cfg.realism.plant
    writer = LogWriter(path)
    rec = Recording(writer, cfg, run_id="truth", config_text=text.encode())
    for topic, msg in sc.messages:
        if isinstance(msg, RobotState):
            true = TruePose(id=msg.id, tick=msg.tick, t=msg.t, x=msg.x, y=msg.y,
                            theta=msg.theta, u=0.0, omega=0.0, source=msg.tick)
            rec.add(decode_sample(f"robot/{msg.id}/truth", encode(true), time.time_ns()))
            msg = msgspec.structs.replace(msg, x=msg.x + shift)
        rec.add(decode_sample(topic, encode(msg), time.time_ns()))
    rec.finish("test")
    return path


def test_with_realism_the_pose_is_the_truth_and_sensed_pose_the_reading(tmp_path: Path,
                                                                        scenario: Scenario):
    msgs, _ = _read(export(_log_with_truth(tmp_path / "t.mcap", scenario, 5.0),
                           tmp_path / "bag").path)
    k = _ticks(scenario)
    for col, i in enumerate(scenario.traj.robot_ids.tolist()):
        true = msgs[f"/robot{i}/pose"]
        sensed = msgs[f"/robot{i}/sensed_pose"]
        assert len(true) == len(sensed) == k
        for row in (0, k // 2, k - 1):
            x = scenario.traj.poses[row, col, 0]
            assert abs(true[row][1].pose.position.x - x * CM) <= 1e-9
            assert abs(sensed[row][1].pose.position.x - (x + 5.0) * CM) <= 1e-9


def test_realtime_stamps_are_the_routers(tmp_path: Path, scenario: Scenario):
    from .conftest import short_config
    from .test_offline import config_of_text

    path = short_config(tmp_path / "rt.toml", mode="realtime")
    writer = LogWriter(tmp_path / "rt.mcap")
    rec = Recording(writer, config_of_text(path), run_id="rt", config_text=path.read_bytes())
    stamps: dict[tuple[str, int], int] = {}
    for n, (topic, msg) in enumerate(scenario.messages):
        router = 1_700_000_000_000_000_000 + 1_000_000 * n
        if isinstance(msg, RobotState):
            stamps[(topic, msg.tick)] = router
        # the wall clock at receipt is far off the router's stamp: the bag must take the stamp
        rec.add(decode_sample(topic, encode(msg), router + 777_000_000)._replace(stamp=router))
    rec.finish("test")
    msgs, _ = _read(export(tmp_path / "rt.mcap", tmp_path / "bag").path)
    for k, (stamp, _) in enumerate(msgs["/robot1/pose"]):
        assert stamp == stamps[("robot/1/state", k)]


def test_metres_per_unit_override(good_log: Path, tmp_path: Path, scenario: Scenario):
    out = subprocess.run([*SWARM, "log", "export", str(good_log), "--ros2", str(tmp_path / "b"),
                          "--metres-per-unit", "1"], capture_output=True, text=True,
                         cwd=ROOT, check=False)
    assert out.returncode == 0, out.stderr
    assert "wrote" in out.stdout and "/tf" in out.stdout
    msgs, _ = _read(tmp_path / "b")
    x = msgs["/robot1/pose"][-1][1].pose.position.x
    assert abs(x - scenario.traj.poses[-1, 0, 0]) <= 1e-9


def test_bad_input_is_one_line_and_writes_nothing(good_log: Path, tmp_path: Path):
    existing = tmp_path / "there"
    existing.mkdir()
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"not a log")
    unfinished = tmp_path / "unfinished.mcap"
    unfinished.write_bytes(good_log.read_bytes()[:-4096])
    for argv, says in [
        ([str(good_log), "--ros2", str(existing)], "exists already"),
        ([str(garbage), "--ros2", str(tmp_path / "g")], "not an MCAP file"),
        ([str(unfinished), "--ros2", str(tmp_path / "u")], "swarm log recover"),
        ([str(good_log), "--ros2", str(tmp_path / "no" / "such" / "dir")], "does not exist"),
    ]:
        out = subprocess.run([*SWARM, "log", "export", *argv], capture_output=True, text=True,
                             cwd=ROOT, check=False)
        assert out.returncode != 0, argv
        assert len(out.stderr.strip().splitlines()) == 1 and says in out.stderr, out.stderr
        assert "Traceback" not in out.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["there", "garbage.mcap", "unfinished.mcap"])
    out = subprocess.run([*SWARM, "log", "export", str(good_log), "--ros2", str(tmp_path / "m"),
                          "--metres-per-unit", "-1"], capture_output=True, text=True, cwd=ROOT,
                         check=False)
    assert out.returncode == 2 and "--metres-per-unit: -1 must be above 0" in out.stderr
    assert not (tmp_path / "m").exists()


def test_a_log_whose_config_names_an_unknown_unit_is_refused_in_one_line(tmp_path: Path,
                                                                         scenario: Scenario):
    text = scenario.config_path.read_text().replace('length_unit = "cm"', 'length_unit = "ell"')
    assert 'length_unit = "ell"' in text
    import tomllib

    from pydantic import BaseModel

    from swarm.config.model import parse_config

    # A log written before the config refused unknown units (an older swarm): its model is
    # built here as that version's config did, bypassing today's check.
    base = parse_config(tomllib.loads(scenario.config_path.read_text()))
    # pydantic's own copy, which validates nothing (Config.model_copy validates its update)
    cfg = BaseModel.model_copy(base, update={
        "run": base.run.model_copy(update={"length_unit": "ell"})})
    writer = LogWriter(tmp_path / "ell.mcap")
    rec = Recording(writer, cfg, run_id="ell", config_text=text.encode())
    for topic, msg in scenario.messages[:100]:
        rec.add(decode_sample(topic, encode(msg), time.time_ns()))
    rec.finish("test")
    with pytest.raises(LogError, match=r"run\.length_unit: 'ell' is not a length unit"):
        export(tmp_path / "ell.mcap", tmp_path / "bag")
    assert not (tmp_path / "bag").exists()


def test_a_damaged_log_is_refused_and_leaves_no_bag(good_log: Path, tmp_path: Path):
    data = bytearray(good_log.read_bytes())
    data[len(data) // 3] ^= 0xFF  # inside a chunk: its CRC no longer matches
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(LogError, match=r"damaged.*swarm log recover"):
        export(bad, tmp_path / "bag")
    assert not (tmp_path / "bag").exists()


def test_recover_keeps_a_cdr_channel_cdr(tmp_path: Path, scenario: Scenario):
    """A log with ROS 2 messages kept verbatim, cut short and recovered: the copy's channel is
    still CDR with its ros2msg schema, and it exports byte for byte."""
    from bus.ros2.messages import encode as cdr
    from bus.ros2.messages import twist
    from runlog.logfile import read_log
    from runlog.loginfo import recover
    from runlog.recording import RosSample

    writer = LogWriter(tmp_path / "cut.mcap")
    rec = Recording(writer, scenario.cfg, run_id="cdr",
                    config_text=scenario.config_path.read_bytes())
    ros_type = "geometry_msgs/msg/Twist"
    definition = TYPESTORE.generate_msgdef(ros_type, ros_version=2)[0].encode()
    sent = [cdr(twist(0.01 * k, -0.02 * k, ros_type), ros_type) for k in range(50)]
    for k, (topic, msg) in enumerate(scenario.messages[:400]):
        rec.add(decode_sample(topic, encode(msg), time.time_ns()))
        if k < len(sent):
            rec.add(RosSample("/robot1/cmd_vel", ros_type, definition, sent[k], time.time_ns()))
    writer.flush()  # the recorder killed here: no summary, no footer
    recover(tmp_path / "cut.mcap", tmp_path / "fixed.mcap")
    log = read_log(tmp_path / "fixed.mcap")
    ch = next(c for c in log.channels.values() if c.topic == "/robot1/cmd_vel")
    assert (ch.message_encoding, log.schemas[ch.schema_id].encoding) == ("cdr", "ros2msg")
    msgs, _ = _read(export(tmp_path / "fixed.mcap", tmp_path / "bag").path)
    assert [bytes(TYPESTORE.serialize_cdr(m, ros_type)) for _, m in msgs["/robot1/cmd_vel"]] \
        == sent
