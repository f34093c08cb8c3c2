"""The bench's JSON keys cannot drift: ``report_keys.txt`` holds every key path of
``bench/results/runtime.json`` as the bench before its rewrite wrote them (``[]``: a list's
items, ``*``: a dict's keys), and each section's schema is checked against it; the names the
runs are filed under (the variants, the import sets, the tick phases) are checked too."""

from __future__ import annotations

import argparse
import dataclasses
import types
import typing
from pathlib import Path

import pytest

from bench.__main__ import header
from bench.measure import PHASES
from bench.micro import IMPORT_SETS
from bench.results import Report
from bench.sections import (
    BARE_PRIORITY,
    LOCKSTEP_RUNTIME,
    REALTIME_RUNTIME,
    REALTIME_VARIANTS,
    VARIANTS,
)

KEYS = Path(__file__).with_name("report_keys.txt")


def key_paths(tp: object, prefix: str = "") -> set[str]:
    """The key paths ``dataclasses.asdict`` + JSON give a value of type ``tp``."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        return set().union(*(key_paths(a, prefix) for a in args))
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        hints = typing.get_type_hints(tp)
        out = set()
        for f in dataclasses.fields(tp):
            path = f"{prefix}.{f.name}" if prefix else f.name
            out |= {path} | key_paths(hints[f.name], path)
        return out
    if origin is dict:
        return {f"{prefix}.*"} | key_paths(args[1], f"{prefix}.*")
    if origin in (list, tuple):
        return set().union(*(key_paths(a, prefix + "[]") for a in args if a is not Ellipsis))
    return set()


@pytest.mark.parametrize("section", [f.name for f in dataclasses.fields(Report)])
def test_each_section_keeps_its_json_keys(section: str) -> None:
    def of(paths: typing.Iterable[str]) -> list[str]:
        return sorted(p for p in paths if p == section or p.startswith((f"{section}.",
                                                                        f"{section}[")))

    assert of(key_paths(Report)) == of(KEYS.read_text().split()), (
        f"the JSON keys of {section} changed; if on purpose, update {KEYS.name}")


def test_the_headers_and_the_names_runs_are_filed_under_stay() -> None:
    h = dict(zip(("code", "machine", "commands"), header(argparse.Namespace(quick=True, load=0)),
                 strict=True))
    assert {k: sorted(v) for k, v in h.items()} == {
        "code": ["commit", "note", "uncommitted_runtime_changes"],
        "commands": ["baseline", "runtime", "this"],
        "machine": ["cpus", "load_processes", "python", "quick", "zenoh"]}
    assert list(LOCKSTEP_RUNTIME) == ["lowlatency transport ([zenoh] table)",
                                      "router of its own (swarm router, as across hosts)"]
    assert list(VARIANTS) == [
        "router of its own (swarm up before)", "direct callbacks",
        "agents as peers (poses agent to agent)", "world publishes poses",
        "world poses, 1 msg per cell", "express publishers", "lowlatency transport",
        "lowlatency + cell batches"]
    assert list(REALTIME_RUNTIME) == [
        "normal scheduling ([realtime] priority = 0)", "lowlatency transport ([zenoh] table)",
        "router of its own (swarm router, as across hosts)",
        "--insecure (no credentials, no access rules)",
        "its recorder (swarm up's default: the MCAP log and its timing)"]
    assert [*REALTIME_VARIANTS, BARE_PRIORITY] == [
        "staggered control ticks", "router of its own (swarm up before)",
        "lowlatency transport", "staggered + lowlatency",
        "at the runtime's SCHED_FIFO priority (--priority)"]
    assert list(IMPORT_SETS) == [
        "python + psutil", "+ zenoh", "+ zenoh, numpy", "+ zenoh, pydantic (one model built)",
        "+ zenoh, msgspec",
        "+ zenoh, swarm.messages (msgspec; pydantic via swarm.config)",
        "agent role imports (agents.agent)", "+ an open client session (no router)",
        "bare baseline imports (bench.bare)"]
    assert list(PHASES) == [
        "clock -> last state (world publishes)",
        "first state -> first pose (agent wakes, publishes)", "first pose -> last pose",
        "last pose -> first cmd (peer wait + control)", "first cmd -> last cmd",
        "last cmd -> next clock (world wakes, steps)", "whole tick"]
