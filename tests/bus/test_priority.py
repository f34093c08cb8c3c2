"""The tick path's SCHED_FIFO (bus.priority): applied to every thread, or a one-line reason."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from bus import priority
from bus.priority import realtime_priority

pytestmark = pytest.mark.skipif(not hasattr(os, "sched_getscheduler"), reason="Linux only")


def test_zero_leaves_the_scheduling_alone():
    before = os.sched_getscheduler(0)
    assert realtime_priority(0) is None
    assert os.sched_getscheduler(0) == before


def test_every_thread_old_and_new_gets_the_policy_or_the_reason_is_given():
    # In a child process: the policy must not leak into the test process.
    code = textwrap.dedent("""
        import json, os, threading
        from bus.priority import realtime_priority
        def policy():
            return [os.sched_getscheduler(0), os.sched_getparam(0).sched_priority]
        started, done, seen = threading.Event(), threading.Event(), []
        def before():
            started.set(); done.wait(); seen.append(policy())
        old = threading.Thread(target=before, daemon=True)
        old.start(); started.wait()
        note = realtime_priority(7)
        new = threading.Thread(target=lambda: seen.append(policy()))
        new.start(); new.join()
        done.set(); old.join(10)
        print(json.dumps({"note": note, "policies": [policy(), *seen]}))
    """)
    out = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True,
                                    text=True, check=True, timeout=60).stdout)
    note, policies = out["note"], out["policies"]
    assert len(policies) == 3  # the main thread, one started after, one started before
    if note is None:
        assert policies == [[os.SCHED_FIFO, 7]] * 3
    else:  # not permitted here: every thread as it was, and why in one line
        assert "\n" not in note and "not permitted" in note and "normal scheduling" in note
        assert policies == [[os.SCHED_OTHER, 0]] * 3


def test_not_permitted_is_one_line_and_changes_nothing(monkeypatch: pytest.MonkeyPatch):
    def refuse(pid: int, policy: int, param: os.sched_param) -> None:
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(priority.os, "sched_setscheduler", refuse)
    note = realtime_priority(10)
    assert note == ("SCHED_FIFO priority 10 not permitted (Operation not permitted; needs "
                    "root, CAP_SYS_NICE or `ulimit -r 10`); normal scheduling")
