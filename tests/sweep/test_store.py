"""The sweep's directory: rows kept whole as they finish, a torn row cut off, another sweep's
directory refused, the final table in the sweep's order whatever order the rows came in."""

from __future__ import annotations

from pathlib import Path

import pytest

from sweep.grid import SweepError
from sweep.store import SweepStore

HEADER = ["formation.k_a", "seed", "band_width", "start"]
KEYS = [("0.5", "0"), ("0.5", "1"), ("1", "0"), ("1", "1")]


def _row(key: tuple[str, ...]) -> list[str]:
    return [*key, f"{float(key[0]) * 3 + int(key[1])!r}", "[0, 125, 0]"]


def _store(out: Path, config: bytes = b"[run]\n", keys: list[tuple[str, ...]] = KEYS
           ) -> SweepStore:
    return SweepStore(out, config, HEADER, keys)


def test_rows_in_any_order_give_the_sweeps_order(tmp_path: Path) -> None:
    out = tmp_path / "s"
    with _store(out) as st:
        for key in reversed(KEYS):
            st.add(_row(key))
        assert list(st.todo()) == []
        st.finish()
    lines = (out / "sweep.csv").read_text().splitlines()
    assert lines[0] == ",".join(HEADER)
    assert [tuple(line.split(",")[:2]) for line in lines[1:]] == KEYS
    assert lines[1].endswith(',"[0, 125, 0]"')  # a cell with a comma, quoted


def test_a_resumed_store_skips_what_is_done_and_cuts_a_torn_row(tmp_path: Path) -> None:
    out = tmp_path / "s"
    with _store(out) as st:
        st.add(_row(KEYS[2]))
        st.add(_row(KEYS[0]))
    table = out / "sweep.csv"
    whole = table.read_bytes()
    table.write_bytes(whole + b"0.5,1,2.")  # a row cut off mid-write
    with _store(out) as st:
        assert table.read_bytes() == whole
        assert list(st.todo()) == [1, 3]
        st.add(_row(KEYS[1]))
        st.add(_row(KEYS[3]))
        st.finish()
    ref = tmp_path / "ref"
    with _store(ref) as st:
        for key in KEYS:
            st.add(_row(key))
        st.finish()
    assert table.read_bytes() == (ref / "sweep.csv").read_bytes()


@pytest.mark.parametrize(("config", "keys", "what"), [
    (b"[run]\nseed = 1\n", KEYS, "another config"),
    (b"[run]\n", KEYS[:3], "other points or columns"),
])
def test_another_sweeps_directory_is_refused_untouched(
        tmp_path: Path, config: bytes, keys: list[tuple[str, ...]], what: str) -> None:
    out = tmp_path / "s"
    with _store(out) as st:
        st.add(_row(KEYS[0]))
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(SweepError, match=f"holds another sweep \\({what}\\)"):
        _store(out, config, keys).__enter__()
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_directory_of_something_else_or_nowhere_is_refused(tmp_path: Path) -> None:
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    with pytest.raises(SweepError, match="not empty and holds no sweep"):
        _store(tmp_path / "busy").check()
    with pytest.raises(SweepError, match="does not exist"):
        _store(tmp_path / "no" / "such").check()
    assert not (tmp_path / "no").exists()


def test_two_sweeps_do_not_write_one_directory_at_once(tmp_path: Path) -> None:
    out = tmp_path / "s"
    with _store(out), pytest.raises(SweepError, match="another sweep is writing it"):
        _store(out).__enter__()
