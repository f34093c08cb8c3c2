"""The config's ``[controller]`` table: a user's control law in place of the paper's.

``function`` names it as ``"path/to/file.py:name"`` (a file, relative to the config file's
directory) or ``"package.module:name"`` (an importable module); ``[controller.params]`` is the
mapping it is given; ``budget`` the wall time one call may take before its command is
replaced by a stop. Absent, the paper's law runs, and the config means what it always meant.

This module finds the controller's *source* (:func:`locate`) without running it: its path and
bytes, whose SHA-256 joins the config's in the run's digest (:func:`run_digest`), so a role on
another host, or a verify, refuses another source under the same name. Running it, and what
its function must look like, is :mod:`swarm.law.controller`.
"""

from __future__ import annotations

import hashlib
import importlib.util
from pathlib import Path
from typing import Annotated, Any, NamedTuple

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr

__all__ = ["DEFAULT_BUDGET", "ControllerConfig", "ControllerSource", "controller_problems",
           "locate", "run_digest"]

DEFAULT_BUDGET = 0.05
"""Seconds of wall time one call of a user's controller may take (a 20 Hz tick's period)."""


class ControllerConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    function: str
    """``"file.py:name"`` (relative to the config file) or ``"package.module:name"``."""
    params: dict[str, Any] = {}
    """Given to the function as its ``params`` mapping, over the defaults of its ``PARAMS``."""
    budget: Annotated[float, Field(gt=0, le=3600, allow_inf_nan=False, strict=True)] = (
        DEFAULT_BUDGET)
    """Seconds one call may take; a slower call's command is a stop, and an event says so."""

    _base: Path | None = PrivateAttr(default=None)
    """The directory a file path is relative to: the config file's (set by ``read_config``),
    else the working directory."""
    _source: ControllerSource | None = PrivateAttr(default=None)

    def located(self, base: Path) -> ControllerConfig:
        """This table with file paths relative to ``base`` and its source found
        (:func:`locate`: ValueError if there is none)."""
        out = self.model_copy()
        out._base = base
        out._source = locate(out)
        return out

    @property
    def source(self) -> ControllerSource:
        """The source, as :meth:`located` found it (else found now, from the working
        directory; ValueError if there is none)."""
        return self._source if self._source is not None else locate(self)

    @property
    def is_file(self) -> bool:
        """Whether ``function`` names a file (``….py:name``) rather than a module."""
        return self.target.endswith(".py") or "/" in self.target

    @property
    def target(self) -> str:
        """What ``function`` names before the colon: a file path or a module."""
        return self.function.rpartition(":")[0]

    @property
    def name(self) -> str:
        """The function's name, after the colon."""
        return self.function.rpartition(":")[2]


class ControllerSource(NamedTuple):
    """Where a controller's code is and what it is: the file, its bytes' SHA-256."""

    path: Path
    sha256: str
    module: str
    """The module name to import it under (a file's stem; the module itself)."""


def controller_problems(c: ControllerConfig) -> list[str]:
    """What is wrong with the table's form, one line each (the code is looked at later)."""
    target, _, name = c.function.rpartition(":")
    if not target or not name.isidentifier():
        return [f"controller.function: {c.function!r} is not \"file.py:name\" or "
                "\"package.module:name\""]
    if not c.is_file and not all(p.isidentifier() for p in target.split(".")):
        return [f"controller.function: {target!r} is neither a .py file nor a module name"]
    return [f"controller.params.{k}: not a valid name" for k in c.params if not k.isidentifier()]


def locate(c: ControllerConfig) -> ControllerSource:
    """The controller's source file and digest, without running it; ValueError (one line,
    naming ``controller.function``) if there is none."""
    where = f"controller.function: {c.function!r}"
    if c.is_file:
        path = Path(c.target)
        if not path.is_absolute():
            path = (c._base or Path.cwd()) / path
        module = path.stem
    else:
        try:
            spec = importlib.util.find_spec(c.target)
        except (ImportError, ValueError) as err:
            raise ValueError(f"{where}: cannot find module {c.target!r} ({err})") from None
        if spec is None or spec.origin is None or not spec.has_location:
            raise ValueError(f"{where}: no module {c.target!r} on the Python path")
        path, module = Path(spec.origin), c.target
    try:
        data = path.read_bytes()
    except OSError as err:
        raise ValueError(f"{where}: cannot read {path} ({err.strerror})") from None
    return ControllerSource(path.resolve(), hashlib.sha256(data).hexdigest(), module)


def run_digest(config: str, source: ControllerSource | None) -> str:
    """The SHA-256 every role of a run must have: the config's own (``config``, of its file
    and overrides: :func:`swarm.config.overrides.file_digest`), and with a controller that of
    the config's and the controller's source together (so the same config naming other code
    is another run)."""
    if source is None:
        return config
    return hashlib.sha256(bytes.fromhex(config) + b"\0controller\0"
                          + bytes.fromhex(source.sha256)).hexdigest()
