"""The wire codec: messages to bytes and back, and how a log describes each message type.

The only module that turns payloads into messages or messages into payloads. Today the wire
is JSON (pydantic's ``model_dump_json``), so a log stores each payload verbatim with the
``json`` MCAP message encoding and the model's JSON schema (``jsonschema`` schema encoding).
Another wire encoding replaces this module alone: every role, the recorder and the launcher
reach payloads only through :func:`encode` and :func:`decode`.
"""

from __future__ import annotations

import functools
import json
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from .messages import MessageError

__all__ = [
    "MESSAGE_ENCODING",
    "SCHEMA_ENCODING",
    "decode",
    "encode",
    "model_schema",
    "model_schema_bytes",
    "schema_bytes",
    "schema_name",
]

MESSAGE_ENCODING = "json"
"""The MCAP message encoding of every payload :func:`encode` makes."""
SCHEMA_ENCODING = "jsonschema"
"""The MCAP schema encoding of :func:`schema_bytes`."""

M = TypeVar("M", bound=BaseModel)


def encode(msg: BaseModel) -> bytes:
    """The payload of ``msg`` (a wire message or a record the recorder writes)."""
    return msg.model_dump_json().encode()


def decode(model: type[M], payload: bytes, key: str) -> M:
    """Parse ``payload`` as ``model``; MessageError names the key and the problem."""
    try:
        return model.model_validate_json(payload)
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "payload"
        raise MessageError(f"{key}: not a {model.__name__} ({where}: {first['msg']})") from None


def schema_name(model: type[BaseModel]) -> str:
    return f"swarm.{model.__name__}"


def model_schema(model: type[BaseModel]) -> dict[str, Any]:
    """The model's JSON schema, titled with its :func:`schema_name`."""
    schema = model.model_json_schema()
    schema["title"] = schema_name(model)
    return schema


def schema_bytes(schema: dict[str, Any]) -> bytes:
    """A JSON schema as the bytes a log stores (canonical: sorted keys, no spaces)."""
    return json.dumps(schema, sort_keys=True, separators=(",", ":")).encode()


@functools.cache
def model_schema_bytes(model: type[BaseModel]) -> bytes:
    """:func:`schema_bytes` of :func:`model_schema`, computed once per model."""
    return schema_bytes(model_schema(model))
