"""The role command line is spelled once: what :meth:`RoleArgs.argv` writes, the parser
:meth:`RoleArgs.add_arguments` builds reads back as the same arguments."""

from __future__ import annotations

import argparse
import signal

import pytest

from bus.cmdline import RoleArgs
from swarm.config.argtypes import run_id


def _parse(argv: list[str], first: str = "config", **kw: object) -> RoleArgs:
    p = argparse.ArgumentParser()
    RoleArgs.add_arguments(p, first=first, **kw)  # type: ignore[arg-type]
    return RoleArgs.of(p.parse_args(argv), first)


@pytest.mark.parametrize("args", [
    RoleArgs(endpoint="tcp/127.0.0.1:7447", run_id="lab1", input="run/config.toml"),
    RoleArgs(endpoint="tls/10.0.0.5:7447", run_id="r-2", id=3, input="c.toml", parent_pid=4242,
             death_signal=signal.SIGTERM, zenoh_config_file="z.json5",
             credentials="secrets/agent-3.json", certs="certs", connect_timeout=12.5,
             config_sha256="ab" * 32),
    RoleArgs(endpoint="tcp/127.0.0.1:1", run_id="x", input="c.toml", router="roles/router.json",
             parent_pid=1, death_signal=signal.SIGKILL),
], ids=["least", "client", "router"])
def test_a_role_command_line_parses_back_into_its_arguments(args: RoleArgs) -> None:
    assert _parse(args.argv(), session=True, run_id_type=run_id) == args


def test_without_the_session_options_the_bare_line_parses_back_too() -> None:
    echo = RoleArgs(endpoint="tcp/127.0.0.1:7447", run_id="-", input="-")
    assert _parse(echo.argv(), first="plan") == echo
    with pytest.raises(SystemExit):  # the bare baseline has no session options to take
        _parse(RoleArgs(endpoint="e", run_id="r", certs="d").argv(), first="plan")


def test_an_unknown_death_signal_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        _parse(["c", "--connect", "e", "--run-id", "r", "--death-signal", "SIGNOPE"])
    assert "unknown signal 'SIGNOPE'" in capsys.readouterr().err
