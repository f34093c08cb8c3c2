"""What ``swarm log info`` and ``swarm log recover`` say of a log that was spliced, stripped
of its summary or given a chunk twice, and where recover may write (issue 28, findings 6, 7).

Each altered log is made by the test from a good one, with the mcap library's own reader
finding the records to alter.
"""

from __future__ import annotations

import os
import resource
import signal
import struct
import subprocess
import zlib
from pathlib import Path

from mcap.data_stream import RecordBuilder
from mcap.reader import FOOTER_SIZE, make_reader
from mcap.records import DataEnd, Footer
from mcap.stream_reader import MAGIC_SIZE, StreamReader
from mcap.writer import Writer

from runlog.logfile import read_log

from ..conftest import swarm


def _swarm(*args: str, fsize: int | None = None) -> subprocess.CompletedProcess[str]:
    def limit() -> None:  # a disk that fills: writes past fsize bytes fail with EFBIG
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (fsize, fsize))  # type: ignore[arg-type]

    return swarm(*args, preexec_fn=None if fsize is None else limit)


def _info(path: Path) -> str:
    done = _swarm("log", "info", str(path))
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_bytes_after_the_footer_are_named(good_log: Path, tmp_path: Path) -> None:
    data = good_log.read_bytes()
    for extra, name in ((b"\x01", "one.mcap"), (data, "twice.mcap")):  # a splice, `cat log log`
        path = tmp_path / name
        path.write_bytes(data + extra)
        log = read_log(path)
        assert not log.finished
        assert [d.what for d in log.damage] == [
            f"{len(extra):,} bytes after the footer (not part of the log: something appended "
            "to it?)"]
        info = _info(path)
        assert "finished: NO, DAMAGED" in info and "bytes after the footer" in info
        assert log.counts == read_log(good_log).counts


def _without_summary(src: Path, dst: Path) -> None:
    """``src``'s data section (to its DataEnd) and a footer naming no summary, as a writer
    that wrote none would leave it."""
    with open(src, "rb") as f:
        end = next(f.tell() for rec in StreamReader(f, emit_chunks=True).records
                   if isinstance(rec, DataEnd))
    b = RecordBuilder()
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(b)
    data = src.read_bytes()
    dst.write_bytes(data[:end] + bytes(b.end()) + data[:MAGIC_SIZE])  # the magic ends it too


def test_a_log_without_its_summary_says_so(good_log: Path, tmp_path: Path) -> None:
    path = tmp_path / "nosummary.mcap"
    _without_summary(good_log, path)
    log = read_log(path)
    assert log.footer and not log.summary and log.finished
    assert "finished: yes, but it has no summary section" in _info(path)
    assert "summary and footer present" in _info(good_log)


def _with_a_chunk_twice(src: Path, dst: Path) -> None:
    """``src`` with one middle chunk (and its message indexes) written twice, as a writer
    that repeated it would leave the file: the footer's offsets and CRC made to match."""
    with open(src, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    c = chunks[len(chunks) // 2]
    data = src.read_bytes()
    end = c.chunk_start_offset + c.chunk_length + c.message_index_length
    body = data[:end] + data[c.chunk_start_offset:end] + data[end:-FOOTER_SIZE - MAGIC_SIZE]
    start, offsets, _ = struct.unpack_from("<QQI", data, len(data) - MAGIC_SIZE - 20)
    grown = end - c.chunk_start_offset
    head = data[-FOOTER_SIZE - MAGIC_SIZE:-MAGIC_SIZE - 20]  # the footer's opcode and length
    fields = struct.pack("<QQ", start + grown, offsets + grown)
    crc = zlib.crc32(body[start + grown:] + head + fields)
    dst.write_bytes(body + head + fields + struct.pack("<I", crc) + data[:MAGIC_SIZE])


def test_a_repeated_chunk_is_named_read_once_and_dropped_by_recover(good_log: Path,
                                                                    tmp_path: Path) -> None:
    path = tmp_path / "dup.mcap"
    _with_a_chunk_twice(good_log, path)
    good, dup = read_log(good_log), read_log(path)
    assert dup.counts == good.counts  # the repeat's messages are not counted again
    d, = dup.damage
    assert d.what.startswith("a repeat of the chunk at byte ") and d.repeated > 0
    assert not dup.finished
    info = _info(path)
    assert "messages repeated, read once" in info and "finished: NO, DAMAGED" in info
    fixed = tmp_path / "fixed.mcap"
    out = _swarm("log", "recover", str(path), str(fixed))
    assert out.returncode == 0, out.stderr
    assert "dropped: a repeat of the chunk" in out.stdout
    again = read_log(fixed)
    assert again.finished and again.counts == good.counts


def test_recover_never_replaces_a_file(good_log: Path, tmp_path: Path) -> None:
    other = tmp_path / "existing.txt"
    other.write_text("keep me\n")
    out = _swarm("log", "recover", str(good_log), str(other))
    assert out.returncode == 1 and "Traceback" not in out.stderr
    assert out.stderr.startswith(f"error: {other}: exists") and len(out.stderr.splitlines()) == 1
    assert other.read_text() == "keep me\n"
    same = _swarm("log", "recover", str(good_log), str(good_log))
    assert same.returncode == 1 and "is the input" in same.stderr
    nowhere = _swarm("log", "recover", str(good_log), str(tmp_path / "no" / "x.mcap"))
    assert nowhere.returncode == 1 and "does not exist" in nowhere.stderr


def test_recover_onto_a_full_disk_leaves_no_partial_file(good_log: Path, tmp_path: Path) -> None:
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    done = _swarm("log", "recover", str(good_log), str(out_dir / "fixed.mcap"),
                  fsize=os.path.getsize(good_log) // 2)
    assert done.returncode == 1, done.stdout + done.stderr
    assert "cannot write" in done.stderr and "Traceback" not in done.stderr
    assert list(out_dir.iterdir()) == []


def test_replay_of_another_programs_mcap_is_one_error_line(tmp_path: Path) -> None:
    path = tmp_path / "foreign.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="", library="someone else")
        sid = w.register_schema("Odom", "jsonschema", b"{}")
        for topic in ("/odom", "camera/image"):
            cid = w.register_channel(topic, "json", sid)
            for k in range(3):
                w.add_message(cid, k, b"{}", k)
        w.finish()
    done = _swarm("replay", str(path), "--speed", "0")
    assert done.returncode == 1, done.stdout + done.stderr
    assert done.stderr == (f"error: {path}: no swarm wire messages to replay (its 6 messages are "
                           "on other topics): not a log `swarm recorder` wrote?\n")
