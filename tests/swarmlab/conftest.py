"""The log library's scenario and its log (tests/runlog/conftest.py), for the API's tests."""

from tests.runlog.conftest import good_log, scenario

__all__ = ["good_log", "scenario"]
