"""Every channel of a log is one Foxglove Studio can read: the rules of its JSON-schema
reader (tests/recorder/schema_rules.py) hold for every schema in a freshly written log, and
every message validates against its channel's schema."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from msgspec import Struct

from runlog import foxglove as fg
from runlog.logfile import LogWriter, read_log
from runlog.recording import Liveliness, Recording, decode_sample
from swarm.wire.codec import decode, encode, model_schema
from swarm.wire.keys import _MODELS, Keys
from swarm.wire.messages import (
    NO_PEER,
    AgentStatus,
    Event,
    EventKind,
    Message,
    PeerCount,
    StatusCell,
    TruePose,
)

from ..conftest import ROOT
from .conftest import Scenario
from .schema_rules import foxglove_problems, validate


def _extras(sc: Scenario) -> list[tuple[str, Message]]:
    """What the synthetic run lacks: agent statuses, an event of every kind, and a true pose
    (a [realism] run's)."""
    keys = Keys("x")
    out: list[tuple[str, Message]] = [(keys.topic(keys.truth(1)), TruePose(
        id=1, tick=3, t=0.03, x=1.0, y=2.0, theta=0.5, u=10.0, omega=-0.1, source=1))]
    for i in sc.cfg.robot_ids:
        out.append((keys.topic(keys.status(i)), AgentStatus(
            id=i, zid="0123abcd", tick=10, t=0.1,
            cells=[StatusCell(cx=-1, cy=0), StatusCell(cx=0, cy=0)],
            received=[PeerCount(id=j, count=10) for j in sc.cfg.robot_ids if j != i],
            neighbours=[j for j in sc.cfg.robot_ids if j != i], malformed=0,
            missed_deadlines=0)))
    for n, kind in enumerate(EventKind):
        out.append((keys.topic(keys.event("world", 0)), Event(
            role="world", id=0, tick=n, t=n / 100, kind=kind,
            peer=1 if n % 2 else NO_PEER, detail=f"a {kind.value} event")))
    return out


@pytest.fixture(scope="module")
def full_log(scenario: Scenario, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The scenario with statuses, events, a malformed payload, an unknown key and a
    liveliness change: a channel of every schema the recorder writes."""
    path = tmp_path_factory.mktemp("full") / "full.mcap"
    writer = LogWriter(path)
    rec = Recording(writer, scenario.cfg, run_id="x",
                    config_text=scenario.config_path.read_bytes())
    rec.add(Liveliness("alive/agent/1", True, time.time_ns()))
    head, tail = scenario.messages[:600], scenario.messages[600:]
    for topic, msg in [*head, *_extras(scenario), *tail]:
        rec.add(decode_sample(topic, encode(msg), time.time_ns()))
    rec.add(decode_sample("robot/1/cmd", b'{"id": 1}', time.time_ns()))
    rec.add(decode_sample("something/else", b'{"a": 1}', time.time_ns()))
    rec.finish("test")
    return path


def test_every_schema_in_a_fresh_log_is_one_foxglove_reads(full_log: Path):
    log = read_log(full_log)
    names = {s.name for s in log.schemas.values()}
    # Every wire message, every recorder record, Foxglove's and the plots' schemas are there.
    assert names >= {f"swarm.{m.__name__}" for m in _MODELS.values()}
    assert names >= {"swarm.NeighbourSet", "swarm.Malformed", "swarm.Membership",
                     "swarm.plot.Distances", "swarm.plot.Tracking", "swarm.plot.Potential",
                     *fg.SCHEMAS}
    for sch in log.schemas.values():
        assert sch.encoding == "jsonschema"
        schema = json.loads(sch.data)
        assert foxglove_problems(schema) == [], sch.name
        assert schema["title"] == sch.name


def test_every_message_validates_against_its_channel_schema(full_log: Path):
    log = read_log(full_log)
    schemas = {s.name: json.loads(s.data) for s in log.schemas.values()}
    checked: set[str] = set()
    for m in log.messages:
        if m.schema_name:
            validate(m.json(), schemas[m.schema_name], m.topic)
            checked.add(m.schema_name)
    assert checked == set(schemas)


def test_status_and_event_fields_are_typed_lists_of_objects(full_log: Path):
    log = read_log(full_log)
    schemas = {s.name: json.loads(s.data) for s in log.schemas.values()}
    status = schemas["swarm.AgentStatus"]["properties"]
    assert status["cells"]["items"]["properties"].keys() == {"cx", "cy"}
    assert status["received"]["items"]["properties"].keys() == {"id", "count"}
    event = schemas["swarm.Event"]["properties"]
    assert event["kind"]["type"] == "string"
    assert all(k.value in event["kind"]["description"] for k in EventKind)
    assert event["peer"]["type"] == "integer"
    events = [m.json() for m in log.messages if m.topic.startswith("/events/")]
    assert {e["kind"] for e in events} == {k.value for k in EventKind}
    assert {e["peer"] for e in events} == {1, NO_PEER}


def test_an_event_without_a_peer_says_minus_one():
    ev = Event(role="agent", id=1, tick=0, t=0.0, kind=EventKind.MALFORMED)
    assert ev.peer == NO_PEER
    assert decode(Event, encode(ev), "event/agent/1").peer == NO_PEER


# -- the rules themselves: what the old schemas were, and models the codec refuses ---------

_OLD_EVENT = {"type": "object", "$defs": {"K": {"type": "string", "enum": ["a"]}},
              "properties": {"kind": {"$ref": "#/$defs/K"},
                             "peer": {"anyOf": [{"type": "integer"}, {"type": "null"}]}}}
_OLD_STATUS = {"type": "object", "properties": {
    "cells": {"type": "array", "items": {"type": "array", "prefixItems": [
        {"type": "integer"}, {"type": "integer"}], "minItems": 2, "maxItems": 2}},
    "received": {"type": "object", "additionalProperties": {"type": "integer"}}}}
_OLD_SCENE = {"type": "object", "properties": {
    "deletions": {"type": "array", "items": {"type": "object", "properties": {
        "type": {"title": "foxglove.SceneEntityDeletionType", "enum": [0, 1]}}}},
    "entities": {"type": "array", "items": {"type": "object", "properties": {
        "arrows": {"type": "array", "items": {"type": "object"}}}}}}}


def test_the_rules_catch_what_made_the_viewer_drop_channels():
    assert foxglove_problems(_OLD_EVENT) == ["$: $defs", "$.kind: $ref", "$.kind: type None",
                                             "$.peer: anyOf", "$.peer: type None"]
    assert foxglove_problems(_OLD_STATUS) == [
        "$.cells: an array of arrays", "$.received: additionalProperties {'type': 'integer'} "
        "(a map)", "$.received: an object without properties"]
    assert foxglove_problems(_OLD_SCENE) == [
        "$.deletions[].type: type None", "$.entities[].arrows[]: an object without properties"]
    # Foxglove's own enums (oneOf of numeric consts) are fine.
    assert foxglove_problems(fg.SCHEMAS[fg.SCENE_UPDATE]) == []


class _Tuple(Struct):
    cells: list[tuple[int, int]]


class _Map(Struct):
    received: dict[int, int]


class _Optional(Struct):
    peer: int | None = None


@pytest.mark.parametrize(("model", "why"), [
    (_Tuple, "prefixItems"), (_Map, "a map"), (_Optional, "anyOf")])
def test_model_schema_refuses_what_foxglove_cannot_read(model: type[Struct], why: str):
    with pytest.raises(TypeError, match=why):
        model_schema(model)


def test_vendored_schemas_are_foxglove_studios_own():
    """The three files are @foxglove/schemas 1.2.0's, as its README says (names, licence)."""
    here = ROOT / "runlog" / "foxglove_schemas"
    assert sorted(p.name for p in here.glob("*.json")) == sorted(
        f"{n}.json" for n in fg.SCHEMAS)
    assert "MIT License" in (here / "LICENSE.md").read_text()
    for name, schema in fg.SCHEMAS.items():
        assert schema["title"] == name
        assert schema["$comment"] == "Generated by https://github.com/foxglove/schemas"
