"""Plain data (a YAML document's) into a typed record tree: :func:`load`, with
:func:`check_types` naming an unknown key or a wrong type by its dotted path. The records
and what their fields allow are :mod:`diablo_drake.fields`'s; this is how data becomes one."""

import copy
import difflib
import functools
import re
import types
import typing

from diablo_drake.fields import derived_fields, fail, field_names, field_type, is_record
from diablo_drake.yaml_io import short


def load(schema, data, default=None, source: str = "<data>"):
    """The record tree ``schema`` of plain ``data``, over ``default`` (None: ``schema()``):
    a mapping merges over the record's defaults, a list replaces, an integer for a float
    becomes a float (the semantics of Drake's ``yaml_load_typed``). Unknown keys and wrong
    types are refused first, each with one :class:`ConfigError` line naming ``source`` and
    the dotted path (Drake's loader names the key but not where it is, and reads 1 as true).
    Built directly from the data: dumping it to YAML for Drake to parse again cost 80 % of a
    load (4 s of 5 for 20 000 breakpoints). Ranges are :func:`check`'s."""
    check_types(source, schema, data)
    return _build(schema, data, schema() if default is None else default)


@functools.cache
def _optional(schema):
    """``X`` of ``X | None`` (else None)."""
    if typing.get_origin(schema) in (typing.Union, types.UnionType):
        (inner,) = [a for a in typing.get_args(schema) if a is not type(None)]
        return inner
    return None


def _build(schema, data, default):
    inner = _optional(schema)
    if inner is not None:
        return None if data is None else _build(inner, data, default)
    if is_record(schema):
        out = copy.deepcopy(default) if default is not None else schema()
        for key, value in data.items():
            setattr(out, key, _build(field_type(schema, key), value, getattr(out, key)))
        return out
    if typing.get_origin(schema) is list:
        (item,) = typing.get_args(schema)
        return [_build(item, value, None) for value in data]
    if schema is float:
        return float(data)
    return data


def did_you_mean(word: str, choices) -> str:
    """``"; did you mean 'x'?"`` for the closest of ``choices`` (difflib), or ``""``."""
    close = difflib.get_close_matches(str(word), [str(c) for c in choices], n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


# What YAML 1.1 read as a number and YAML 1.2 (yaml_io's dialect) reads as text: a leading
# zero (017), a sexagesimal (1:00), underscores (1_000), binary (0b11). Said in the message.
_YAML11_NUMBER = re.compile(r"[-+]?(?:0[0-9]+|0b[01_]+|[0-9][0-9_]*(?::[0-5]?[0-9])+(?:\.[0-9_]*)?"
                            r"|[0-9]+_[0-9_]*(?:\.[0-9_]*)?)")


def _text_not_number(data) -> str:
    if isinstance(data, str) and _YAML11_NUMBER.fullmatch(data):
        return (" (a number in YAML 1.1 only: YAML 1.2, read here, takes it as text; write "
                "a plain decimal)")
    return ""


def check_types(source, schema, data, where: str = "") -> None:
    """Unknown keys and wrong types in ``data`` for ``schema``, named by their dotted path."""
    inner = _optional(schema)
    if inner is not None:
        if data is not None:
            check_types(source, inner, data, where)
        return
    label = where or "<top level>"
    if is_record(schema):
        names = field_names(schema)
        derived = derived_fields(schema)
        if not isinstance(data, dict):
            fail(source, f"{label}: expected a mapping with keys {sorted(names)}, got "
                          f"{short(data)}")
        for key, value in data.items():
            name = f"{where}.{key}" if where else str(key)
            if key in derived:
                fail(source, f"{name}: {derived[key]}")
            if key not in names:
                fail(source, f"unknown key {short(name)} (allowed at {label}: "
                              f"{', '.join(names)}){did_you_mean(key, names)}")
            check_types(source, field_type(schema, key), value, name)
    elif typing.get_origin(schema) is list:
        if not isinstance(data, list):
            fail(source, f"{label}={short(data)}: expected a list")
        for k, item in enumerate(data):
            check_types(source, typing.get_args(schema)[0], item, f"{where}[{k}]")
    elif schema is bool:
        if not isinstance(data, bool):
            fail(source, f"{label}={short(data)}: expected true or false")
    elif schema is int:
        if isinstance(data, bool) or not isinstance(data, int):
            fail(source, f"{label}={short(data)}: expected an integer{_text_not_number(data)}")
    elif schema is float:
        if isinstance(data, bool) or not isinstance(data, int | float):
            fail(source, f"{label}={short(data)}: expected a number{_text_not_number(data)}")
        if isinstance(data, int) and not -1e300 < data < 1e300:
            fail(source, f"{label}={short(data)}: must be finite")
    elif schema is str and not isinstance(data, str):
        fail(source, f"{label}={short(data)}: expected a string")
