"""A config's validation errors as one line per problem, with "did you mean" for a misspelt
key (pydantic reports it as an unknown key plus a missing one: here it is one line)."""

from __future__ import annotations

import difflib
import typing
from typing import Any

from pydantic import BaseModel, ValidationError

from swarm.wire.messages import LIMIT

__all__ = ["describe"]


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
