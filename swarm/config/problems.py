"""A config's validation errors as one line per problem, with "did you mean" for a misspelt
key (pydantic reports it as an unknown key plus a missing one: here it is one line); and the
stand-ins that let the relations between the valid fields be checked in the same pass
(``stand_in``, ``about``), so ``swarm check`` reports every problem at once."""

from __future__ import annotations

import copy
import difflib
import itertools
import re
import typing
from collections.abc import Sequence
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from swarm.wire.messages import LIMIT

__all__ = ["about", "describe", "stand_in"]

M = TypeVar("M", bound=BaseModel)


def _model_in(tp: Any) -> type[BaseModel] | None:
    """The model a field holds, looking inside list[...] and the like."""
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return tp
    for arg in typing.get_args(tp):
        if (m := _model_in(arg)) is not None:
            return m
    return None


def _keys_at(root: type[BaseModel], loc: tuple[int | str, ...]) -> list[str]:
    """The keys the table at ``loc`` of ``root`` accepts (empty if ``loc`` is not a table)."""
    model: type[BaseModel] | None = root
    for part in loc:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part) if model is not None else None
        model = _model_in(field.annotation) if field is not None else None
    return list(model.model_fields) if model is not None else []


def describe(err: ValidationError, root: type[BaseModel]) -> list[str]:
    """One line per problem of a document validated as ``root``. A misspelt key is one
    problem, not an unknown key plus a missing one: it is reported once, with the key it
    most likely means."""
    errors = err.errors()
    missing = {tuple(e["loc"]) for e in errors if e["type"] == "missing"}
    meant: dict[int, str] = {}
    for k, e in enumerate(errors):
        if e["type"] != "extra_forbidden" or not isinstance(e["loc"][-1], str):
            continue
        parent, key = tuple(e["loc"][:-1]), e["loc"][-1]
        gone = [name for name in _keys_at(root, parent) if (*parent, name) in missing]
        close = (difflib.get_close_matches(key, gone, n=1, cutoff=0.6)
                 or difflib.get_close_matches(key, _keys_at(root, parent), n=1, cutoff=0.6))
        if close:
            meant[k] = close[0]
            missing.discard((*parent, close[0]))

    lines = []
    for k, e in enumerate(errors):
        loc = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in e["loc"]).lstrip(".")
        if e["type"] == "extra_forbidden":
            hint = f" (did you mean {meant[k]}?)" if k in meant else ""
            lines.append(f"{loc}: unknown key{hint}")
        elif LIMIT in (e.get("ctx") or {}).values():
            lines.append(f"{loc}: {e['input']:g} is beyond ±{LIMIT:g}, the wire's range "
                         "(the largest number a message carries)")
        elif e["type"] == "missing" and tuple(e["loc"]) not in missing:
            continue  # reported as the misspelling above
        else:
            lines.append(f"{loc or '(top level)'}: {e['msg']}")
    return lines


_STAND_INS: dict[str, Any] = {"missing": 1.0, "tuple_type": [0.0, 0.0, 0.0],
                              "too_short": [0.0, 0.0, 0.0], "too_long": [0.0, 0.0, 0.0],
                              "int_type": 1, "int_parsing": 1, "string_type": "x",
                              "bool_type": False, "list_type": [], "dict_type": {},
                              "model_type": {}}
"""What stands in for a value pydantic refused, by the kind of refusal (else 1.0: most fields
are positive numbers). Only so that the other fields' relations can be checked."""


def stand_in(root: type[M], data: dict[str, Any], err: ValidationError
             ) -> tuple[M, list[str]] | None:
    """The document with every refused value replaced by one that passes (an unknown key
    removed), validated as ``root``, and the replaced fields' dotted paths; None if no such
    stand-in is found in a few rounds (a missing table takes one round per level)."""
    doc = copy.deepcopy(data)
    replaced: list[str] = []
    for _ in range(5):
        for e in err.errors():
            loc, kind = tuple(e["loc"]), e["type"]
            if kind.startswith("enum") and isinstance(e.get("ctx"), dict):
                value: Any = str(e["ctx"].get("expected", "")).split("'")[1:2] or [None]
                value = value[0]
            else:
                value = _STAND_INS.get(kind, 1.0)
            if not _put(doc, loc, None if kind == "extra_forbidden" else value):
                return None
            replaced.append("".join(f"[{p}]" if isinstance(p, int) else f".{p}"
                                    for p in loc).lstrip("."))
        try:
            return root.model_validate(doc), replaced
        except ValidationError as again:
            err = again
    return None


def _put(doc: Any, loc: tuple[int | str, ...], value: Any) -> bool:
    """Set (``value`` None: delete) ``loc`` in the document; False where it cannot."""
    node = doc
    for part, nxt in itertools.pairwise(loc):
        if isinstance(node, dict):
            node = node.setdefault(part, [] if isinstance(nxt, int) else {})
        elif isinstance(node, list) and isinstance(part, int) and part < len(node):
            node = node[part]
        else:
            return False
    last = loc[-1] if loc else None
    if isinstance(node, dict) and isinstance(last, str):
        if value is None:
            node.pop(last, None)
        else:
            node[last] = value
        return True
    if isinstance(node, list) and isinstance(last, int) and value is not None:
        if last == len(node):  # a missing entry at the end: a list too short
            node.append(value)
        elif last < len(node):
            node[last] = value
        else:
            return False
        return True
    return False


def about(line: str, paths: Sequence[str]) -> bool:
    """Whether a problem line concerns one of ``paths`` (a stand-in's field): named before
    its colon, or its name in the text."""
    head = line.partition(": ")[0].split(", ")
    for path in paths:
        if any(h == path or h.startswith((path + ".", path + "[")) or
               path.startswith((h + ".", h + "[")) for h in head):
            return True
        leaf = path.rsplit(".", 1)[-1].split("[")[0]
        if re.search(rf"(?<![\w.]){re.escape(leaf)}(?![\w])", line):
            return True
    return False
