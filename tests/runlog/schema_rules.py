"""Pure-Python JSON-schema checks for the recorder tests (no jsonschema package needed).

- :func:`foxglove_problems`: what Foxglove Studio's JSON-schema reader (1.48,
  ``parseJsonSchema`` of ``@foxglove/mcap-support``) would refuse in a channel's schema. It
  reads an object's ``properties`` one by one: a field must have a ``type`` (or be an enum
  written as ``oneOf`` of numeric ``const``s), an object must list ``properties``, an array
  must have one typed ``items`` schema (objects, not tuples). ``$ref``/``$defs``, ``anyOf``,
  ``allOf``, other ``oneOf``, ``prefixItems`` and ``additionalProperties`` maps make it drop
  the channel, so they are problems here too.
- :func:`validate`: does a value satisfy a schema (the keywords our schemas and Foxglove's
  use: type, properties, required, additionalProperties false, items, enum, const, oneOf of
  consts, minimum, maximum).
"""

from __future__ import annotations

from typing import Any

__all__ = ["foxglove_problems", "validate"]

_TYPES = {"object", "array", "string", "number", "integer", "boolean"}
_REFUSED = ("$ref", "$defs", "definitions", "anyOf", "allOf", "not", "prefixItems",
            "patternProperties", "if")


def _numeric_enum(node: dict[str, Any]) -> bool:
    alts = node.get("oneOf")
    return (isinstance(alts, list) and bool(alts)
            and all(isinstance(a, dict) and isinstance(a.get("const"), int | float)
                    and not isinstance(a.get("const"), bool) and isinstance(a.get("title"), str)
                    for a in alts))


def foxglove_problems(schema: dict[str, Any], where: str = "$") -> list[str]:
    """Every place in ``schema`` (a channel's root schema) Foxglove's reader would refuse."""
    if schema.get("type") != "object":
        return [f"{where}: the root is not an object"]
    return _object(schema, where)


def _object(node: dict[str, Any], where: str) -> list[str]:
    out = [f"{where}: {key}" for key in _REFUSED if key in node]
    extra = node.get("additionalProperties", False)
    if extra is not False:
        out.append(f"{where}: additionalProperties {extra!r} (a map)")
    props = node.get("properties")
    if not isinstance(props, dict) or not props:
        return [*out, f"{where}: an object without properties"]
    for name, field in props.items():
        out += _field(field, f"{where}.{name}")
    return out


def _field(node: Any, where: str) -> list[str]:
    if not isinstance(node, dict):
        return [f"{where}: not a schema"]
    out = [f"{where}: {key}" for key in _REFUSED if key in node]
    if "oneOf" in node:
        if not _numeric_enum(node):
            out.append(f"{where}: oneOf that is not an enum of numeric consts")
        return out
    kind = node.get("type")
    if kind not in _TYPES:
        return [*out, f"{where}: type {kind!r}"]
    if "enum" in node and kind != "string":
        out.append(f"{where}: a {kind} enum without oneOf consts")
    if kind == "string" and node.get("contentEncoding") not in (None, "base64"):
        out.append(f"{where}: contentEncoding {node['contentEncoding']!r}")
    if kind == "object":
        out += _object(node, where)
    elif kind == "array":
        items = node.get("items")
        if not isinstance(items, dict):
            out.append(f"{where}: items is not one schema (a tuple?)")
        elif items.get("type") == "array":
            out.append(f"{where}: an array of arrays")
        else:
            out += _field(items, f"{where}[]")
    return out


def validate(value: Any, schema: dict[str, Any], where: str = "$") -> None:
    """Raise AssertionError at the first place ``value`` does not satisfy ``schema``."""
    if "oneOf" in schema:
        matches = sum(1 for alt in schema["oneOf"] if _satisfies(value, alt, where))
        assert matches == 1, f"{where}: {value!r} matches {matches} of oneOf"
    if "const" in schema:
        assert value == schema["const"] and type(value) is type(schema["const"]), where
    if "enum" in schema:
        assert value in schema["enum"], f"{where}: {value!r} not in {schema['enum']}"
    kind = schema.get("type")
    if kind is None:
        return
    if kind == "number":
        assert isinstance(value, int | float) and not isinstance(value, bool), \
            f"{where}: {value!r} is not a number"
    elif kind == "integer":
        assert isinstance(value, int) and not isinstance(value, bool), \
            f"{where}: {value!r} is not an integer"
    else:
        py = {"object": dict, "array": list, "string": str, "boolean": bool}[kind]
        assert isinstance(value, py), f"{where}: {value!r} is not {kind}"
    if kind in ("number", "integer"):
        if "minimum" in schema:
            assert value >= schema["minimum"], f"{where}: {value} < {schema['minimum']}"
        if "maximum" in schema:
            assert value <= schema["maximum"], f"{where}: {value} > {schema['maximum']}"
    if kind == "object":
        props = schema.get("properties", {})
        for name in schema.get("required", []):
            assert name in value, f"{where}: required field {name!r} missing"
        for name, v in value.items():
            if name in props:
                validate(v, props[name], f"{where}.{name}")
            else:
                assert schema.get("additionalProperties", True) is not False, \
                    f"{where}: unexpected field {name!r}"
    if kind == "array":
        for k, item in enumerate(value):
            validate(item, schema.get("items", {}), f"{where}[{k}]")


def _satisfies(value: Any, schema: dict[str, Any], where: str) -> bool:
    try:
        validate(value, schema, where)
    except AssertionError:
        return False
    return True
