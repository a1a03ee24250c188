"""The config schema for people: every YAML field with its type, default, unit and what it
allows, generated from the records' declarations (:mod:`diablo_drake.fields`)."""

import dataclasses as dc
import types
import typing

from diablo_drake.config.tree import DiabloConfig
from diablo_drake.fields import is_record, spec_of, unit_of, yaml_fields


def schema_rows(cls=DiabloConfig, prefix: str = "") -> list[tuple[str, str, str]]:
    """(dotted field, type, default) of every YAML field (a section: default "")."""
    rows = []
    default = cls()
    for f in yaml_fields(cls):
        t = _hint(cls, f)
        value = getattr(default, f.name)
        inner = [a for a in typing.get_args(t) if a is not type(None)]
        target = inner[0] if inner and typing.get_origin(t) in (typing.Union,
                                                                  types.UnionType) else t
        name = f"{prefix}{f.name}"
        if is_record(target) and typing.get_origin(t) is not list:
            rows.append((name, target.__name__ + (" or null" if target is not t else ""), ""))
            rows += schema_rows(target, name + ".")
        elif typing.get_origin(t) is list and is_record(typing.get_args(t)[0]):
            item = typing.get_args(t)[0]
            rows.append((name, f"list of {item.__name__}", "[]"))
            rows += schema_rows(item, name + "[].")
        else:
            rows.append((name, _type_name(t), repr(value)))
    return rows


def _type_name(t) -> str:
    if typing.get_origin(t) in (typing.Union, types.UnionType):
        return " or ".join("null" if a is type(None) else _type_name(a)
                           for a in typing.get_args(t))
    if typing.get_origin(t) is list:
        return f"list of {_type_name(typing.get_args(t)[0])}"
    return getattr(t, "__name__", str(t))


def schema_fields(cls=DiabloConfig, prefix: str = "") -> list[tuple[str, dc.Field]]:
    """(dotted name, field) of every YAML field, sections included, in the table's order."""
    out = []
    for f in yaml_fields(cls):
        t = _hint(cls, f)
        name = f"{prefix}{f.name}"
        out.append((name, f))
        target = _record(t)
        if target is not None:
            item = "[]." if typing.get_origin(t) is list else "."
            out += schema_fields(target, name + item)
    return out


def _record(t):
    """The record a field holds (itself, optional, or a list of them), or None."""
    args = [a for a in typing.get_args(t) if a is not type(None)]
    if typing.get_origin(t) in (typing.Union, types.UnionType, list) and len(args) == 1:
        t = args[0]
    return t if is_record(t) else None


def _hint(cls, f: dc.Field):
    """A field's type (a Drake struct's fields carry theirs; our records' are resolved)."""
    return f.type if not dc.is_dataclass(cls) else typing.get_type_hints(cls)[f.name]


def allowed(name: str) -> str:
    """The allowed values of the field at a dotted path, as the schema says them."""
    for dotted, f in schema_fields():
        if dotted == name:
            declared = spec_of(f)
            return declared.allowed_text() if declared is not None else ""
    raise KeyError(name)


def schema_markdown() -> str:
    """The complete schema as a Markdown table (``docs/config.md``)."""
    lines = ["| field | type | default | unit | allowed |", "|---|---|---|---|---|"]
    fields = dict(schema_fields())
    for name, type_name, default in schema_rows():
        f = fields[name]
        declared = spec_of(f)
        text = declared.allowed_text() if declared is not None else ""
        if not default:  # a section
            lines.append(f"| **`{name}`** | {type_name} | | | {text} |")
            continue
        text = text or ("finite" if type_name.startswith("float") else "")
        lines.append(f"| `{name}` | {type_name} | `{default}` | {unit_of(f)} | {text} |")
    return "\n".join(lines)
