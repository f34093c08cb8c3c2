"""The key space's table (swarm.wire.keys.ROUTES): one route per topic, its keys built and
parsed alike, and the table the module's docstring shows."""

from __future__ import annotations

import pytest

from swarm.wire import keys
from swarm.wire.keys import ROUTES, TOPICS, Key, Kind, Names, Route, parse


def test_every_topic_but_the_tokens_has_exactly_one_route() -> None:
    kinds = [r.kind for r in ROUTES]
    assert sorted(kinds) == sorted(set(Kind) - {Kind.ALIVE})


@pytest.mark.parametrize("route", [r for r in ROUTES if r.kind is not Kind.EVENT],
                         ids=lambda r: r.kind.value)
def test_a_routes_key_parses_back_to_its_kind_id_and_message(route: Route) -> None:
    """``Keys.of`` (what the access rules are built from) and the parser agree."""
    key = TOPICS.of(route.kind, 7)
    if route.kind is Kind.POSE:
        assert key == TOPICS.poses_of(7)  # robot 7's poses in any cell
        key = TOPICS.pose((2, -3), 7)
    want = None if route.names is Names.NOTHING else 7
    parsed = parse(key)
    assert parsed == Key(route.kind, want, cell=(2, -3) if route.kind is Kind.POSE else None)
    assert parsed.model is route.message


def test_the_docstring_table_is_the_routes() -> None:
    doc = keys.__doc__ or ""
    rows = [line for line in doc.splitlines() if line.startswith(("robot/", "pose/", "leader/",
                                                                    "world/", "status/",
                                                                    "event/"))]
    assert [row.split()[1] for row in rows] == [r.message.__name__ for r in ROUTES]
    assert "robot/<i>/cmd       WheelCommand  agent (own)       world (any)" in doc
