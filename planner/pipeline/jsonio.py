"""Typed JSON sections: frozen dataclasses <-> plain JSON data, and their JSON Schema.

A *section* is a frozen dataclass whose field types are JSON types: ``bool``, ``int``,
``float``, ``str``, ``tuple[X, ...]`` (a JSON array), ``dict[str, Any]`` (a JSON object
kept as it is: the output of another module's ``to_dict``), another section, or any of
these ``| None``. Each field is one of two kinds:

- **required** (no default): always written; ``X | None`` writes ``null``;
- **optional** (:func:`optional`, default ``None``): written only when not ``None``, and
  never ``null`` in a valid document.

So a document valid against :func:`schema_of` round-trips exactly:
``to_json(from_json(cls, doc)) == doc`` and ``from_json(cls, to_json(s)) == s``.

:func:`jsonable` makes numpy arrays, numpy scalars, paths and dataclasses plain JSON
data (NaN and infinity become ``None``).
"""

from __future__ import annotations

import dataclasses
import functools
import re
import types
import typing
from pathlib import Path
from typing import Any

import numpy as np

from planner.exceptions import InvalidInputError

_OPTIONAL = "optional"
_SCHEMA = "schema"


def optional(schema: dict[str, Any] | None = None) -> Any:
    """An optional field: absent from the JSON when ``None``. ``schema`` refines the
    generated schema of the field (e.g. required keys of a ``dict[str, Any]``)."""
    return dataclasses.field(default=None, metadata={_OPTIONAL: True, _SCHEMA: schema or {}})


def refined(schema: dict[str, Any]) -> Any:
    """A required field whose generated schema is refined by ``schema``."""
    return dataclasses.field(metadata={_SCHEMA: schema})


def jsonable(value: Any) -> Any:
    """Plain JSON data from numpy arrays, dataclasses, tuples; NaN/inf become None."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        number = float(value)
        return number if np.isfinite(number) else None
    if isinstance(value, Path):
        return str(value)
    return value


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _split_optional(tp: Any) -> tuple[Any, bool]:
    """``(X, True)`` for ``X | None``, else ``(tp, False)``."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(tp)) == 2:
            return args[0], True
    return tp, False


def to_json(section: Any) -> dict[str, Any]:
    """The JSON object of a section (see the module docstring)."""
    out: dict[str, Any] = {}
    hints = _hints(type(section))
    for f in dataclasses.fields(section):
        value = getattr(section, f.name)
        if value is None and f.metadata.get(_OPTIONAL):
            continue
        out[f.name] = _dump(hints[f.name], value)
    return out


def _dump(tp: Any, value: Any) -> Any:
    if value is None:
        return None
    tp, _ = _split_optional(tp)
    if dataclasses.is_dataclass(tp):
        return to_json(value)
    if typing.get_origin(tp) is tuple:
        (item, _) = typing.get_args(tp)
        return [_dump(item, v) for v in value]
    return jsonable(value)


def from_json(cls: type, data: Any, where: str = "plan") -> Any:
    """The section ``cls`` of a JSON object (types checked; extra keys refused).

    Raises:
        InvalidInputError: a missing required key, an unknown key, a wrong type.
    """
    if not isinstance(data, dict):
        raise InvalidInputError(f"{where}: expected a JSON object, got {type(data).__name__}")
    hints = _hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise InvalidInputError(f"{where}: unknown key(s) {unknown}")
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if f.name not in data:
            if f.metadata.get(_OPTIONAL):
                continue
            raise InvalidInputError(f"{where}: missing key {f.name!r}")
        value = data[f.name]
        if value is None and f.metadata.get(_OPTIONAL):
            raise InvalidInputError(f"{where}.{f.name}: null (omit the key instead)")
        kwargs[f.name] = _load(hints[f.name], value, f"{where}.{f.name}")
    return cls(**kwargs)


_PRIMITIVES: dict[Any, tuple[type, ...]] = {
    bool: (bool,),
    int: (int,),
    float: (int, float),
    str: (str,),
}


def _load(tp: Any, value: Any, where: str) -> Any:
    base, nullable = _split_optional(tp)
    if value is None:
        if nullable or base is Any:
            return None
        raise InvalidInputError(f"{where}: null is not allowed")
    if base is Any:
        return value
    if dataclasses.is_dataclass(base):
        return from_json(base, value, where)  # type: ignore[arg-type]
    origin = typing.get_origin(base)
    if origin is tuple:
        if not isinstance(value, list):
            raise InvalidInputError(f"{where}: expected an array")
        (item, _) = typing.get_args(base)
        return tuple(_load(item, v, f"{where}[{i}]") for i, v in enumerate(value))
    if origin is dict or base is dict:
        if not isinstance(value, dict):
            raise InvalidInputError(f"{where}: expected an object")
        return value
    allowed = _PRIMITIVES[base]
    if isinstance(value, bool) and base is not bool or not isinstance(value, allowed):
        raise InvalidInputError(f"{where}: expected {base.__name__}, got {value!r:.40}")
    return float(value) if base is float else value


# ------------------------------------------------------------------------ schema
_JSON_TYPES = {bool: "boolean", int: "integer", float: "number", str: "string"}


def _descriptions(cls: type) -> dict[str, str]:
    """Field descriptions from the class docstring's ``Attributes:`` section."""
    doc = (cls.__doc__ or "").split("Attributes:", 1)
    if len(doc) < 2:
        return {}
    out: dict[str, str] = {}
    current = None
    for line in doc[1].splitlines():
        m = re.match(r"^\s{4,8}(\w+):\s*(.*)$", line)
        if m and m.group(1) in {f.name for f in dataclasses.fields(cls)}:
            current = m.group(1)
            out[current] = m.group(2).strip()
        elif current and line.strip():
            out[current] += " " + line.strip()
        elif not line.strip() and current:
            current = None
    return out


def _type_schema(tp: Any, defs: dict[str, Any]) -> dict[str, Any]:
    base, nullable = _split_optional(tp)
    if base is Any:
        return {}
    if dataclasses.is_dataclass(base):
        name = base.__name__
        if name not in defs:
            defs[name] = {}  # placeholder: recursion
            defs[name] = _object_schema(base, defs)  # type: ignore[arg-type]
        out: dict[str, Any] = {"$ref": f"#/$defs/{name}"}
    elif typing.get_origin(base) is tuple:
        out = {"type": "array", "items": _type_schema(typing.get_args(base)[0], defs)}
    elif typing.get_origin(base) is dict or base is dict:
        out = {"type": "object"}
    else:
        out = {"type": _JSON_TYPES[base]}
    if nullable:
        out = {"anyOf": [out, {"type": "null"}]} if "$ref" in out else _with_null(out)
    return out


def _with_null(schema: dict[str, Any]) -> dict[str, Any]:
    return {**schema, "type": [schema["type"], "null"]}


def _object_schema(cls: type, defs: dict[str, Any]) -> dict[str, Any]:
    hints = _hints(cls)
    docs = _descriptions(cls)
    props: dict[str, Any] = {}
    required = []
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        if f.metadata.get(_OPTIONAL):
            tp, _ = _split_optional(tp)  # present means not null
        else:
            required.append(f.name)
        prop = _type_schema(tp, defs)
        prop.update(f.metadata.get(_SCHEMA, {}))
        if f.name in docs:
            prop = {"description": docs[f.name], **prop}
        props[f.name] = prop
    summary = (cls.__doc__ or cls.__name__).strip().split("\n\n")[0]
    return {
        "description": " ".join(summary.split()),
        "type": "object",
        "properties": props,
        "required": required,
        "additionalProperties": False,
    }


def schema_of(cls: type, *, schema_id: str, title: str) -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) of the section ``cls``, its sections in ``$defs``."""
    defs: dict[str, Any] = {}
    root = _object_schema(cls, defs)
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": schema_id,
        "title": title,
        **root,
        "$defs": dict(sorted(defs.items())),
    }
