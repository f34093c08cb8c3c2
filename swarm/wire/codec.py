"""The wire codec: messages to bytes and back, and how a log describes each message type.

The only module that turns payloads into messages or messages into payloads. Today the wire
is JSON (msgspec's encoder and typed decoders, one per message type), so a log stores each
payload verbatim with the ``json`` MCAP message encoding and the struct's JSON schema
(``jsonschema`` schema encoding).
Another wire encoding replaces this module alone: every role, the recorder, the log tools,
the launcher and the benchmark reach payloads only through :func:`encode`, :func:`decode`
and (for a payload of no known model: a log's records, an unknown key, the benchmark's bare
baseline) :func:`decode_any`, and name the encodings only by :data:`MESSAGE_ENCODING` and
:data:`SCHEMA_ENCODING`.
"""

from __future__ import annotations

import functools
import json
from typing import Any, TypeVar

import msgspec
from msgspec import Struct

from swarm.wire.messages import MessageError

__all__ = [
    "MESSAGE_ENCODING",
    "SCHEMA_ENCODING",
    "decode",
    "decode_any",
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

M = TypeVar("M", bound=Struct)

encode = msgspec.json.Encoder().encode
"""Compact JSON of a message (a wire message, a record the recorder writes) or of any
JSON-able value (the recorder's Foxglove and plot payloads). A non-finite float is written
as ``null`` — never a NaN token JSON readers refuse — which :func:`decode` refuses where a
number belongs."""


@functools.cache
def _decoder(model: type[M]) -> msgspec.json.Decoder[M]:
    return msgspec.json.Decoder(model)


def decode(model: type[M], payload: bytes, key: str) -> M:
    """Parse ``payload`` as ``model``; MessageError names the key and the problem."""
    try:
        return _decoder(model).decode(payload)
    except msgspec.DecodeError as err:  # a ValidationError is a DecodeError too
        name = model.__name__
        article = "an" if name[0] in "AEIOU" else "a"
        raise MessageError(f"{key}: not {article} {name} ({_where(str(err))})") from None


_any = msgspec.json.Decoder()


def decode_any(payload: bytes | str) -> Any:
    """A payload as plain values (dicts, lists, numbers, strings), unchecked: for what has no
    model to decode it as. MessageError when it is not in the wire encoding at all."""
    try:
        return _any.decode(payload)
    except msgspec.DecodeError as err:
        raise MessageError(f"payload: not {MESSAGE_ENCODING} ({err})") from None


def _where(error: str) -> str:
    """msgspec's ``Expected `int`, got `str` - at `$.tick` `` as ``tick: Expected `int`, got
    `str```: the field first, as the config's errors are."""
    problem, sep, at = error.rpartition(" - at `$")
    if not sep:
        return f"payload: {error}"
    return f"{at.rstrip('`').lstrip('.') or 'payload'}: {problem}"


def schema_name(model: type[Struct]) -> str:
    return f"swarm.{model.__name__}"


_UNSUPPORTED = ("anyOf", "oneOf", "allOf", "not", "prefixItems", "patternProperties", "if")


def model_schema(model: type[Struct]) -> dict[str, Any]:
    """The model's JSON schema, titled with its :func:`schema_name`, in the subset of JSON
    Schema that Foxglove's reader accepts (it drops a channel whose schema leaves it):

    - self-contained: nested models are inlined (no ``$ref`` / ``$defs``);
    - every field has a ``type``; objects list their ``properties``; arrays have typed
      ``items`` (objects, not tuples); no maps (``additionalProperties`` only ``false``);
    - a string enum is a ``string`` with its ``enum`` and the allowed values in its
      description; no ``anyOf`` (so no optional fields: use a sentinel value);
    - a struct forbidding unknown fields says so (``additionalProperties: false``).

    A model outside that subset raises TypeError naming the field, so a wire message that
    a viewer could not read never reaches a log.
    """
    raw = msgspec.json.schema(model)
    defs = raw.pop("$defs", {})
    schema = _portable(raw, defs, model.__name__)
    schema["title"] = schema_name(model)
    return schema


def _portable(node: dict[str, Any], defs: dict[str, Any], where: str) -> dict[str, Any]:
    ref = node.get("$ref")
    if ref is not None:
        target = defs[ref.removeprefix("#/$defs/")]
        node = {**target, **{k: v for k, v in node.items() if k != "$ref"}}
    for key in _UNSUPPORTED:
        if key in node:
            raise TypeError(f"{where}: {key!r} in the schema (Foxglove cannot read it)")
    kind = node.get("type")
    if kind is None and "enum" in node and all(isinstance(v, str) for v in node["enum"]):
        kind = "string"  # msgspec states an enum's values, not their type
    if not isinstance(kind, str):
        raise TypeError(f"{where}: a field without a single type ({kind!r})")
    out = dict(node, type=kind)
    if "enum" in node:
        if kind != "string":
            raise TypeError(f"{where}: a {kind} enum (write it as oneOf of numeric consts)")
        allowed = ", ".join(str(v) for v in node["enum"])
        out["description"] = " ".join(
            p for p in (node.get("description", ""), f"One of: {allowed}.") if p)
    if kind == "object":
        extra = node.get("additionalProperties", False)
        if extra is not False:
            raise TypeError(f"{where}: a map (additionalProperties); use a list of objects")
        props = node.get("properties")
        if not props:
            raise TypeError(f"{where}: an object without properties")
        out["properties"] = {name: _portable(sub, defs, f"{where}.{name}")
                             for name, sub in props.items()}
    elif kind == "array":
        items = node.get("items")
        if not isinstance(items, dict):
            raise TypeError(f"{where}: an array without one item schema (a tuple?)")
        out["items"] = _portable(items, defs, f"{where}[]")
    return out


def schema_bytes(schema: dict[str, Any]) -> bytes:
    """A JSON schema as the bytes a log stores (canonical: sorted keys, no spaces)."""
    return json.dumps(schema, sort_keys=True, separators=(",", ":")).encode()


@functools.cache
def model_schema_bytes(model: type[Struct]) -> bytes:
    """:func:`schema_bytes` of :func:`model_schema`, computed once per model."""
    return schema_bytes(model_schema(model))
