"""Config fields set from outside the file: ``--set PATH=VALUE``, ``--seed``, ``--duration``.

A *path* is dotted into the config's TOML document — ``formation.k_a``, ``realism.pose_sigma``,
``robots[0].start``, ``robots[0].start[2]`` — and a *value* is TOML (``0.5``, ``[0, 125, 0]``,
``"lockstep"``; a bare word is a string). The grammar is this module's alone: ``swarm check``,
``swarm sim``, ``swarm up`` and ``swarm sweep`` (:mod:`sweep.grid`) all parse with it. Nothing
here knows a config's tables: a value is set in the document as it is, and the document is
then validated by :func:`swarm.config.model.parse_config` exactly as the file would be, so a
wrong path or type is the same one line it is in a file.
"""

from __future__ import annotations

import copy
import hashlib
import math
import re
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = ["Override", "OverrideError", "apply_overrides", "cell_text", "file_digest",
           "overrides_of", "parse_override", "path_parts", "set_path", "toml_value"]

_KEY = r"[A-Za-z_][A-Za-z0-9_-]*"
_SEGMENT = re.compile(rf"({_KEY})((?:\[\d+\])*)")
_INDEX = re.compile(r"\[(\d+)\]")
_BARE_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]*")

Value = Any
"""A TOML value: bool, int, float, str, a list of them, an inline table."""


class OverrideError(ValueError):
    """An override that cannot be applied: one line naming it."""


@dataclass(frozen=True)
class Override:
    """One field set from outside the file: its dotted path, its value, and how it was given
    (the text recorded in the log and the .npz)."""

    path: str
    value: Value

    @property
    def text(self) -> str:
        """``PATH=VALUE`` in TOML's spelling (a string quoted), which parses back to it."""
        return f"{self.path}={_toml(self.value)}"


def cell_text(value: Value) -> str:
    """A value as TOML spells it (``0.5``, ``true``, ``[0, 125, 0]``), floats in Python's
    shortest round-trip form, a string bare at the top level."""
    if isinstance(value, str):
        return value
    return _toml(value)


def _toml(value: Value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml(v)}" for k, v in value.items()) + "}"
    return str(value)  # dates and times: TOML's own text


def path_parts(path: str) -> list[str | int]:
    """``robots[0].start`` -> ["robots", 0, "start"]; OverrideError for anything else."""
    parts: list[str | int] = []
    for segment in path.split("."):
        m = _SEGMENT.fullmatch(segment)
        if m is None:
            raise OverrideError(f"{path!r}: not a dotted path (like formation.k_a or "
                                "robots[0].start)")
        parts.append(m.group(1))
        parts += [int(i) for i in _INDEX.findall(m.group(2))]
    return parts


def toml_value(text: str, where: str) -> Value:
    """One TOML value, or a bare word as a string; OverrideError naming ``where``."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        if _BARE_WORD.fullmatch(text.strip()):
            return text.strip()
        raise OverrideError(f"{where}: {text.strip()!r} is not a TOML value") from None


def parse_override(text: str) -> Override:
    """``PATH=VALUE`` (``--set``) -> the override; OverrideError for another shape."""
    path, sep, rhs = text.partition("=")
    path = path.strip()
    if not sep or not path:
        raise OverrideError(f"--set {text!r}: expected PATH=VALUE (like formation.k_a=0.5)")
    path_parts(path)
    return Override(path, toml_value(rhs, f"--set {text}"))


def overrides_of(sets: Iterable[str | Override] = (), *, seed: int | None = None,
                 duration: float | None = None) -> list[Override]:
    """The command line's ``--set`` texts (or overrides made already), ``--seed`` and
    ``--duration`` as overrides, in that order; OverrideError for a malformed one or a path
    given twice."""
    out = [s if isinstance(s, Override) else parse_override(s) for s in sets]
    if seed is not None:
        out.append(Override("run.seed", seed))
    if duration is not None:
        out.append(Override("run.duration", duration))
    paths = [o.path for o in out]
    if twice := sorted({p for p in paths if paths.count(p) > 1}):
        raise OverrideError(f"{twice[0]}: set twice (by --set, --seed or --duration)")
    return out


def set_path(doc: dict[str, Any], path: str, value: Value) -> None:
    """Set ``path`` in the TOML document ``doc`` (in place). A missing table or key is made
    (``realism.pose_sigma`` with no ``[realism]`` yet); a list entry must exist."""
    parts = path_parts(path)
    node: Any = doc
    walked = ""
    for part, nxt in zip(parts, [*parts[1:], None], strict=True):
        if isinstance(part, int):
            if not isinstance(node, list):
                raise OverrideError(f"{path}: {walked} is not a list")
            if part >= len(node):
                raise OverrideError(f"{path}: {walked}[{part}] does not exist ({walked} has "
                                    f"{len(node)} entries)")
            where = f"{walked}[{part}]"
        else:
            if not isinstance(node, dict):
                raise OverrideError(f"{path}: {walked} is not a table")
            where = f"{walked}.{part}" if walked else part
        if nxt is None:
            node[part] = value
        else:
            if isinstance(part, str) and part not in node:
                if isinstance(nxt, int):
                    raise OverrideError(f"{path}: {where} does not exist")
                node[part] = {}
            node = node[part]
        walked = where


def apply_overrides(doc: Mapping[str, Any], overrides: Sequence[Override]) -> dict[str, Any]:
    """A copy of the TOML document with every override set (``doc`` is left as it is)."""
    out = copy.deepcopy(dict(doc))
    for o in overrides:
        set_path(out, o.path, o.value)
    return out


def file_digest(data: bytes, overrides: Sequence[Override] = ()) -> str:
    """The SHA-256 of the config file's bytes, and with overrides of those bytes followed by
    each override's text, so a role given another file or other overrides refuses to run
    (``--config-sha256``, with a controller's source joined by
    :func:`swarm.config.model.config_digest`). Without overrides, the file's own SHA-256."""
    h = hashlib.sha256(data)
    for o in overrides:
        h.update(b"\n--set " + o.text.encode())
    return h.hexdigest()
