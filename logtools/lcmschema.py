"""The schemas of the flight channels, derived from lcmtypes/*.lcm (their one home), never restated.

- lcm_text(type): the .lcm file itself: the schema of the raw `lcm` message encoding in the MCAP.
- json_schema(type): a JSON Schema (draft 2020-12) of the decoded message, generated from the fields that
  lcmtypes/gen_fields.py parses out of the same file (the parser the C field lists are generated with).
- to_json(channel, msg): the decoded message as that schema says: every field in wire order, arrays as
  lists, text fields (flightlog.TEXT_FIELDS) as strings, a non-finite double as null (JSON has no NaN).
"""
from __future__ import annotations

import importlib.util
import math
from functools import lru_cache

from ffm import REPO
from ffm.logtools import flightlog

LCMTYPES = REPO / "lcmtypes"
_INT_RANGE = {"int8_t": 8, "int16_t": 16, "int32_t": 32, "int64_t": 64}


@lru_cache(maxsize=1)
def _parser():
    spec = importlib.util.spec_from_file_location("ffm_lcm_gen_fields", LCMTYPES / "gen_fields.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def lcm_path(type_name: str):
    return LCMTYPES / f"{type_name}.lcm"


@lru_cache(maxsize=None)
def lcm_text(type_name: str) -> str:
    return lcm_path(type_name).read_text(encoding="ascii")


@lru_cache(maxsize=None)
def fields(type_name: str) -> list[tuple[str, str, int]]:
    """(ctype, name, count) in wire order (count 0: a scalar), as gen_fields.py parses the .lcm file."""
    p = _parser()
    try:
        name, flds, _ = p.parse(str(lcm_path(type_name)))
    except SystemExit as e:      # gen_fields.fail() exits with its message
        raise ValueError(str(e)) from None
    if name != type_name:
        raise ValueError(f"{lcm_path(type_name)} defines {name}, not {type_name}")
    return flds


def _scalar_schema(ctype: str) -> dict:
    if ctype in _INT_RANGE:
        b = _INT_RANGE[ctype]
        return {"type": "integer", "minimum": -(1 << (b - 1)), "maximum": (1 << (b - 1)) - 1}
    if ctype == "uint8_t":
        return {"type": "integer", "minimum": 0, "maximum": 255}
    return {"type": ["number", "null"], "description": "null where the double was not finite"}


@lru_cache(maxsize=None)
def json_schema(channel: str) -> dict:
    type_name = flightlog.CHANNELS[channel].__name__
    text = set(flightlog.TEXT_FIELDS.get(channel, ()))
    props = {}
    for ctype, name, count in fields(type_name):
        if name in text:
            props[name] = {"type": "string", "maxLength": count,
                           "description": f"{ctype}[{count}] on the wire, NUL-padded ASCII"}
        elif count:
            props[name] = {"type": "array", "items": _scalar_schema(ctype), "minItems": count, "maxItems": count}
        else:
            props[name] = _scalar_schema(ctype)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": f"ffm.{type_name}",
            "description": f"generated from lcmtypes/{type_name}.lcm by ffm.logtools.lcmschema",
            "type": "object", "properties": props, "required": list(props), "additionalProperties": False}


def _num(v):
    v = float(v)
    return v if math.isfinite(v) else None


@lru_cache(maxsize=None)
def _plan(channel: str):
    type_name = flightlog.CHANNELS[channel].__name__
    text = set(flightlog.TEXT_FIELDS.get(channel, ()))
    return [(name, "text" if name in text else ("float" if ctype in ("double", "float") else "int"), count)
            for ctype, name, count in fields(type_name)]


def to_json(channel: str, msg) -> dict:
    out = {}
    for name, kind, count in _plan(channel):
        v = getattr(msg, name)
        if kind == "text":
            out[name] = flightlog.as_text(v)
        elif kind == "float":
            out[name] = [_num(x) for x in v] if count else _num(v)
        else:
            out[name] = [int(x) for x in v] if count else int(v)
    return out
