"""The typed shape of a task-language file, and msgspec errors rewritten for people.

A file is parsed with :mod:`tomllib` into plain dicts, then each entry (one
kind, one template) is converted separately with :func:`msgspec.convert`
into the structs below.  Converting entry by entry keeps field paths short
(``coupling[1].lo``) so they can be prefixed with the entry's name
(``template "three-phase"``), lets one load report a problem in every broken
entry instead of stopping at the first, and keeps the raw value at hand so
the message can show what was found.

These structs describe *syntax and types* only; meaning (unknown kinds,
unknown roles, ``lo > hi``, finiteness...) is checked in ``_library.py``.
"""

from __future__ import annotations

import json
import math
import re
from typing import Annotated, Any, TypeVar

import msgspec
import msgspec.inspect as mi
from msgspec import Meta, Struct

__all__ = [
    "COUPLING_TYPES",
    "CouplingSpec",
    "DistinctSpec",
    "HeadingSeparationSpec",
    "KindSpec",
    "OffsetSpec",
    "RoleSpec",
    "SimultaneousSpec",
    "TemplateSpec",
    "WindowSpec",
    "convert_entry",
    "describe_value",
]

NonEmptyStr = Annotated[str, Meta(min_length=1)]
Positive = Annotated[float, Meta(gt=0)]
NonNegative = Annotated[float, Meta(ge=0)]


class KindSpec(Struct, forbid_unknown_fields=True, kw_only=True):
    """``[kinds.<name>]``: one executable task kind."""

    description: str = ""
    capabilities: list[NonEmptyStr] = []
    axes: list[str] = msgspec.field(default_factory=lambda: ["time", "heading"])
    # Values are checked by hand so the message can name the consumable: msgspec
    # reports a bad dict value only as ``consumes[...]``.
    consumes: dict[str, Any] = {}
    t_peer: Positive = 30.0
    priority: int = 0
    duration: NonNegative = 0.0


class RoleSpec(Struct, forbid_unknown_fields=True, kw_only=True):
    """``[[templates.<name>.roles]]``: one executable task of a composite template."""

    name: NonEmptyStr
    kind: NonEmptyStr
    description: str = ""
    priority: int | None = None
    t_peer: Positive | None = None
    duration: NonNegative | None = None


class OffsetSpec(Struct, tag_field="type", tag="offset", forbid_unknown_fields=True, kw_only=True):
    """Role ``second`` is performed ``lo..hi`` seconds after role ``first``."""

    first: NonEmptyStr
    second: NonEmptyStr
    lo: float
    hi: float


class SimultaneousSpec(
    Struct, tag_field="type", tag="simultaneous", forbid_unknown_fields=True, kw_only=True
):
    """All ``roles`` are performed within ``within`` seconds of each other (pairwise)."""

    roles: list[NonEmptyStr]
    within: NonNegative


class HeadingSeparationSpec(
    Struct, tag_field="type", tag="heading-separation", forbid_unknown_fields=True, kw_only=True
):
    """All ``roles`` approach on headings pairwise at least ``min_deg`` degrees apart."""

    roles: list[NonEmptyStr]
    min_deg: Annotated[float, Meta(ge=0, le=180)]


class DistinctSpec(
    Struct, tag_field="type", tag="distinct", forbid_unknown_fields=True, kw_only=True
):
    """``roles`` (default: every role) are performed by pairwise different vehicles."""

    roles: list[NonEmptyStr] | None = None


class WindowSpec(Struct, tag_field="type", tag="window", forbid_unknown_fields=True, kw_only=True):
    """``roles`` (default: every role) are performed ``lo..hi`` seconds after injection."""

    lo: float
    hi: float
    roles: list[NonEmptyStr] | None = None


CouplingSpec = OffsetSpec | SimultaneousSpec | HeadingSeparationSpec | DistinctSpec | WindowSpec

COUPLING_TYPES: tuple[str, ...] = (
    "offset",
    "simultaneous",
    "heading-separation",
    "distinct",
    "window",
)


class TemplateSpec(Struct, forbid_unknown_fields=True, kw_only=True):
    """``[templates.<name>]``: a composite task and its coupling constraints."""

    description: str = ""
    roles: list[RoleSpec] = []
    coupling: list[CouplingSpec] = []
    horizon: Positive | None = None
    deadline: Positive | None = None
    priority: int | None = None


# ---------------------------------------------------------------------------
# msgspec's messages, rewritten in the file's own vocabulary (TOML tables and
# arrays, field paths without ``$``) and with the offending value shown.

_TYPE_WORDS = {
    "float": "a number",
    "int": "an integer",
    "str": "a string",
    "bool": "a boolean",
    "array": "an array",
    "object": "a table",
    "null": "nothing",
}

_AT = re.compile(r"^(?P<msg>.*?)(?: - at `\$(?P<path>[^`]*)`)?$", re.DOTALL)
_EXPECTED = re.compile(r"^Expected `(?P<type>[^`]+)`(?P<rest>[^,]*?)(?:, got `(?P<got>[^`]+)`)?$")
_MISSING = re.compile(r"^Object missing required field `(?P<field>[^`]+)`$")
_UNKNOWN = re.compile(r"^Object contains unknown field `(?P<field>[^`]+)`$")
_INVALID = re.compile(r"^Invalid value (?P<value>.+)$")
_NUMBER = re.compile(r"-?\d+\.\d+(?:e[-+]?\d+)?")
_SEGMENT = re.compile(r"\.([^.\[]+)|\[(\d+)\]")

T = TypeVar("T")


def describe_value(value: object) -> str:
    """A short, TOML-flavoured rendering of a raw value for an error message."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return f"{value:g}"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return type(value).__name__


def _type_words(spec: str) -> str:
    words = [_TYPE_WORDS.get(part.strip(), f"`{part.strip()}`") for part in spec.split("|")]
    words = [w for w in words if w != "nothing"] or words
    return " or ".join(words)


def _tidy_numbers(text: str) -> str:
    return _NUMBER.sub(lambda m: f"{float(m.group()):g}", text)


def _lookup(raw: object, path: str) -> tuple[bool, object]:
    """The raw value at a msgspec path such as ``.coupling[1].lo`` (found, value)."""
    node = raw
    for key, index in _SEGMENT.findall(path):
        if key:
            if not isinstance(node, dict) or key not in node:
                return False, None
            node = node[key]
        else:
            i = int(index)
            if not isinstance(node, list) or i >= len(node):
                return False, None
            node = node[i]
    return True, node


def _join(path: str, field: str | None = None) -> str:
    out = path.lstrip(".")
    if field is not None:
        out = f"{out}.{field}" if out else field
    return out


def _field_type(spec: type[Any], raw: object, path: str) -> mi.Type | None:
    """The msgspec type declared at ``path`` in ``spec`` (following tagged unions via ``raw``)."""
    node: mi.Type = mi.type_info(spec)
    value: object = raw
    for key, index in _SEGMENT.findall(path):
        if isinstance(node, mi.UnionType):
            node = _pick_member(node, value)
        if key and isinstance(node, mi.StructType):
            fields = {f.encode_name: f.type for f in node.fields}
            if key not in fields:
                return None
            node = fields[key]
            value = value.get(key) if isinstance(value, dict) else None
        elif index and isinstance(node, mi.ListType):
            node = node.item_type
            i = int(index)
            value = value[i] if isinstance(value, list) and i < len(value) else None
        else:
            return None
    if isinstance(node, mi.UnionType):
        node = _pick_member(node, value)
    return node


def _pick_member(union: mi.UnionType, value: object) -> mi.Type:
    """The member of ``union`` that ``value`` is meant to be: its tagged struct, else the non-null one."""
    members = [t for t in union.types if not isinstance(t, mi.NoneType)]
    if isinstance(value, dict):
        for t in members:
            if isinstance(t, mi.StructType) and t.tag_field and value.get(t.tag_field) == t.tag:
                return t
    return members[0] if len(members) == 1 else union


def _bounds(t: mi.Type | None) -> str:
    """``" >= 0"``, ``" > 0 and <= 180"``: the numeric bounds a declared type carries."""
    if not isinstance(t, mi.FloatType | mi.IntType):
        return ""
    parts = [
        f"{op} {bound:g}"
        for op, bound in ((">", t.gt), (">=", t.ge), ("<", t.lt), ("<=", t.le))
        if bound is not None
    ]
    return (" " + " and ".join(parts)) if parts else ""


def _rewrite(message: str, raw: object, spec: type[Any]) -> tuple[str, str]:
    """``(field path, what was expected)`` for one msgspec validation message."""
    m = _AT.match(message)
    assert m is not None  # the pattern matches any string
    msg, path = m.group("msg"), m.group("path") or ""
    if mm := _MISSING.match(msg):
        return _join(path, mm.group("field")), "missing (this field is required)"
    if mm := _UNKNOWN.match(msg):
        return _join(path, mm.group("field")), "unknown field"
    if (mm := _INVALID.match(msg)) and path.endswith(".type"):
        found, value = _lookup(raw, path)
        allowed = ", ".join(json.dumps(t) for t in COUPLING_TYPES)
        got = describe_value(value) if found else mm.group("value")
        return _join(path), f"expected one of {allowed}, got {got}"
    if mm := _EXPECTED.match(msg):
        expected = _type_words(mm.group("type")) + _tidy_numbers(mm.group("rest"))
        if mm.group("got") and not mm.group("rest").strip():
            # A wrong type is reported without the field's bounds: add them back.
            expected += _bounds(_field_type(spec, raw, path))
        found, value = _lookup(raw, path)
        if found:
            return _join(path), f"expected {expected}, got {describe_value(value)}"
        return _join(path), f"expected {expected}"
    return _join(path), msg[:1].lower() + msg[1:]


def convert_entry(raw: object, spec: type[T], where: str) -> T | str:
    """Convert one raw entry to ``spec``; on failure, the problem as ``"<where> <path>: ..."``."""
    try:
        return msgspec.convert(raw, spec)
    except msgspec.ValidationError as exc:
        path, expected = _rewrite(str(exc), raw, spec)
        return f"{where} {path}: {expected}" if path else f"{where}: {expected}"
