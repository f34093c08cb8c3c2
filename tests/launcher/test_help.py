"""Help a user can read: every `swarm` subcommand says what it does in one line, every
argument and option says what it takes (a quantity with its unit), and no developer
docstring shows.

The parsers are the real ones: the `swarm` parser itself, and for the roles' commands the
parser each role's ``main`` builds (caught as it parses ``--help``); the log tools' (`swarm
log info|recover|plot`) are checked one by one.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import pytest

import agents.agent
import leader.leader
import recorder.live
import recorder.recorder
import simworld.world
from launcher.cli import _parser

_ROLE_MAINS: dict[str, Callable[[Sequence[str] | None], int]] = {
    "world": simworld.world.main, "leader": leader.leader.main, "agent": agents.agent.main,
    "recorder": recorder.recorder.main, "live": recorder.live.main}

_UNITS = {
    ("gen", "--duration"): "simulated seconds",
    ("gen", "--spacing"): "cm",
    ("gen", "--gap"): "cm",
    ("up", "--startup-timeout"): "seconds",
    ("world", "--startup-timeout"): "seconds",
    ("world", "--connect-timeout"): "seconds",
    ("agent", "--connect-timeout"): "seconds",
    ("replay", "--wait-timeout"): "seconds",
}
"""Options taking a quantity, and the unit their help must name."""


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    top = _parser()
    (sub,) = [a for a in top._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def _role_parser(name: str, monkeypatch: pytest.MonkeyPatch) -> argparse.ArgumentParser:
    """The parser ``swarm <name>`` builds, caught when it parses ``--help``."""
    caught: list[argparse.ArgumentParser] = []

    def catch(self: argparse.ArgumentParser, *args: object, **kw: object) -> None:
        caught.append(self)
        raise SystemExit(0)

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", catch)
    with pytest.raises(SystemExit):
        _ROLE_MAINS[name](["--help"])
    return caught[0]


def _parsers(monkeypatch: pytest.MonkeyPatch) -> Iterator[tuple[str, argparse.ArgumentParser]]:
    for name, sp in _subcommands().items():
        if name in _ROLE_MAINS:
            yield name, _role_parser(name, monkeypatch)
        elif name == "log":
            (tools,) = [a for a in sp._actions if isinstance(a, argparse._SubParsersAction)]
            yield from ((f"log {tool}", p) for tool, p in tools.choices.items())
        else:
            yield name, sp


def test_the_top_level_describes_the_program_not_its_code() -> None:
    text = _parser().format_help()
    assert "``" not in text and "plain functions" not in text, text
    assert "robot swarm" in _parser().description  # type: ignore[operator]


def test_every_subcommand_has_a_one_line_description() -> None:
    (sub,) = [a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction)]
    for choice in sub._choices_actions:
        assert choice.help and "\n" not in choice.help, choice.dest


def test_every_argument_and_option_has_help(monkeypatch: pytest.MonkeyPatch) -> None:
    missing = [f"swarm {name} {a.dest if not a.option_strings else a.option_strings[-1]}"
               for name, p in _parsers(monkeypatch) for a in p._actions
               if a.help != argparse.SUPPRESS and not a.help]
    assert not missing, missing


def test_every_description_is_for_a_user(monkeypatch: pytest.MonkeyPatch) -> None:
    for name, p in _parsers(monkeypatch):
        assert p.description and "``" not in p.format_help(), name


@pytest.mark.parametrize(("command", "option"), list(_UNITS))
def test_a_quantity_names_its_unit(monkeypatch: pytest.MonkeyPatch, command: str,
                                   option: str) -> None:
    p = dict(_parsers(monkeypatch))[command]
    (action,) = [a for a in p._actions if option in a.option_strings]
    assert action.help and _UNITS[command, option] in action.help, action.help


@pytest.mark.parametrize("role", ["world", "leader"])
def test_the_id_of_a_single_role_is_not_described_as_a_robot(
        monkeypatch: pytest.MonkeyPatch, role: str) -> None:
    (action,) = [a for a in _role_parser(role, monkeypatch)._actions
                 if "--id" in a.option_strings]
    assert action.help and "agent" not in action.help and "robot" not in action.help


def test_an_agent_id_is_its_robot(monkeypatch: pytest.MonkeyPatch) -> None:
    (action,) = [a for a in _role_parser("agent", monkeypatch)._actions
                 if "--id" in a.option_strings]
    assert action.help and "robot" in action.help


def test_every_command_and_option_is_in_the_documentation(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Each subcommand and each option its --help lists appears in README.md or a page of
    docs/ (the README's tables link every page)."""
    root = Path(__file__).resolve().parents[2]
    text = "\n".join(p.read_text() for p in [root / "README.md", *root.glob("docs/*.md")])
    missing = [f"swarm {name}" for name in _subcommands() if f"swarm {name}" not in text]
    for name, p in _parsers(monkeypatch):
        for action in p._actions:
            if action.help == argparse.SUPPRESS or action.dest == "help":
                continue
            if action.option_strings and not any(o in text for o in action.option_strings):
                missing.append(f"swarm {name} {action.option_strings[-1]}")
    assert not missing, "not in README.md nor docs/: " + "; ".join(missing)
