"""Logs that are damaged or tampered with never pass as good (issue 18).

Every damaged log here is made by the test from a good one, seeded: a flipped bit in a chunk,
a message on a channel that does not exist, a cut file; and tampered lockstep logs for
``--verify``: a command deleted, duplicated, made malformed, or changed in a field other than
the wheel speeds.
"""

from __future__ import annotations

import random
import re
import subprocess
import tomllib
from collections.abc import Callable
from pathlib import Path

import msgspec
import pytest
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk

from runlog.logfile import LogMessage, LogWriter, read_log
from runlog.verify import verify_log
from swarm.config.model import parse_config
from swarm.sim.run import simulate
from swarm.wire.messages import WheelCommand
from tests.synthetic import runtime_messages

from ..conftest import swarm
from .conftest import Scenario, short_config, write_log


def _flip_a_bit_in_a_chunk(src: Path, dst: Path, seed: int) -> int:
    """A copy of ``src`` with one bit flipped inside the data of one of its middle chunks;
    returns how many messages that chunk held (from the summary's index)."""
    with open(src, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) >= 3
    rng = random.Random(seed)
    chunk = chunks[rng.randrange(1, len(chunks) - 1)]
    data = bytearray(src.read_bytes())
    # past the chunk's header (opcode, length, times, sizes, CRC, compression name) into its data
    at = chunk.chunk_start_offset + 80 + rng.randrange(chunk.chunk_length - 100)
    data[at] ^= 1 << rng.randrange(8)
    dst.write_bytes(bytes(data))
    return _messages_in_chunk(src, chunk.chunk_start_offset)


def _messages_in_chunk(path: Path, offset: int) -> int:
    """The Message records of the (intact) chunk at ``offset``, counted by the mcap library."""
    with open(path, "rb") as f:
        f.seek(offset)
        chunk = next(iter(StreamReader(f, skip_magic=True, emit_chunks=True).records))
    assert isinstance(chunk, Chunk)
    return sum(isinstance(r, Message) for r in breakup_chunk(chunk))


@pytest.fixture(scope="module")
def flipped(good_log: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    path = tmp_path_factory.mktemp("flip") / "flipped.mcap"
    return path, _flip_a_bit_in_a_chunk(good_log, path, seed=18)


def test_a_flipped_bit_is_found_and_named(good_log: Path, flipped: tuple[Path, int]):
    path, held = flipped
    good, bad = read_log(good_log), read_log(path)
    assert good.finished and not good.damage
    assert not bad.finished and bad.footer and len(bad.damage) == 1
    d = bad.damage[0]
    assert d.what.startswith("damaged chunk") and d.messages == held > 0
    assert sum(d.channels.values()) == held and d.start_time is not None
    assert bad.message_count == good.message_count - held  # everything else was read
    # the mcap library's own CRC-validating reader refuses the file too
    with open(path, "rb") as f, pytest.raises(Exception, match=r"(?i)crc|zstd"):
        for _ in make_reader(f, validate_crcs=True).iter_messages():
            pass


def test_log_info_never_calls_a_damaged_log_finished(flipped: tuple[Path, int]):
    path, held = flipped
    out = swarm("log", "info", str(path))
    assert out.returncode == 0, out.stderr
    assert "finished: yes" not in out.stdout
    assert "finished: NO, DAMAGED: 1 damaged part(s)" in out.stdout
    assert f"{held:,} messages lost" in out.stdout


def test_recover_salvages_around_a_damaged_chunk_and_says_what_it_dropped(
        good_log: Path, flipped: tuple[Path, int], tmp_path: Path):
    path, held = flipped
    out = swarm("log", "recover", str(path), str(tmp_path / "fixed.mcap"))
    assert out.returncode == 0, out.stderr
    good = read_log(good_log)
    assert "damaged, 1 part(s) dropped" in out.stdout and "finished already" not in out.stdout
    assert "dropped: damaged chunk" in out.stdout and f"{held:,} messages lost" in out.stdout
    fixed = read_log(tmp_path / "fixed.mcap")
    assert fixed.finished
    wire = {t: n for t, n in good.counts.items()}
    kept = fixed.counts
    assert sum(kept[t] for t in wire) == good.message_count - held
    assert fixed.metadata["swarm.recovery"]["messages_lost"] == str(held)
    with open(tmp_path / "fixed.mcap", "rb") as f:  # the copy is whole, CRCs and all
        assert sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages()) > 0


@pytest.mark.parametrize("tool", [["log", "plot"], ["replay", "--speed", "0"],
                                  ["replay", "--verify"]])
def test_plot_and_replay_refuse_a_damaged_log_in_one_line(flipped: tuple[Path, int],
                                                          tmp_path: Path, tool: list[str]):
    path, _ = flipped
    args = [tool[0], *tool[1:2], str(path), *tool[2:]] if tool[0] == "log" else \
        [tool[0], str(path), *tool[1:]]
    if tool[0] == "log":
        args += ["-o", str(tmp_path / "plots")]
    out = swarm(*args)
    assert out.returncode == 1, out.stdout
    assert out.stderr.startswith("error: ") and out.stderr.strip().count("\n") == 0
    assert "damaged" in out.stderr and "swarm log recover" in out.stderr
    assert "Traceback" not in out.stderr


def test_a_message_on_an_unknown_channel_is_skipped_not_fatal(good_log: Path, tmp_path: Path):
    src = read_log(good_log)

    path = _rewrite(good_log, tmp_path / "stray.mcap", lambda msgs: msgs, stray_at=500)
    log = read_log(path)
    assert [d.what for d in log.damage] == ["message on unknown channel 13824"]
    assert log.message_count == src.message_count and not log.finished
    out = swarm("log", "recover", str(path), str(tmp_path / "fixed.mcap"))
    assert out.returncode == 0, out.stderr
    assert "dropped: message on unknown channel 13824" in out.stdout
    assert read_log(tmp_path / "fixed.mcap").message_count == src.message_count


def _rewrite(src: Path, dst: Path, edit: Callable[[list[LogMessage]], list[LogMessage]],
             stray_at: int | None = None) -> Path:
    """``src``'s records into a new finished log, its messages passed through ``edit``
    (and, with ``stray_at``, one message on channel 13824, which no channel record names)."""
    log = read_log(src)
    writer = LogWriter(dst, chunk_size=1 << 14)
    for name, data in log.metadata.items():
        writer.metadata(name, data)
    for att in log.attachments:
        writer.attachment(att.name, att.media_type, att.data, att.log_time)
    schemas = {s.name: s.data for s in log.schemas.values()}
    for n, m in enumerate(edit(list(log.messages))):
        if n == stray_at:
            writer.write(13824, m.log_time, m.data, m.publish_time)
        cid = writer.channel(m.topic, m.schema_name, schemas.get(m.schema_name))
        writer.write(cid, m.log_time, m.data, m.publish_time)
    writer.finish()
    return dst


def _commands(msgs: list[LogMessage], robot: int) -> list[int]:
    return [n for n, m in enumerate(msgs) if m.topic == f"robot/{robot}/cmd"]


def _verify(path: Path) -> subprocess.CompletedProcess[str]:
    return swarm("replay", str(path), "--verify")


def test_verify_finds_a_deleted_command(good_log: Path, tmp_path: Path, scenario: Scenario):
    def delete(msgs: list[LogMessage]) -> list[LogMessage]:
        del msgs[_commands(msgs, 3)[40]]
        return msgs

    path = _rewrite(good_log, tmp_path / "deleted.mcap", delete)
    res = verify_log(read_log(path), scenario.cfg)
    assert [(d.robot, d.tick, d.kind) for d in res.divergences] == [(3, 40, "missing")]
    out = _verify(path)
    assert out.returncode == 1 and "robot 3, tick 40: command missing" in out.stdout


def test_verify_finds_a_duplicated_command(good_log: Path, tmp_path: Path):
    def duplicate(msgs: list[LogMessage]) -> list[LogMessage]:
        n = _commands(msgs, 1)[12]
        return [*msgs[:n + 1], msgs[n], *msgs[n + 1:]]

    out = _verify(_rewrite(good_log, tmp_path / "dup.mcap", duplicate))
    assert out.returncode == 1
    assert "robot 1, tick 12: command duplicated: 2 commands, 2 identical" in out.stdout


def test_verify_finds_a_malformed_command(good_log: Path, tmp_path: Path):
    def nan(msgs: list[LogMessage]) -> list[LogMessage]:
        n = _commands(msgs, 2)[99]
        m = msgs[n]
        body = msgspec.json.decode(m.data)
        text = msgspec.json.encode(body).replace(
            msgspec.json.encode(body["u"]), b'"NaN"', 1)
        msgs[n] = LogMessage(m.topic, m.schema_name, m.log_time, m.publish_time, m.sequence,
                             text)
        return msgs

    out = _verify(_rewrite(good_log, tmp_path / "nan.mcap", nan))
    assert out.returncode == 1
    assert "robot 2, tick 99: command malformed" in out.stdout


@pytest.mark.parametrize(("field", "value"), [("theta_d", 0.125), ("neighbours", [1]),
                                              ("collision", True), ("t", 123.0)])
def test_verify_compares_every_field(good_log: Path, tmp_path: Path, scenario: Scenario,
                                     field: str, value: object):
    def change(msgs: list[LogMessage]) -> list[LogMessage]:
        n = _commands(msgs, 2)[30]
        m = msgs[n]
        cmd = msgspec.json.decode(m.data, type=WheelCommand)
        data = msgspec.json.encode(msgspec.structs.replace(cmd, **{field: value}))
        msgs[n] = LogMessage(m.topic, m.schema_name, m.log_time, m.publish_time, m.sequence,
                             data)
        return msgs

    path = _rewrite(good_log, tmp_path / f"{field}.mcap", change)
    res = verify_log(read_log(path), scenario.cfg)
    assert [(d.robot, d.tick, d.kind) for d in res.divergences] == [(2, 30, "differs")]
    assert res.divergences[0].detail.startswith(f"{field} recomputed ")


def test_verify_of_a_cut_log_says_what_it_checked_and_fails(good_log: Path, tmp_path: Path,
                                                            scenario: Scenario):
    data = good_log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 40 // 100])
    out = _verify(cut)
    assert out.returncode == 3, out.stdout + out.stderr
    assert out.stdout.startswith("INCOMPLETE: the log does not hold the whole run")
    assert f"of {scenario.cfg.steps}" in out.stdout and "match" in out.stdout
    assert "all " not in out.stdout


# -- realtime verify ------------------------------------------------------------------------

@pytest.mark.slow  # a real `swarm up` process tree
def test_a_real_realtime_run_verifies_from_the_inputs_its_commands_record(tmp_path: Path):
    """`swarm up` in realtime (real processes, real Zenoh), then --verify of its log: every
    command recomputed from the state, poses and reference it says it used."""
    cfg = short_config(tmp_path / "rt.toml", duration=4.0, mode="realtime")
    up = swarm("up", str(cfg), "--out", str(tmp_path / "run"), "--no-progress")
    assert up.returncode == 0, up.stdout[-2000:] + up.stderr[-2000:]
    log = tmp_path / "run" / "log.mcap"
    readout = read_log(log)
    cmds = [m for m in readout.messages if m.topic.endswith("/cmd")]
    assert len(cmds) > 100
    # Its timing: in swarm up's output, in the log (a channel, the end metadata), in log info
    # and as a plot.
    timing = re.search(r"^realtime timing: (\d+) commands, state -> command p50 [\d.]+ ms, "
                       r"p99 [\d.]+ ms", up.stdout, re.M)
    assert timing is not None and int(timing.group(1)) == len(cmds), up.stdout
    assert len(re.findall(r"^  robot \d: \d+ commands at [\d.]+ Hz", up.stdout, re.M)) == 3
    assert readout.counts["/timing/commands"] == len(cmds)
    assert readout.metadata["swarm.timing"]["commands"] == str(len(cmds))
    assert timing.group(0) in swarm("log", "info", str(log)).stdout
    # ... timed on the router's stamps (each wire message's publish_time), not on when the
    # recorder got round to them (log_time): every command's latency is its publish_time
    # less its state's.
    wire = [m for m in readout.messages if m.topic.startswith("robot/")]
    assert all(m.publish_time != m.log_time for m in wire)
    state_at = {(int(m.topic.split("/")[1]), msgspec.json.decode(m.data)["tick"]): m.publish_time
                for m in readout.messages if m.topic.endswith("/state")}
    cmd_at = {(int(m.topic.split("/")[1]), msgspec.json.decode(m.data)["tick"]): m.publish_time
              for m in cmds}
    timed = [msgspec.json.decode(m.data) for m in readout.messages
             if m.topic == "/timing/commands"]
    answered = [tm for tm in timed if tm["latency_ms"] >= 0]
    assert len(answered) >= 0.95 * len(cmds)
    for tm in answered:
        key = (tm["id"], tm["tick"])
        assert tm["latency_ms"] == pytest.approx((cmd_at[key] - state_at[key]) / 1e6, abs=1e-9)
    plots = swarm("log", "plot", str(log), "-o", str(tmp_path / "plots"))
    assert plots.returncode == 0 and (tmp_path / "plots" / "timing.png").stat().st_size > 0
    stale = [c for c in (msgspec.json.decode(m.data, type=WheelCommand) for m in cmds)
             if c.neighbour_ticks and min(c.neighbour_ticks) < c.tick]
    assert stale, "realtime commands use the latest poses, not all of their own tick"
    out = _verify(log)
    assert out.returncode in (0, 3), out.stdout + out.stderr
    if out.returncode == 3:  # the recorder may have lost a realtime input: said, not hidden
        assert out.stdout.startswith("UNVERIFIABLE: ")
    assert " match" in out.stdout and "DIVERGENCE" not in out.stdout
    checked = int(re.search(r"(\d+) (commands|others)", out.stdout).group(1))  # type: ignore
    assert checked >= 0.95 * len(cmds)

    # One field of one command changed: found, as in lockstep.
    def change(msgs: list[LogMessage]) -> list[LogMessage]:
        n = [k for k, m in enumerate(msgs) if m.topic == "robot/2/cmd"][20]
        m = msgs[n]
        cmd = msgspec.json.decode(m.data, type=WheelCommand)
        data = msgspec.json.encode(msgspec.structs.replace(cmd, u=cmd.u + 1.0))
        msgs[n] = LogMessage(m.topic, m.schema_name, m.log_time, m.publish_time, m.sequence,
                             data)
        return msgs

    bad = _verify(_rewrite(log, tmp_path / "changed.mcap", change))
    assert bad.returncode == 1 and "command differs: u recomputed" in bad.stdout


def test_realtime_verify_calls_a_command_with_unlogged_inputs_unverifiable(tmp_path: Path):
    """The inputs a command names are gone from the log: never a match, exit 3."""
    cfg_path = short_config(tmp_path / "rt.toml", duration=1.5, mode="realtime")
    cfg = parse_config(tomllib.loads(cfg_path.read_text()))
    traj = simulate(cfg)
    sc = Scenario(cfg_path, cfg, traj, list(runtime_messages(traj)))
    good = write_log(tmp_path / "rt.mcap", sc)
    ok = _verify(good)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert "realtime: each from the inputs it records" in ok.stdout

    def drop_a_pose(msgs: list[LogMessage]) -> list[LogMessage]:
        n = [k for k, m in enumerate(msgs) if m.topic.startswith("pose/")
             and m.topic.endswith("/3")][50]
        return msgs[:n] + msgs[n + 1:]

    out = _verify(_rewrite(good, tmp_path / "gone.mcap", drop_a_pose))
    assert out.returncode == 3, out.stdout + out.stderr
    assert out.stdout.startswith("UNVERIFIABLE: 2 commands' inputs are not all in the log")
    assert "the pose of robot 3 at tick 50 is not in the log" in out.stdout
