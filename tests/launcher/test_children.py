"""How ``swarm up`` reads a failed role's own account of why it ended: one reading of the
end of its log, for the line in the failure message and the lines listed under it."""

from __future__ import annotations

from pathlib import Path

from launcher.children import error_lines


def test_a_roles_error_and_exception_lines_are_read_from_the_end_of_its_log(tmp_path: Path):
    log = tmp_path / "agent-3.log"
    log.write_text("\n".join([
        "error: an old problem, before the tail",
        "x" * 9000,  # the tail that is read ends in it
        "note: agent 3: SCHED_FIFO refused",
        "error: agent 3: robot 3 has no pose",
        "Traceback (most recent call last):",
        '  File "agents/agent.py", line 1, in <module>',
        "zenoh.ZError: session closed",
        "  error: indented",
        "",
    ]))
    said = error_lines(log)
    assert said == ["error: agent 3: robot 3 has no pose", "zenoh.ZError: session closed",
                    "error: indented"]
    assert error_lines(log, at_most=1) == said[-1:]


def test_a_role_that_wrote_nothing_or_no_log_says_nothing(tmp_path: Path):
    (tmp_path / "quiet.log").write_text("started\nstopped\n")
    assert error_lines(tmp_path / "quiet.log") == []
    assert error_lines(tmp_path / "missing.log") == []
