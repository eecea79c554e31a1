"""How the console names what the team does: missions, roles, relaxations, values, places.

An operator reads roles (``act``), 1-based parts and words, never the protocol's
0-based indices or constraint structs.
"""

from __future__ import annotations

from collections.abc import Mapping

from collabtask.protocol import GroupRecord, WireConstraint, WireGeo

__all__ = ["mission_label", "relaxation_words", "role_name", "values_words", "where_words"]


def relaxation_words(rec: GroupRecord, index: int, constraint: int, by: float) -> str:
    """A relaxed constraint of an award, in the operator's words (roles, seconds, degrees)."""

    def role(i: int) -> str:
        return role_name(rec, i)

    c: WireConstraint | None = (
        rec.constraints[constraint] if constraint < len(rec.constraints) else None
    )
    if c is None:
        return f"{role(index)} breaks constraint {constraint} by {by:g}"
    names = [role(t) for t in c.tasks]
    if c.kind == 0:
        return f"{names[1]} {by:g} s outside {c.lo:g}..{c.hi:g} s after {names[0]}"
    if c.kind == 1:
        return f"{names[0]} and {names[1]} {by:g} deg closer than {c.lo:g} deg"
    if c.kind == 2:
        return f"one vehicle flies two of {', '.join(names)}"
    return f"{names[0]} {by:g} s outside its window {c.lo:g}..{c.hi:g} s"


def role_name(rec: GroupRecord | None, index: int) -> str:
    """A part of a mission in the operator's words: its role name, else ``part N`` (1-based)."""
    if index < 0:
        return ""
    if rec is not None and index < len(rec.tasks) and rec.tasks[index].name:
        return rec.tasks[index].name
    return f"part {index + 1}"


def mission_label(group: str, template: str) -> str:
    """A mission as the operator names it: ``three-phase #3 (console)`` for ``console#1a2b.3``."""
    issuer, _, rest = group.partition("#")
    number = rest.rpartition(".")[2]
    if issuer and number.isdigit():
        return f"{template} #{number} ({issuer})"
    return f"{template} {group}"


def values_words(values: Mapping[str, float]) -> str:
    parts = []
    for k, v in values.items():
        if k == "time":
            parts.append(f"t={v:.1f}s")
        elif k == "heading":
            parts.append(f"{v:.0f}°")
        else:
            parts.append(f"{k}={v:g}")
    return " ".join(parts)


def where_words(x: float | WireGeo, y: float) -> str:
    """A wire position for the timeline: metres, or WGS84 (docs/geography.md)."""
    if isinstance(x, WireGeo):
        return f"geo:{x.lat:.6f},{x.lon:.6f}"
    return f"({x:.0f}, {y:.0f}) m"
