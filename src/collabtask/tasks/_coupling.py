"""Checking a plan against coupling constraints: the one home of that rule.

A *plan* says, for some of a group's executable tasks (by index), which
vehicle performs it and at which constraint values (``time``, ``heading``).
:func:`coupling_violations` names every coupling constraint the plan breaks,
by how much, in the words of the template's roles.  The solvers' checker
(:func:`collabtask.assign.violations`) and the simulator's ground truth (the
flown plan of every composite, docs/simulator.md) both call it, so an award
and a flight are judged by the same rule.

Tasks absent from the plan (not assigned, or never performed) and values
absent from a placement (a kind without a heading axis) constrain nothing:
only what the plan states is judged.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

from ._model import Constraint, DistinctVehicles, HeadingSeparation, TimeOffset, TimeWindow

__all__ = [
    "Placed",
    "Placement",
    "Violation",
    "coupling_violations",
    "heading_gap",
    "temporally_consistent",
]

_CONSISTENCY_SLACK = 1e-9
"""Rounding tolerated on a cycle of the temporal network (seconds)."""


class Placed(Protocol):
    """What a plan says of one task: anything with a vehicle and values (an ``Assignment``)."""

    @property
    def vehicle(self) -> str: ...
    @property
    def values(self) -> Mapping[str, float]: ...


@dataclass(frozen=True, slots=True)
class Placement:
    """One task of a plan: who performs it, at which constraint values."""

    vehicle: str
    values: Mapping[str, float]


@dataclass(frozen=True, slots=True)
class Violation:
    """One coupling constraint a plan breaks."""

    constraint: int
    """Index into the constraints checked (a record's ``constraints`` on the wire)."""
    tasks: tuple[int, ...]
    """The tasks that break it together (one for a time window)."""
    by: float
    """How far the plan lies outside: seconds for a time offset or window, degrees for
    a heading separation, 1 for a vehicle given two roles (as ``WireRelaxation.by``)."""
    detail: str
    """E.g. ``"offset verify->act: 11 s (wanted 4..6)"``."""

    @property
    def kind(self) -> str:
        """The first word of ``detail``: ``offset``, ``window``, ``headings``, ``distinct``."""
        return self.detail.split(" ", 1)[0].rstrip(":")


def heading_gap(a: float, b: float) -> float:
    """Periodic distance between two headings in degrees, in ``[0, 180]``."""
    d = abs(a - b) % 360.0
    return min(d, 360.0 - d)


def _num(x: float) -> str:
    """A measured value for a detail: three decimals at most, no float noise."""
    return f"{round(x, 3) + 0.0:g}"


def coupling_violations(
    constraints: Sequence[Constraint],
    plan: Mapping[int, Placed],
    *,
    names: Sequence[str] = (),
    tolerance: float = 1e-6,
) -> list[Violation]:
    """Every constraint of ``constraints`` that ``plan`` breaks; empty when it keeps them all.

    ``names`` are the tasks' role names for the details (default: their
    indices).  A time offset holds when ``lo <= t_second - t_first <= hi``, a
    window when ``lo <= t <= hi``, a heading separation when the headings
    are at least ``min_deg`` apart on the circle, each within ``tolerance``;
    distinct vehicles when no vehicle has two of the tasks (one violation per
    extra task a vehicle holds).
    """

    def name(i: int) -> str:
        return names[i] if 0 <= i < len(names) and names[i] else str(i)

    def value(i: int, axis: str) -> float | None:
        placed = plan.get(i)
        if placed is None:
            return None
        v = placed.values.get(axis)
        return None if v is None else float(v)

    out: list[Violation] = []
    for k, c in enumerate(constraints):
        if isinstance(c, TimeOffset):
            x, y = value(c.first, "time"), value(c.second, "time")
            if x is None or y is None:
                continue
            d = y - x
            by = c.lo - d if d < c.lo else d - c.hi
            if by > tolerance:
                out.append(
                    Violation(
                        k,
                        (c.first, c.second),
                        by,
                        f"offset {name(c.first)}->{name(c.second)}: {_num(d)} s "
                        f"(wanted {c.lo:g}..{c.hi:g})",
                    )
                )
        elif isinstance(c, TimeWindow):
            x = value(c.task, "time")
            if x is None:
                continue
            by = c.lo - x if x < c.lo else x - c.hi
            if by > tolerance:
                out.append(
                    Violation(
                        k,
                        (c.task,),
                        by,
                        f"window {name(c.task)}: at {_num(x)} s (wanted {c.lo:g}..{c.hi:g})",
                    )
                )
        elif isinstance(c, HeadingSeparation):
            x, y = value(c.first, "heading"), value(c.second, "heading")
            if x is None or y is None:
                continue
            gap = heading_gap(x, y)
            if c.min_deg - gap > tolerance:
                out.append(
                    Violation(
                        k,
                        (c.first, c.second),
                        c.min_deg - gap,
                        f"headings {name(c.first)}/{name(c.second)}: {_num(x)} and {_num(y)} are "
                        f"{_num(gap)} deg apart (wanted >= {c.min_deg:g})",
                    )
                )
        elif isinstance(c, DistinctVehicles):
            holder: dict[str, int] = {}
            for t in c.tasks:
                placed = plan.get(t)
                if placed is None:
                    continue
                first = holder.setdefault(placed.vehicle, t)
                if first != t:
                    out.append(
                        Violation(
                            k,
                            (first, t),
                            1.0,
                            f"distinct: {placed.vehicle} has {name(first)} and {name(t)}",
                        )
                    )
    return out


def temporally_consistent(n: int, constraints: Sequence[Constraint]) -> bool:
    """Whether some performance times satisfy every offset and window of ``n`` tasks.

    A template whose couplings fail this can never be planned: the task
    library refuses it when it loads (no plan would pass
    :func:`coupling_violations`).

    The offsets and windows form a simple temporal network (difference
    constraints ``t_b - t_a <= w``); they are consistent iff its distance
    graph has no negative cycle (Floyd-Warshall; node ``n`` is the injection
    instant, origin of the relative windows).
    """
    size = n + 1
    d = [[0.0 if i == j else math.inf for j in range(size)] for i in range(size)]

    def edge(a: int, b: int, w: float) -> None:  # t_b - t_a <= w
        d[a][b] = min(d[a][b], w)

    for c in constraints:
        if isinstance(c, TimeOffset):
            edge(c.first, c.second, c.hi)
            edge(c.second, c.first, -c.lo)
        elif isinstance(c, TimeWindow):
            edge(n, c.task, c.hi)
            edge(c.task, n, -c.lo)
    for k in range(size):
        for i in range(size):
            dik = d[i][k]
            if dik == math.inf:
                continue
            for j in range(size):
                if dik + d[k][j] < d[i][j]:
                    d[i][j] = dik + d[k][j]
    return all(d[i][i] >= -_CONSISTENCY_SLACK for i in range(size))
